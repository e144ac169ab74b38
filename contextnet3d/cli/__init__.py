"""The ``contextnet3d`` command. Each command group lives in its own module
and registers its subcommands on the parser; ``main`` returns the exit code.

Exit codes (the same as ``contextnet3d-blocks``): 0 done; 1 some rooms failed
on their data (the others were prepared); 2 bad arguments; 3 a file or folder
could not be read or written, or another run holds OUT; 130 interrupted
(Ctrl-C; rerun the same command to resume).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import contextnet3d
from contextnet3d.cli import demo, prepare_modelnet40, prepare_s3dis, prepare_scenes, prepare_shapenet_part, train
from contextnet3d.cli import export, predict


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="contextnet3d",
        description="Prepare point-cloud datasets for 3DContextNet, train it and score it.",
        epilog=__doc__.split("\n\n")[1],
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {contextnet3d.__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    prepare = commands.add_parser("prepare", help="prepare a dataset for training")
    datasets = prepare.add_subparsers(dest="dataset", required=True, metavar="DATASET")
    prepare_s3dis.register(datasets)
    prepare_scenes.register(datasets)
    prepare_modelnet40.register(datasets)
    prepare_shapenet_part.register(datasets)
    train.register(commands)
    predict.register(commands)
    export.register(commands)
    demo.register(commands)
    return parser


#: Exit code of a run stopped by Ctrl-C, as shells report SIGINT (128 + 2).
EXIT_INTERRUPTED = 130


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except KeyboardInterrupt:
        # Every file under a final name is whole and the output lock is
        # released with the process, so the same command picks up from here.
        print("\ninterrupted; rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
