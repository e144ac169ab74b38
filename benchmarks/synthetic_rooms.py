"""The longer study behind `contextnet3d demo`, on the demo's synthetic rooms: how
the held-out scores move with the training budget and the seed, and the rows of
the paper's ablation table trained the demo's way.

    python benchmarks/synthetic_rooms.py budgets --steps 2500 5000 10000 --seeds 0 1 2
    python benchmarks/synthetic_rooms.py budgets --budgets 240 480       # seconds, as the demo
    python benchmarks/synthetic_rooms.py ablation --steps 2500
    python benchmarks/synthetic_rooms.py curves --png curves.png --runs "PointNet=OUT/ablation/runs/pointnet_semseg" ...

``budgets``: each (budget, seed) is one whole demo run (the demo's rooms, blocks and
recipe; only the length and the seed change; the seed draws the rooms and the
runs). A budget is a step count (``--steps``: the same on a busy machine as on an
idle one; the report gives the seconds it took) or seconds (``--budgets``: exactly
``contextnet3d demo --budget B --seed S``). The budget at which a doubling stops
paying (3DContextNet's mean gain under ``--flat``) is where the curves flatten.

``ablation``: the rows of Table 4 (``contextnet3d.train.experiments.ABLATION_ROWS``:
the three switches on tiny_semseg) and PointNet, each trained on the demo's blocks
with the demo's recipe for the same number of steps (or seconds, ``--budget``),
each scored on every point of the held-out area. The last 3DContextNet row is the
demo's network.

``curves``: the training loss and held-out block mIoU of run folders against the
step, one line each, as a PNG (docs/images/).

Results: OUT/study.json (every run's scores, steps, curves and machine) and
Markdown tables on stdout, for docs/demo.md.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

from contextnet3d.demo.pipeline import (
    POINTNET, DemoSettings, ModelSpec, Recipe, curve, generate, label_test_area, machine, prepare_blocks, run_demo, scores, train,
)  # fmt: skip
from contextnet3d.s3dis.room import CLASSES
from contextnet3d.train.experiments import ABLATION_ROWS, row_folder


def _demo_summary(report: dict[str, Any]) -> dict[str, Any]:
    return {
        "miou": report["miou"],
        "overall_accuracy": report["overall_accuracy"],
        "per_class_iou": report["per_class_iou"],
        "steps": {label: m["steps"] for label, m in report["models"].items()},
        "train_seconds": {label: m["train_seconds"] for label, m in report["models"].items()},
        "threads": {label: m["torch_threads"] for label, m in report["models"].items()},
        "curve": {label: m["curve"]["miou"] for label, m in report["models"].items()},
        "total_seconds": report["timings_s"]["total"],
        "machine": report["machine"],
    }


def budget_study(
    out: Path, budgets: list[float], seeds: list[int], *, in_steps: bool, evaluations: int
) -> list[dict[str, Any]]:  # fmt: skip
    """One whole demo run per (budget, seed); a budget is steps or seconds;
    ``evaluations`` validations on the held-out blocks draw each run's curve."""
    rows = []
    unit = "steps" if in_steps else "s"
    for budget in budgets:
        for seed in seeds:
            folder = out / f"{unit}_{budget:g}_seed_{seed}"
            length = {"steps": int(budget)} if in_steps else {"budget_s": budget}
            recipe = Recipe(evaluations=evaluations)
            report = run_demo(DemoSettings(out=folder, seed=seed, progress=False, recipe=recipe, **length))  # type: ignore[arg-type]
            rows.append({"budget": budget, "unit": unit, "seed": seed, **_demo_summary(report)})
            print(f"{budget:g} {unit} seed {seed}: {report['miou']}", flush=True)
    return rows


def _spread(values: list[float]) -> str:
    if len(values) == 1:
        return f"{values[0]:.3f}"
    return f"{statistics.mean(values):.3f} ± {statistics.stdev(values):.3f} ({min(values):.3f}-{max(values):.3f})"


def print_budgets(rows: list[dict[str, Any]], flat: float) -> None:
    labels = list(rows[0]["miou"])
    unit = rows[0]["unit"]
    print(
        "| budget | seeds | " + " | ".join(f"{m} mIoU" for m in labels) + " | "
        + " | ".join(f"{m} steps / training s" for m in labels) + " |"
    )  # fmt: skip
    print("| --- " * (2 + 2 * len(labels)) + "|")
    means = []
    for budget in sorted({r["budget"] for r in rows}):
        group = [r for r in rows if r["budget"] == budget]
        mious = [_spread([r["miou"][m] for r in group]) for m in labels]
        spent = [" / ".join(f"{r['steps'][m]} in {r['train_seconds'][m]:.0f} s" for r in group) for m in labels]
        seeds = " ".join(str(r["seed"]) for r in group)
        print(f"| {budget:g} {unit} | {seeds} | " + " | ".join(mious) + " | " + " | ".join(spent) + " |")
        means.append((budget, statistics.mean(r["miou"][labels[0]] for r in group)))
    for (b0, m0), (b1, m1) in zip(means, means[1:]):
        if m1 - m0 < flat:
            print(f"flat: {b0:g} -> {b1:g} {unit} gains {m1 - m0:+.3f} mean {labels[0]} mIoU (under {flat})")
            break


def ablation_specs(rows: list[str] | None = None) -> list[ModelSpec]:
    """Table 4's rows on the demo's 3DContextNet (tiny_semseg), then PointNet;
    ``rows`` keeps those named (all when None), in the table's order."""
    specs = [ModelSpec(name, "tiny_semseg", dict(switches), run_name=row_folder(name)) for name, switches in ABLATION_ROWS.items()]
    specs.append(POINTNET)
    if rows is None:
        return specs
    unknown = sorted(set(rows) - {s.label for s in specs})
    if unknown:
        raise SystemExit(f"no rows named {unknown}; the rows are {[s.label for s in specs]}")
    return [s for s in specs if s.label in rows]


def ablation_study(settings: DemoSettings, rows_wanted: list[str] | None = None) -> list[dict[str, Any]]:
    """Every row trained on the same blocks for the same budget and scored on every
    point of the held-out area; a finished row is read back from OUT/rows/."""
    out, budget, seed = settings.out, settings.budget_s, settings.seed
    raw = generate(settings)
    blocks = prepare_blocks(settings, raw)
    rows = []
    for spec in ablation_specs(rows_wanted):
        done = out / "rows" / f"{spec.folder}.json"
        if done.is_file():
            rows.append(json.loads(done.read_text()))
            continue
        trained = train(settings, spec, blocks, report=lambda line: None)
        rooms, predictions = label_test_area(settings, raw, [trained])
        scored = scores(rooms, predictions[spec.label])
        row = {
            "row": spec.label, "options": spec.options, "budget_s": budget, "budget_steps": settings.steps, "seed": seed,
            "miou": scored["miou"], "overall_accuracy": scored["overall_accuracy"],
            "per_class_iou": scored["per_class_iou"], "steps": trained["steps"],
            "train_seconds": trained["train_seconds"], "threads": trained["threads"],
            "parameters": trained["parameters"], "curve": [[s, v] for _, s, v in curve(trained["run_dir"])["miou"]],
            "machine": machine(),
        }  # fmt: skip
        done.parent.mkdir(parents=True, exist_ok=True)
        done.write_text(json.dumps(row, indent=2) + "\n")
        rows.append(row)
        print(f"{spec.label}: mIoU {row['miou']:.3f} after {row['steps']} steps", flush=True)
    return rows


def print_ablation(rows: list[dict[str, Any]]) -> None:
    base = rows[0]["miou"]
    print("| row | steps | training s | mIoU (every held-out point) | vs baseline | OA | held-out block mIoU per validation |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        held_out = " ".join(f"{v:.2f}" for _, v in r["curve"])
        print(
            f"| {r['row']} | {r['steps']} | {r['train_seconds']:.0f} | {r['miou']:.3f} | {r['miou'] - base:+.3f} "
            f"| {r['overall_accuracy']:.3f} | {held_out} |"
        )  # fmt: skip
    print()
    print("| class | " + " | ".join(r["row"] for r in rows) + " |")
    print("| --- " * (1 + len(rows)) + "|")
    for name in CLASSES:
        print(f"| {name} | " + " | ".join(f"{r['per_class_iou'][name]:.2f}" for r in rows) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/synthetic_rooms"))
    studies = parser.add_subparsers(dest="study", required=True)
    budgets = studies.add_parser("budgets", help="one whole demo run per (budget, seed)")
    lengths = budgets.add_mutually_exclusive_group(required=True)
    lengths.add_argument("--steps", type=int, nargs="+", help="training steps per model")
    lengths.add_argument("--budgets", type=float, nargs="+", help="training seconds per model (the demo's --budget)")
    budgets.add_argument("--seeds", type=int, nargs="+", default=[0])
    budgets.add_argument("--evaluations", type=int, default=Recipe().evaluations,
                         help="validations on the held-out blocks per run (the curve's points; the demo's by default)")  # fmt: skip
    budgets.add_argument("--flat", type=float, default=0.01, help="a doubling gaining less mIoU than this counts as flat")
    ablation = studies.add_parser("ablation", help="Table 4's rows and PointNet on the demo's blocks")
    ablation_length = ablation.add_mutually_exclusive_group()
    ablation_length.add_argument("--steps", type=int, default=2500, help="training steps per row (default 2500)")
    ablation_length.add_argument("--budget", type=float, default=None, help="training seconds per row instead")
    ablation.add_argument("--seed", type=int, default=0)
    ablation.add_argument("--rows", nargs="+", metavar="NAME",
                          help="only the rows of these names (default: all)")  # fmt: skip
    ablation.add_argument("--quick", action="store_true", help="the demo's --quick data and budget: a smoke run, not a measurement")
    curves = studies.add_parser("curves", help="the loss and held-out curves of run folders, against the step")
    curves.add_argument("--runs", nargs="+", required=True, metavar="LABEL=RUN", help="a label and a run folder")
    curves.add_argument("--png", type=Path, required=True)
    args = parser.parse_args()
    if args.study == "curves":
        from contextnet3d.demo.figures import training_curves

        runs = dict(item.split("=", 1) for item in args.runs)
        training_curves(args.png, {label: curve(Path(run)) for label, run in runs.items()}, against="steps")
        return
    out = args.out / args.study
    out.mkdir(parents=True, exist_ok=True)
    if args.study == "budgets":
        in_steps = args.steps is not None
        rows = budget_study(
            out, sorted(args.steps if in_steps else args.budgets), args.seeds, in_steps=in_steps,
            evaluations=args.evaluations,
        )  # fmt: skip
        print_budgets(rows, args.flat)
    else:
        if args.quick:
            settings = DemoSettings.quick_run(out, seed=args.seed, progress=False)
        elif args.budget is not None:
            settings = DemoSettings(out=out, budget_s=args.budget, seed=args.seed, progress=False)
        else:
            settings = DemoSettings(out=out, steps=args.steps, seed=args.seed, progress=False)
        rows = ablation_study(settings, args.rows)
        print_ablation(rows)
    (out / "study.json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
