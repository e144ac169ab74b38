"""The demo's report: the pictures it draws and one self-contained HTML page (the
tables inline, the PNGs beside it in ``figures/``, referenced relatively)."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np

from contextnet3d.demo import figures
from contextnet3d.io import write_atomically
from contextnet3d.s3dis.room import CLASSES


def write_figures(
    folder: Path, rooms: list[Any], predictions: dict[str, list[np.ndarray]], trained: list[dict[str, Any]]
) -> dict[str, Any]:
    """The legend, the training curves and one comparison per held-out room; returns
    their paths relative to the output folder (``figures/...``)."""
    folder.mkdir(parents=True, exist_ok=True)
    out: dict[str, Any] = {"legend": figures.legend(folder / "legend.png"), "rooms": []}
    from contextnet3d.demo.pipeline import curve

    curves = {t["label"]: curve(t["run_dir"]) for t in trained}
    out["curves"] = figures.training_curves(folder / "training_curves.png", curves)
    for k, room in enumerate(rooms):
        panels = {"ground truth": room.label, **{label: labels[k] for label, labels in predictions.items()}}
        path = folder / f"{room.area}_{room.name}.png"
        out["rooms"].append(figures.room_comparison(path, room.xyz, panels, title=f"{room.area}/{room.name}"))

    def relative(value: Any) -> Any:
        if isinstance(value, list):
            return [relative(v) for v in value]
        return f"{folder.name}/{Path(value).name}"

    return {key: relative(value) for key, value in out.items()}


def _number(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def iou_table(summary: dict[str, Any]) -> list[list[str]]:
    """Rows: a header, then one per model: mIoU, OA and the 13 per-class IoUs."""
    rows = [["model", "mIoU", "OA", *CLASSES]]
    for label, per_class in summary["per_class_iou"].items():
        rows.append([
            label, _number(summary["miou"][label]), _number(summary["overall_accuracy"][label]),
            *(_number(per_class[c], 2) for c in CLASSES),
        ])  # fmt: skip
    return rows


def format_table(rows: list[list[str]]) -> str:
    """A plain-text table for the terminal."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(cell.rjust(w) for cell, w in zip(row, widths)) for row in rows)


def _html_table(rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows[1:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_html(path: Path, summary: dict[str, Any]) -> Path:
    """The one-page report: verdict, IoU table, models, timings, machine, pictures."""
    first, second = list(summary["per_class_iou"])[:2]
    bar = summary["bar"]
    verdict = (
        f"{first} mIoU {_number(summary['contextnet_miou'])} against {second} "
        f"{_number(summary['pointnet_miou'])} on every point of {summary['test_area']} "
        f"({summary['test_points']:,} points, rooms {', '.join(summary['test_rooms'])})."
    )
    bar_line = (
        f"Bar: {first} mIoU &ge; {bar['miou']} &mdash; {'reached' if bar['passed'] else 'not reached'} in this run"
        + (" (a --quick run: a short budget, not a measurement)" if summary["quick"] else "")
        + f"; every class holds &ge; 0.5 % of the held-out points: {'yes' if bar['every_class_at_least_0_5_percent'] else 'no'}."
    )
    models = [["model", "network", "parameters", "steps", "training s", "held-out block mIoU (last)"]]
    for label, m in summary["models"].items():
        scored = m["curve"]["miou"]
        models.append([label, m["name"], f"{m['parameters']:,}", str(m["steps"]), f"{m['train_seconds']:.0f}", _number(scored[-1][2] if scored else None)])
    timings = [["stage", "seconds"], *([k, f"{v:.1f}"] for k, v in summary["timings_s"].items())]
    shares = [["class", "share of held-out points"], *([c, f"{100 * v:.1f} %"] for c, v in summary["class_share"].items())]
    m = summary["machine"]
    machine = (
        f"{html.escape(str(m['cpu']))}, {m['cores']} cores ({m['torch_threads']} torch threads), torch {m['torch']}, "
        f"Python {m['python']}; load average at the end {m['load_average_1m']}"
    )
    recipe = ", ".join(f"{k} {v}" for k, v in summary["recipe"].items())
    files = summary["artefacts"]
    pictures = "".join(f'<figure><img src="{html.escape(p)}" alt="{html.escape(p)}"></figure>' for p in files["figures"]["rooms"])
    plys = "".join(
        f'<li>{html.escape(label)}: ' + ", ".join(f'<a href="{html.escape(p)}">{html.escape(Path(p).name)}</a>' for p in paths) + "</li>"
        for label, paths in files["ply"].items()
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>contextnet3d demo</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }}
th, td {{ border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; }}
th:first-child, td:first-child {{ text-align: left; }}
img {{ max-width: 100%; }} figure {{ margin: 1em 0; }}
</style></head><body>
<h1>contextnet3d demo: 3DContextNet against PointNet on synthetic S3DIS rooms</h1>
<p>{html.escape(verdict)}</p>
<p>{bar_line}</p>
<h2>IoU per class (every point of the held-out area)</h2>
{_html_table(iou_table(summary))}
<img src="{html.escape(files['figures']['legend'])}" alt="class legend">
<h2>Rooms: ground truth beside each model</h2>
{pictures}
<h2>Training</h2>
<p>Both models: the same blocks, points per block, recipe and a budget of {summary['budget_s']:.0f} training seconds each.
Recipe: {html.escape(recipe)}.</p>
{_html_table(models)}
<img src="{html.escape(files['figures']['curves'])}" alt="training curves">
<h2>Held-out class shares</h2>
{_html_table(shares)}
<h2>Timings</h2>
{_html_table(timings)}
<p>Machine: {machine}.</p>
<h2>Predictions (PLY: x y z, class colour, label, truth)</h2>
<ul>{plys}</ul>
<p>Numbers: <a href="report.json">report.json</a>.</p>
</body></html>
"""
    write_atomically(path, lambda p: p.write_text(page, encoding="utf-8"))
    return path
