"""Shared pieces of the S3DIS benchmarks: the machine line and synthetic
rooms written in S3DIS's text layout."""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = ""
    try:
        kib = int(Path("/proc/meminfo").read_text().split()[1])
        memory = f", {kib / 2**20:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} cores{memory}, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def best_of(repeats: int, work: Callable[[], object]) -> float:
    """The fastest of `repeats` runs, in seconds (the least disturbed by the
    other users of a shared machine)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best


CLASSES = ["ceiling", "floor", "wall", "beam", "column", "window", "door", "table", "chair", "bookcase", "board", "clutter"]


def write_synthetic_room(room_dir: Path, points: int, *, size: tuple[float, float, float] = (12.0, 9.0, 3.0), seed: int = 0) -> int:
    """A room of `points` points in S3DIS's layout (`x y z r g b`, 3 decimals,
    integer colours) spread over 12 annotation files; returns its bytes."""
    rng = np.random.default_rng(seed)
    annotations = room_dir / "Annotations"
    annotations.mkdir(parents=True, exist_ok=True)
    total = 0
    per_file = np.array_split(np.arange(points), len(CLASSES))
    for name, part in zip(CLASSES, per_file):
        n = len(part)
        xyz = rng.uniform(0, size, (n, 3)) + np.array([-20.5, 36.8, 0.07])
        # Format as fixed-point integers, far faster than np.savetxt.
        milli = np.round(xyz * 1000).astype(np.int64)
        rgb = rng.integers(0, 256, (n, 3))
        columns = [
            np.char.add(np.char.add((milli[:, k] // 1000).astype(str), "."), np.char.zfill((milli[:, k] % 1000).astype(str), 3))
            for k in range(3)
        ]
        lines = columns[0]
        for col in (*columns[1:], *(rgb[:, k].astype(str) for k in range(3))):
            lines = np.char.add(np.char.add(lines, " "), col)
        data = ("\n".join(lines.tolist()) + "\n").encode()
        (annotations / f"{name}_1.txt").write_bytes(data)
        total += len(data)
    return total
