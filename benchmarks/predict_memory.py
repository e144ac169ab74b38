"""Peak memory of labelling a scan larger than memory, tile by tile.

A 50 M-point LAS tile (an airborne-like survey: 500 m x 400 m, 250 points a square
metre, UTM-sized coordinates, RGB) is written with laspy in chunks by a child
process, then labelled by ``label_file_tiled`` (the path of ``contextnet3d predict
--tile-size``) streaming the file in chunks, writing the memory-mapped labels.npy
and the PLY; the peak RSS of the labelling process is reported (target: under 3 GB
plus the model). The network is deliberately tiny (a per-point linear layer, 256
points a pass) so the run takes minutes, not days, on a 2-core CPU: the memory
measured is the pipeline's, and a real network adds its own weights and
activations for one batch.

    python benchmarks/predict_memory.py [--points 50_000_000] [--dir /tmp/predict_memory]
        [--tile-size 50] [--keep]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _timing import machine  # noqa: E402

EXTENT = (500.0, 400.0)
ORIGIN = (500_000.0, 4_100_000.0, 100.0)


def generate(path: Path, points: int, chunk: int = 5_000_000) -> None:
    """Writes the scan with laspy, chunk by chunk (bounded memory)."""
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.array(ORIGIN)
    rng = np.random.default_rng(0)
    with laspy.open(path, mode="w", header=header) as writer:
        for start in range(0, points, chunk):
            n = min(chunk, points - start)
            record = laspy.ScaleAwarePointRecord.zeros(n, header=header)
            x = rng.uniform(0, EXTENT[0], n)
            y = rng.uniform(0, EXTENT[1], n)
            z = 5 * np.sin(x / 40) * np.cos(y / 30) + rng.normal(0, 0.05, n)
            record.x, record.y, record.z = x + ORIGIN[0], y + ORIGIN[1], z + ORIGIN[2]
            colour = rng.integers(0, 65535, (n, 3), dtype=np.uint16)
            record.red, record.green, record.blue = colour[:, 0], colour[:, 1], colour[:, 2]
            writer.write_points(record)


class LasChunks:
    """A LAS file streamed with laspy's chunk iterator (the benchmark's reader;
    ``contextnet3d.scenes.SceneReader`` plays this part in the package)."""

    has_colour, has_labels = True, False

    def __init__(self, path: Path) -> None:
        self.path, self.name = path, str(path)

    def chunks(self, max_points: int) -> Iterator:
        import laspy

        from contextnet3d.inference.tiles import Chunk

        with laspy.open(self.path) as reader:
            for points in reader.chunk_iterator(max_points):
                xyz = np.stack([np.asarray(points.x), np.asarray(points.y), np.asarray(points.z)], axis=1)
                rgb = np.stack([np.asarray(points.red), np.asarray(points.green), np.asarray(points.blue)], axis=1)
                yield Chunk(xyz, (rgb >> 8).astype(np.uint8), None)


def label(path: Path, out: Path, tile_size: float) -> None:
    import torch
    from torch import nn

    from contextnet3d.inference import PredictOptions, Predictor
    from contextnet3d.inference.files import label_file_tiled
    from contextnet3d.s3dis import CLASSES

    torch.set_num_threads(2)
    torch.manual_seed(0)
    model = nn.Linear(9, len(CLASSES))
    predictor = Predictor.from_model(model, channels="pointnet9", num_point=256, class_names=list(CLASSES))
    options = PredictOptions(stride=1.0, batch_size=64, probabilities=False)
    out.mkdir(parents=True, exist_ok=True)
    try:
        import contextnet3d.scenes  # noqa: F401

        las_copy = True
    except ImportError:
        las_copy = False
        print("contextnet3d.scenes is absent: the labelled LAS copy is not written (labels.npy and the PLY are)")
    start = time.perf_counter()
    summary = label_file_tiled(
        predictor, path, out / path.stem, options, color_by="prediction", tile_size=tile_size,
        run={}, source=LasChunks(path), las_copy=las_copy,
    )  # fmt: skip
    elapsed = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"labelled {summary['points']:,} points in {elapsed:.0f} s ({summary['points'] / elapsed:,.0f} points/s): "
          f"{summary['tiles']} tiles, {summary['blocks']:,} blocks, {summary['passes']:,} passes")  # fmt: skip
    print(f"peak RSS of the labelling process: {peak:.2f} GiB (target < 3 GB + model)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=50_000_000)
    parser.add_argument("--dir", type=Path, default=Path("/tmp/predict_memory"))
    parser.add_argument("--tile-size", type=float, default=50.0)
    parser.add_argument("--keep", action="store_true", help="keep the generated scan and outputs")
    parser.add_argument("--label", type=Path, help=argparse.SUPPRESS)  # the child's part
    args = parser.parse_args()
    if args.label:
        label(args.label, args.dir / "out", args.tile_size)
        return
    need = args.points * 60  # the LAS, the tiles' temporaries, labels.npy and the PLY
    free = shutil.disk_usage(args.dir.parent if not args.dir.exists() else args.dir).free
    if free < need:
        raise SystemExit(f"{args.dir}: {free / 2**30:.1f} GiB free, about {need / 2**30:.1f} GiB needed")
    args.dir.mkdir(parents=True, exist_ok=True)
    scan = args.dir / "survey.las"
    if not scan.is_file():
        start = time.perf_counter()
        # A child process, so the generator's memory is not the labeller's.
        subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
                        f"import predict_memory as m; from pathlib import Path; m.generate(Path({str(scan)!r}), {args.points})"],
                       check=True)  # fmt: skip
        print(f"generated {args.points:,} points ({scan.stat().st_size / 2**30:.2f} GiB) in {time.perf_counter() - start:.0f} s")
    print(machine())
    subprocess.run([sys.executable, __file__, "--label", str(scan), "--dir", str(args.dir),
                    "--tile-size", str(args.tile_size)], check=True)  # fmt: skip
    if not args.keep:
        shutil.rmtree(args.dir)


if __name__ == "__main__":
    main()
