"""The longer study behind `contextnet3d demo`: how the two networks' held-out
scores move with the training budget on the demo's synthetic rooms.

Each budget is one whole demo run (the same rooms, blocks, recipe and seed as
`contextnet3d demo`, only the budget changes), so a row is exactly what a user
would see with `contextnet3d demo --budget B`: every point of the held-out area
labelled. The budget at which a longer run stops paying (the gain in
3DContextNet's mIoU falls under --flat) is where the curves flatten.

    python benchmarks/synthetic_rooms.py --budgets 240 480 --out benchmarks/results/synthetic_rooms

Results: OUT/study.json (every run's report summary) and a Markdown table on
stdout, for docs/demo.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from contextnet3d.demo.pipeline import DemoSettings, run_demo


def _summary(report: dict[str, Any]) -> dict[str, Any]:
    return {
        "miou": report["miou"],
        "overall_accuracy": report["overall_accuracy"],
        "per_class_iou": report["per_class_iou"],
        "steps": {label: m["steps"] for label, m in report["models"].items()},
        "train_seconds": {label: m["train_seconds"] for label, m in report["models"].items()},
        "total_seconds": report["timings_s"]["total"],
        "machine": report["machine"],
    }


def budget_study(out: Path, budgets: list[float], seed: int) -> list[dict[str, Any]]:
    rows = []
    for budget in budgets:
        report = run_demo(DemoSettings(out=out / f"budget_{budget:g}", budget_s=budget, seed=seed, progress=False))
        rows.append({"budget_s": budget, **_summary(report)})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/synthetic_rooms"))
    parser.add_argument("--budgets", type=float, nargs="*", default=[120.0, 240.0, 480.0, 960.0])
    parser.add_argument("--flat", type=float, default=0.01, help="a doubling gaining less mIoU than this counts as flat")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = budget_study(args.out, sorted(args.budgets), args.seed)
    print("| budget | 3DContextNet mIoU | PointNet mIoU | 3DContextNet steps | PointNet steps | whole run |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        (c, p) = r["miou"]
        print(f"| {r['budget_s']:g} s | {r['miou'][c]:.3f} | {r['miou'][p]:.3f} | {r['steps'][c]} | {r['steps'][p]} | {r['total_seconds']:.0f} s |")
    for before, after in zip(rows, rows[1:]):
        c = next(iter(after["miou"]))
        gain = after["miou"][c] - before["miou"][c]
        if gain < args.flat:
            print(f"flat: {before['budget_s']:g} s -> {after['budget_s']:g} s gains {gain:+.3f} mIoU (under {args.flat})")
            break
    (args.out / "study.json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
