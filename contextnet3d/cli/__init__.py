"""The ``contextnet3d`` command. Each command group lives in its own module
and registers its subcommands on the parser; ``main`` returns the exit code.

Exit codes (the same as ``contextnet3d-blocks``): 0 done; 1 some rooms failed
on their data (the others were prepared); 2 bad arguments; 3 a file or folder
could not be read or written.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from contextnet3d.cli import prepare_modelnet40, prepare_s3dis, prepare_shapenet_part, train


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="contextnet3d",
        description="Prepare point-cloud datasets for 3DContextNet, train it and score it.",
        epilog=__doc__.split("\n\n")[1],
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    prepare = commands.add_parser("prepare", help="prepare a dataset for training")
    datasets = prepare.add_subparsers(dest="dataset", required=True, metavar="DATASET")
    prepare_s3dis.register(datasets)
    prepare_modelnet40.register(datasets)
    prepare_shapenet_part.register(datasets)
    train.register(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.run(args))


if __name__ == "__main__":
    sys.exit(main())
