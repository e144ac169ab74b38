"""Parse speed of S3DIS annotation files: contextnet3d.s3dis.load_room
against pandas read_csv (C engine) and numpy loadtxt on the same files, in
the same run. Prints MB/s and ratios.

    python benchmarks/s3dis_parse.py [--points 1000000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

# Run from a checkout: its package (and built extension) first, then the helpers.
sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]
from _timing import machine  # noqa: E402
from s3dis_common import ROOM_ORIGIN, best_of  # noqa: E402

from contextnet3d.synthetic import write_uniform_room  # noqa: E402

import contextnet3d  # noqa: E402
from contextnet3d.s3dis import CLASSES, load_room  # noqa: E402

REAL = Path(__file__).resolve().parents[1].parent / "shared/data/s3dis/Stanford3dDataset_v1.2_Aligned_Version"


def pandas_room(room: Path) -> np.ndarray:
    parts = [
        pd.read_csv(p, sep=" ", header=None, engine="c", dtype=np.float64).to_numpy()
        for p in sorted((room / "Annotations").glob("*.txt"))
    ]
    return np.concatenate(parts)


def numpy_room(room: Path) -> np.ndarray:
    return np.concatenate([np.loadtxt(p) for p in sorted((room / "Annotations").glob("*.txt"))])


def measure(room: Path, label: str, loadtxt: bool) -> None:
    size = sum(p.stat().st_size for p in (room / "Annotations").glob("*.txt")) / 1e6
    ours = best_of(5, lambda: load_room(room))
    contextnet3d.set_num_threads(1)
    ours_1 = best_of(5, lambda: load_room(room))
    contextnet3d.set_num_threads(len(__import__("os").sched_getaffinity(0)))
    pandas = best_of(3, lambda: pandas_room(room))
    print(f"\n{label}: {len(load_room(room)):,} points, {size:.1f} MB")
    print(f"  load_room ({contextnet3d.num_threads()} threads) {size / ours:8.0f} MB/s")
    print(f"  load_room (1 thread)    {size / ours_1:8.0f} MB/s")
    print(f"  pandas read_csv (C)     {size / pandas:8.0f} MB/s   -> load_room is {pandas / ours:.1f}x faster ({pandas / ours_1:.1f}x on 1 thread)")
    if loadtxt:
        numpy = best_of(1, lambda: numpy_room(room))
        print(f"  numpy loadtxt           {size / numpy:8.0f} MB/s   -> load_room is {numpy / ours:.0f}x faster")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=1_000_000)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        room = Path(tmp) / "Area_1" / "synthetic_1"
        write_uniform_room(room, args.points, origin=ROOM_ORIGIN)
        measure(room, f"synthetic room ({args.points:,} lines in {len(CLASSES)} files)", loadtxt=True)
    for real in sorted(REAL.glob("Area_*/*")):
        measure(real, f"real room {real.parent.name}/{real.name}", loadtxt=False)


if __name__ == "__main__":
    main()
