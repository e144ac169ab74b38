"""What checksum verification of prepared shards costs against an epoch's reads.

Prepares a synthetic tree (dense rooms, 40,000 points a square metre) into shards, then times,
with the page cache warm (the common case in training: shards are read every
epoch): verifying every shard once (`_native.verify_prepared`, xxh3-64 of every
array), and one epoch of `PreparedBlocks` reads in a shuffled order (each item
copies its block's features and labels, as a DataLoader gets them), with and
without the one-time verification on first open.

    python benchmarks/prepared_verify.py [--rooms 6] [--points 400000]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import machine  # noqa: E402

from contextnet3d import _native  # noqa: E402
from contextnet3d.s3dis import PreparedBlocks, prepare  # noqa: E402


def synthetic_tree(root: Path, rooms: int, points: int) -> None:
    rng = np.random.default_rng(0)
    for k in range(rooms):
        annotations = root / "Area_1" / f"office_{k + 1}" / "Annotations"
        annotations.mkdir(parents=True)
        side = np.sqrt(points / 40_000)  # 40,000 points a square metre
        xyz = rng.uniform(0, [side, side, 3.0], (points, 3))
        rgb = rng.integers(0, 256, (points, 3))
        lines = "\n".join(f"{x:.3f} {y:.3f} {z:.3f} {r} {g} {b}" for (x, y, z), (r, g, b) in zip(xyz, rgb))
        (annotations / "wall_1.txt").write_text(lines + "\n")


def epoch(blocks: PreparedBlocks, order: np.ndarray) -> None:
    for i in order:
        blocks[int(i)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rooms", type=int, default=6)
    parser.add_argument("--points", type=int, default=400_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(machine())
    with tempfile.TemporaryDirectory() as tmp:
        raw, out = Path(tmp) / "raw", Path(tmp) / "out"
        synthetic_tree(raw, args.rooms, args.points)
        result = prepare(raw, out, stride=0.5, progress=False)
        shards = sorted(out.glob("Area_1/*.blocks"))
        size = sum(p.stat().st_size for p in shards)
        print(f"{len(shards)} shards, {result.manifest.height} blocks, {size / 1e6:.1f} MB")
        order = np.random.default_rng(0).permutation(result.manifest.height)
        epoch(PreparedBlocks(out, verify=False), order)  # warm the page cache

        def timed(fn) -> float:  # type: ignore[no-untyped-def]
            best = float("inf")
            for _ in range(args.repeat):
                start = time.perf_counter()
                fn()
                best = min(best, time.perf_counter() - start)
            return best

        verify = timed(lambda: [_native.verify_prepared(os.fspath(p), "blocks") for p in shards])
        plain = timed(lambda: epoch(PreparedBlocks(out, verify=False), order))
        checked = timed(lambda: epoch(PreparedBlocks(out, verify=True), order))
        print(f"verify every shard once: {verify * 1e3:.1f} ms ({size / verify / 1e9:.2f} GB/s)")
        print(f"epoch of PreparedBlocks reads, verify=False: {plain * 1e3:.1f} ms")
        print(f"epoch of PreparedBlocks reads, verify=True (first open): {checked * 1e3:.1f} ms")
        print(f"verification / epoch: {verify / plain:.1%}; epoch with verification / without: {checked / plain:.2f}x")


if __name__ == "__main__":
    main()
