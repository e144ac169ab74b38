"""``contextnet3d prepare modelnet40 RAW OUT``: ModelNet40 parsed once into
memory-mappable arrays (see :func:`contextnet3d.modelnet40.prepare_modelnet40`);
``--from-meshes`` samples ModelNet40's own OFF meshes instead of reading points."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from contextnet3d import DataFormatError, set_num_threads

EXIT_DATA, EXIT_USAGE, EXIT_IO = 1, 2, 3


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive whole number")
    return value


def register(datasets: Any) -> None:
    p = datasets.add_parser(
        "modelnet40",
        help="ModelNet40 to memory-mappable arrays (+ manifest.parquet)",
        description="Parse ModelNet40 once: OUT/{train,test}_points.npy (xyz + normals), "
        "OUT/{train,test}_labels.npy, OUT/manifest.parquet (one row per shape) and OUT/shape_names.txt. "
        "RAW is modelnet40_normal_resampled or modelnet40_ply_hdf5_2048 (told apart by their files), "
        "or with --from-meshes ModelNet40's <class>/{train,test}/<class>_NNNN.off tree. "
        "Reruns resume an interrupted run and do nothing when OUT is up to date.",
    )
    p.add_argument("raw", help="the dataset folder")
    p.add_argument("out", help="output folder")
    p.add_argument("--from-meshes", action="store_true",
                   help="RAW is ModelNet40's OFF mesh tree: sample points on each mesh's surface")  # fmt: skip
    p.add_argument(
        "--points", type=_positive, default=None, metavar="N",
        help="points kept per shape: the first N of the point layouts (default all: 10000 resampled, 2048 HDF5), "
        "or sampled per mesh with --from-meshes (default 10000)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the mesh sampling (default 0)")
    p.add_argument("--workers", type=_positive, default=1,
                   help="processes reading or sampling shapes at once (default 1; the result does not depend on it)")  # fmt: skip
    p.add_argument("--threads", type=int, help="worker threads of the sampling (default: every core)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from contextnet3d.modelnet40 import prepare_modelnet40

    try:
        if args.threads is not None:
            set_num_threads(args.threads)
        result = prepare_modelnet40(
            args.raw, args.out, num_points=args.points, source="meshes" if args.from_meshes else "auto",
            seed=args.seed, workers=args.workers, progress=not args.quiet,
        )  # fmt: skip
    except DataFormatError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_DATA
    except OSError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_IO
    except (ValueError, ImportError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    print(result.summary())
    return 0
