"""Shared pieces of the S3DIS benchmarks: single-run timing and synthetic
rooms written in S3DIS's text layout (one annotation file per class)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from _timing import best_time

from contextnet3d.s3dis import CLASSES


def best_of(repeats: int, work: Callable[[], object]) -> float:
    """The fastest of `repeats` single runs, in seconds (the least disturbed by
    the other users of a shared machine); for calls long enough to time alone."""
    return best_time(work, repeat=repeats, min_seconds=0.0, warm_up=False)


def write_synthetic_room(room_dir: Path, points: int, *, size: tuple[float, float, float] = (12.0, 9.0, 3.0), seed: int = 0) -> int:
    """A room of `points` points in S3DIS's layout (`x y z r g b`, 3 decimals,
    integer colours) spread over one annotation file per class; returns its bytes."""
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
