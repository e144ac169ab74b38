"""Scene readers against laspy and plyfile on the same files, in one run.

    python benchmarks/scene_readers.py [--points 5000000] [--keep DIR]

Writes a LAS (point format 3: colour, GPS time; UTM-sized offsets) with
laspy and a binary little-endian PLY (double x y z, uchar colour, a label)
with plyfile, then times, in rounds that call each side once in turn
(interleaved, so a busy machine's drift falls on both sides alike):

- laspy: ``laspy.read`` plus the float64 x, y, z, the colour and the
  classification as numpy arrays (what a user of laspy needs to start);
- plyfile: ``PlyData.read`` plus the same columns;
- ours: ``read_scene`` (which also shifts to the minimum in float64 and
  casts to float32) and streaming every point through ``SceneReader`` in
  chunks of 1 M.

Printed as ratios (theirs / ours: above 1 means ours is faster) of the best
and of the median round, with the machine, since the machine is shared and
absolute times drift.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

# Run from a checkout: its package (and built extension) first, then the helpers.
sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]

import laspy  # noqa: E402
import plyfile  # noqa: E402
from _timing import interleaved_times, machine  # noqa: E402

from contextnet3d.scenes import SceneReader, read_scene  # noqa: E402


def make_files(folder: Path, n: int) -> tuple[Path, Path]:
    rng = np.random.default_rng(0)
    x = rng.uniform(500_000, 501_000, n)
    y = rng.uniform(5_000_000, 5_001_000, n)
    z = rng.uniform(100, 150, n)
    rgb = rng.integers(0, 65536, (n, 3))
    labels = rng.integers(0, 13, n)
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.array([500_000.0, 5_000_000.0, 0.0])
    las = laspy.LasData(header)
    las.x, las.y, las.z = x, y, z
    las.red, las.green, las.blue = rgb.T
    las.classification = labels
    las.gps_time = rng.uniform(0, 1e6, n)
    las_path = folder / "bench.las"
    las.write(str(las_path))
    vertex = np.zeros(n, dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("label", "u1")])
    vertex["x"], vertex["y"], vertex["z"] = x, y, z
    vertex["red"], vertex["green"], vertex["blue"] = (rgb // 257).T
    vertex["label"] = labels
    ply_path = folder / "bench.ply"
    plyfile.PlyData([plyfile.PlyElement.describe(vertex, "vertex")], byte_order="<").write(str(ply_path))
    return las_path, ply_path


def laspy_columns(path: Path) -> object:
    las = laspy.read(str(path))
    return (np.asarray(las.x), np.asarray(las.y), np.asarray(las.z), np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue), np.asarray(las.classification))


def plyfile_columns(path: Path) -> object:
    vertex = plyfile.PlyData.read(str(path))["vertex"]
    return tuple(np.ascontiguousarray(vertex[name]) for name in ("x", "y", "z", "red", "green", "blue", "label"))


def stream(path: Path) -> int:
    with SceneReader(path) as reader:
        return sum(len(chunk) for chunk in reader.chunks(1 << 20))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=5_000_000)
    parser.add_argument("--keep", type=Path, help="write the files here (else a temporary folder)")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        las_path, ply_path = make_files(folder, args.points)
        print(f"machine: {machine()}")
        print(f"{args.points} points; LAS {las_path.stat().st_size / 2**20:.0f} MiB, PLY {ply_path.stat().st_size / 2**20:.0f} MiB")
        rows = [
            ("LAS", "laspy.read + columns", lambda: laspy_columns(las_path), las_path),
            ("PLY", "plyfile read + columns", lambda: plyfile_columns(ply_path), ply_path),
        ]
        for kind, theirs_name, theirs, path in rows:
            times = interleaved_times({"theirs": theirs, "read": lambda p=path: read_scene(p), "stream": lambda p=path: stream(p)}, repeat=args.repeat)
            best = {name: min(t) for name, t in times.items()}
            median = {name: statistics.median(t) for name, t in times.items()}

            def ratios(name: str) -> str:
                return f"{best[name]:.3f} s ({best['theirs'] / best[name]:.2f}x; median {median['theirs'] / median[name]:.2f}x)"

            print(f"{kind}: {theirs_name} {best['theirs']:.3f} s; read_scene {ratios('read')}; SceneReader chunks of 1M {ratios('stream')}")


if __name__ == "__main__":
    main()
