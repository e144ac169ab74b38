"""``contextnet3d prepare scenes INPUT... OUT``: scene files (PLY, LAS/LAZ,
PCD, npy, text), folders of them, globs and S3DIS trees to training blocks,
through the same Rust loop as ``contextnet3d-blocks split``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from contextnet3d import DataFormatError
from contextnet3d.cli.prepare_s3dis import (
    EXIT_DATA, EXIT_IO, EXIT_USAGE, add_block_arguments, add_run_arguments, block_options_of, check_run_arguments,
    report_run,
)  # fmt: skip


def register(datasets: Any) -> None:
    p = datasets.add_parser(
        "scenes",
        help="scene files (PLY, LAS/LAZ, PCD, npy, txt) to training blocks (+ manifest.parquet)",
        description="Cut every scene into blocks: OUT/<folder>/<stem>.blocks, OUT/manifest.parquet "
        "(one row per block) and OUT/report.tsv. A scene's area is the name of its folder and its "
        "room its file stem. Reruns keep scenes already done.",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="scene files, folders of them, globs (quoted: 'scans/*.laz') or S3DIS trees")  # fmt: skip
    p.add_argument("out", help="output folder")
    add_block_arguments(p)
    add_run_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from contextnet3d.s3dis.prepare import run_preparation

    try:
        check_run_arguments(args, blocks=True)
        result = run_preparation(
            args.inputs, args.out, block_options_of(args), None, "error", not args.quiet,
            args.wait_for_lock, flags=True,
        )  # fmt: skip
        # No --on-bad-line here: a bad line fails its scene, so the hint is not given.
        failed = report_run(result, "split", bad_line_flag=False)
        if failed is not None:
            return failed
    except DataFormatError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_DATA
    except OSError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_IO
    except (ValueError, ImportError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    return 0
