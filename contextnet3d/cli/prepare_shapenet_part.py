"""``contextnet3d prepare shapenet-part RAW OUT``: ShapeNet part parsed once
into memory-mappable arrays (see :func:`contextnet3d.shapenet_part.prepare_shapenet_part`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from contextnet3d import DataFormatError

EXIT_DATA, EXIT_USAGE, EXIT_IO = 1, 2, 3


def register(datasets: Any) -> None:
    p = datasets.add_parser(
        "shapenet-part",
        help="ShapeNet part to memory-mappable arrays (+ manifest.parquet)",
        description="Parse shapenetcore_partanno_segmentation_benchmark_v0_normal once: OUT/points.npy "
        "(xyz + normals of every shape, end to end), OUT/parts.npy (global part ids 0-49) and "
        "OUT/manifest.parquet (one row per shape: split, category, start, count). Every part id is "
        "checked against its category. Reruns resume an interrupted run and do nothing when OUT is up to date.",
    )
    p.add_argument("raw", help="the dataset folder (holding synsetoffset2category.txt)")
    p.add_argument("out", help="output folder")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from contextnet3d.shapenet_part import prepare_shapenet_part

    try:
        result = prepare_shapenet_part(args.raw, args.out, progress=not args.quiet)
    except DataFormatError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_DATA
    except OSError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_IO
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    print(result.summary())
    return 0
