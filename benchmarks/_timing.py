"""Timing helpers shared by the benchmark scripts."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Callable


def best_time(fn: Callable[[], object], *, repeat: int = 7, min_seconds: float = 0.2, warm_up: bool = True) -> float:
    """Best wall time of one call of `fn` over `repeat` rounds; each round loops
    until `min_seconds` has passed so short calls are timed in bulk (0: one call
    a round, for calls of seconds)."""
    if warm_up:
        fn()  # allocations, page faults, lazy pool start
    best = float("inf")
    for _ in range(repeat):
        calls, start = 0, time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_seconds:
                break
        best = min(best, elapsed / calls)
    return best


def interleaved_times(fns: dict[str, Callable[[], object]], *, repeat: int = 7, warm_up: bool = True) -> dict[str, list[float]]:
    """Wall time of one call of each of `fns` in each of `repeat` rounds, the
    calls of a round one after another (a warm-up round first): on a busy
    machine the load drifts between rounds, and interleaving gives every
    function the same drift. Compare best with best and median with median."""
    if warm_up:
        for fn in fns.values():
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return times


def machine() -> str:
    """One line naming the CPU, core count and Python, for the record."""
    model = platform.processor() or "unknown CPU"
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        for line in lscpu.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    memory = ""
    try:
        kib = int(Path("/proc/meminfo").read_text().split()[1])
        memory = f", {kib / 2**20:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    return (
        f"{model}, {os.cpu_count()} logical cores{memory}, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, load {os.getloadavg()[0]:.1f}"
    )
