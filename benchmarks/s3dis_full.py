"""A full-S3DIS-sized run on this machine: a synthetic area of ~45 M points
(40 rooms of 0.5-2 M points, S3DIS's text layout) through
`contextnet3d-blocks split` (parse, blocks, shards, manifest), timed end to
end with the peak memory of the process; projected to all of S3DIS
(~273 M points) by points.

    cargo build --release -p contextnet3d-blocks
    python benchmarks/s3dis_full.py [--points 45000000] [--work /tmp/c3d_full] [--keep]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

# Run from a checkout: its package (and built extension) first, then the helpers.
sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]
from _timing import machine  # noqa: E402
from s3dis_common import ROOM_ORIGIN  # noqa: E402

from contextnet3d.synthetic import write_uniform_room  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
S3DIS_POINTS = 273_000_000
#: Room sizes (millions of points) cycled to fill the area; density ~10,000 points/m^2.
SIZES = [0.5, 1.0, 1.0, 2.0]


def build_area(raw: Path, points: int) -> tuple[int, int, int]:
    """Writes rooms until `points`; each distinct size is generated once and
    copied (the parser cannot tell). Returns (rooms, points, bytes)."""
    templates: dict[float, Path] = {}
    total = size_bytes = rooms = 0
    while total < points:
        millions = SIZES[rooms % len(SIZES)]
        n = int(millions * 1e6)
        room = raw / "Area_1" / f"room_{rooms + 1}"
        if millions not in templates:
            side = (n / 10_000) ** 0.5
            size_bytes += write_uniform_room(room, n, size=(side * 1.2, side / 1.2, 3.0), seed=rooms, origin=ROOM_ORIGIN)
            templates[millions] = room
        else:
            shutil.copytree(templates[millions], room)
            size_bytes += sum(p.stat().st_size for p in (room / "Annotations").iterdir())
        total += n
        rooms += 1
    return rooms, total, size_bytes


def run(binary: Path, raw: Path, out: Path, extra: list[str]) -> tuple[float, float, str]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    done = subprocess.run([str(binary), "--quiet", "split", str(raw), str(out), *extra], check=True, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB, the largest child so far
    return seconds, max(peak, before) / 2**20, done.stdout.strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=45_000_000)
    parser.add_argument("--work", type=Path, default=Path("/tmp/c3d_full"))
    parser.add_argument("--keep", action="store_true", help="keep the synthetic area and outputs")
    args = parser.parse_args()
    binary = REPO / "target" / "release" / "contextnet3d-blocks"
    if not binary.is_file():
        sys.exit("build it first: cargo build --release -p contextnet3d-blocks")
    print(f"machine: {machine()}")
    shutil.rmtree(args.work, ignore_errors=True)
    raw = args.work / "raw"
    start = time.perf_counter()
    rooms, points, size = build_area(raw, args.points)
    print(f"synthetic area: {rooms} rooms, {points / 1e6:.1f} M points, {size / 1e9:.2f} GB of text "
          f"(largest room {max(SIZES):.1f} M points; written in {time.perf_counter() - start:.0f} s)")  # fmt: skip
    scale = S3DIS_POINTS / points
    for label, extra in (
        ("stride 0.5 (PointNet's release), 4096 points", ["--stride", "0.5"]),
        ("stride 1.0 (training default), 4096 points", ["--stride", "1.0"]),
    ):
        out = args.work / f"out_{extra[1]}"
        seconds, peak_gib, summary = run(binary, raw, out, extra)
        written = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 1e9
        rerun, _, rerun_summary = run(binary, raw, out, extra)
        print(f"\n{label}:\n  {summary}")
        print(f"  {points / seconds / 1e6:.2f} M points/s, {size / seconds / 1e6:.0f} MB/s of text; {written:.2f} GB written")
        print(f"  peak memory of the process so far: {peak_gib:.2f} GiB")
        print(f"  projected for all of S3DIS ({S3DIS_POINTS / 1e6:.0f} M points): {seconds * scale / 60:.1f} min, "
              f"{written * scale:.0f} GB of shards")  # fmt: skip
        print(f"  rerun (everything already done): {rerun:.2f} s -- {rerun_summary.splitlines()[0]}")
        shutil.rmtree(out)
    if not args.keep:
        shutil.rmtree(args.work, ignore_errors=True)


if __name__ == "__main__":
    main()
