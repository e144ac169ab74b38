"""``contextnet3d export``: a checkpoint's network as a deployable file (ONNX or
``torch.export``), with its input contract written beside it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

EXIT_USAGE, EXIT_IO = 2, 3


def register(commands: Any) -> None:
    p = commands.add_parser(
        "export", help="write a trained segmentation network as ONNX or a torch.export program",
        description="The graph is the network alone: input points (B, num_point, C) float32 in k-d order per pass, "
        "output logits (B, num_point, classes). The block covering, kd_order and averaging stay in preprocessing "
        "(see docs/inference.md). FILE.json records the contract. ONNX needs pip install 'contextnet3d[onnx]'.",
    )  # fmt: skip
    p.add_argument("checkpoint", type=Path, help="a run folder (its best.pt) or a .pt file")
    p.add_argument("--format", dest="fmt", choices=["onnx", "torch-export"], required=True)
    p.add_argument("--out", required=True, type=Path, help="the file to write (.onnx / .pt2)")
    p.add_argument("--check", action="store_true", help="ONNX: compare onnxruntime's output with PyTorch's (1e-4)")
    p.set_defaults(run=run_export)


def run_export(args: argparse.Namespace) -> int:
    from contextnet3d.inference import Predictor
    from contextnet3d.inference.export import check_onnx, export_model
    from contextnet3d.io import write_atomically

    try:
        predictor = Predictor.from_checkpoint(args.checkpoint, device="cpu")
        contract = export_model(predictor, args.out, args.fmt)
        contract["checkpoint"] = predictor.source
        if args.check and args.fmt == "onnx":
            contract["onnxruntime_max_abs_difference"] = check_onnx(predictor, args.out)
        sidecar = args.out.with_name(args.out.name + ".json")
        write_atomically(sidecar, lambda p: p.write_text(json.dumps(contract, indent=2) + "\n"))
    except ImportError as error:
        print(f"error: {error}; ONNX export needs pip install 'contextnet3d[onnx]'", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_IO
    print(f"{args.out}: {args.fmt}, input {contract['shape']} ({contract['channels']}), contract in {sidecar}")
    return 0
