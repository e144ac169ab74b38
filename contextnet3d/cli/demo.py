"""``contextnet3d demo``: synthetic areas -> Rust preparation -> 3DContextNet and
PointNet trained for the same budget -> every held-out point labelled -> report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


EXIT_USAGE = 2


def register(commands: Any) -> None:
    p = commands.add_parser(
        "demo", help="see the whole system work on synthetic rooms, in minutes, on a CPU",
        description="Generate synthetic S3DIS areas, prepare them with the Rust code, train a CPU-sized "
        "3DContextNet and the PointNet baseline on the same blocks for the same budget, label every point "
        "of the held-out area and write OUT/report.html, report.json, figures/*.png and predictions/*/*.ply. "
        "A rerun with the same options resumes.",
    )  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("contextnet3d-demo"), help="output folder (default ./contextnet3d-demo)")
    p.add_argument("--quick", action="store_true", help="a short run (small data, 10 s per model): every artefact, no measurement")
    p.add_argument("--budget", type=float, default=None, metavar="SECONDS",
                   help="training seconds per model (default 240, --quick 10)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the rooms and the runs")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars")
    p.set_defaults(run=run_demo_command)


def run_demo_command(args: argparse.Namespace) -> int:
    from contextnet3d.demo.pipeline import DemoSettings, run_demo
    from contextnet3d.demo.report import format_table, iou_table
    from contextnet3d.cli.train import run_guarded

    if args.budget is not None and args.budget <= 0:
        print(f"error: --budget must be > 0 seconds, got {args.budget}", file=sys.stderr)
        return EXIT_USAGE
    if args.seed < 0:
        print(f"error: --seed must be >= 0, got {args.seed}", file=sys.stderr)
        return EXIT_USAGE
    changes: dict[str, Any] = {"seed": args.seed, "progress": not args.quiet and sys.stderr.isatty()}
    if args.budget is not None:
        changes["budget_s"] = args.budget
    settings = DemoSettings.quick_run(args.out, **changes) if args.quick else DemoSettings(out=args.out, **changes)
    def work() -> int:
        summary = run_demo(settings, report=print)
        print()
        print(format_table(iou_table(summary)))
        first = next(iter(summary["per_class_iou"]))
        verdict = "reached" if summary["bar"]["passed"] else "not reached"
        print(f"\n{first} mIoU {summary['contextnet_miou']:.3f} (bar 0.50 {verdict}), PointNet {summary['pointnet_miou']:.3f}; "
              f"{summary['timings_s']['total']:.0f} s in all")  # fmt: skip
        print(f"report: {args.out / 'report.html'}")
        return 0

    # A rerun reuses the rooms, the blocks and the finished runs, and resumes a killed one.
    return run_guarded(work, interrupted="interrupted; rerun the same command to resume (finished stages are kept)")
