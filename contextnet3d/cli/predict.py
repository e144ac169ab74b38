"""``contextnet3d predict``: label every original point of scans with a trained
segmentation network (over ``contextnet3d.inference``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from contextnet3d import DataFormatError

EXIT_DATA, EXIT_USAGE, EXIT_IO, EXIT_INTERRUPTED = 1, 2, 3, 130


def register(commands: Any) -> None:
    p = commands.add_parser(
        "predict", help="label every point of scans with a trained segmentation network",
        description="Cover each input with overlapping blocks, run the network on every pass and average the "
        "class probabilities per original point. Writes OUT/<name>.ply (coloured, with a label property), "
        "<name>.las/.laz for LAS input (classification set), <name>.labels.npy and <name>.summary.json "
        "(per-class counts; OA and mIoU when the input has labels). A rerun skips inputs already done.",
    )  # fmt: skip
    p.add_argument("checkpoint", type=Path, help="a run folder (its best.pt) or a .pt file")
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT", help="scene files or S3DIS room folders")
    p.add_argument("--out", required=True, type=Path, help="the output folder")
    p.add_argument("--stride", type=float, default=0.5, help="metres between block origins (default 0.5)")
    p.add_argument("--block-size", type=float, default=None,
                   help="block side in metres (default: the training blocks', as the checkpoint records)")  # fmt: skip
    p.add_argument("--batch-size", type=int, default=16, help="passes per forward call (default 16)")
    p.add_argument("--color-by", choices=["prediction", "truth", "error"], default="prediction",
                   help="colour of the PLY's points (truth and error need labelled input)")  # fmt: skip
    p.add_argument("--device", default="auto", help="auto, cpu, cuda, cuda:K")
    p.add_argument("--tile-size", type=float, default=None,
                   help="label tile by tile, tiles of this side in metres (scans larger than memory)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the blocks' shuffles")
    p.add_argument("--label-map", metavar="MAP", default=None,
                   help="score scan files' labels (LAS classification, a PLY label property) against the "
                   "network's classes: 'identity' when they are its class numbers, or a JSON/YAML file "
                   "{code: class name}; without it only S3DIS rooms are scored")  # fmt: skip
    p.add_argument("--features", choices=["pointnet", "centered"], default=None,
                   help="block centring the network was trained with (prepare s3dis --features); default: what "
                   "the checkpoint records, pointnet for older checkpoints that do not")  # fmt: skip
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars or per-input lines")
    p.set_defaults(run=run_predict)


def run_predict(args: argparse.Namespace) -> int:
    from contextnet3d.inference import PredictOptions, label_files

    progress = not args.quiet and sys.stderr.isatty()
    try:
        if args.tile_size is not None and args.tile_size <= 0:
            raise ValueError(f"--tile-size must be a positive number of metres, got {args.tile_size}")
        options = PredictOptions(
            block_size=args.block_size, stride=args.stride, batch_size=args.batch_size, seed=args.seed,
            features=args.features, probabilities=False, progress=progress,
        )  # fmt: skip
        label_files(
            args.checkpoint, args.inputs, args.out, options=options, color_by=args.color_by, device=args.device,
            tile_size=args.tile_size, label_map=args.label_map, progress=progress,
            report=None if args.quiet else print,
        )  # fmt: skip
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to continue (finished inputs are skipped)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (FileNotFoundError, PermissionError, IsADirectoryError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_IO
    except DataFormatError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_DATA
    except ValueError as error:
        # Checkpoint mismatches, bad options, unreadable formats.
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_IO
    return 0
