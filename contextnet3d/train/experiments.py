"""Experiments made of several training runs: S3DIS 6-fold cross-validation and the
paper's ablation table. Each run is an ordinary run folder under ``OUT``; a run with
``results.json`` is done and kept, a run with a checkpoint is resumed, so an
interrupted experiment continues run by run."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from contextnet3d.metrics import ConfusionMatrix
from contextnet3d.models.config import PRESETS
from contextnet3d.train.config import ConfigError, TrainConfig, load_config
from contextnet3d.train.loop import Trainer
from contextnet3d.train.tasks import json_number

#: The rows of the paper's ablation table (Table 4, S3DIS Area 6): which of the three
#: components are on, in the paper's order.
ABLATION_ROWS: dict[str, dict[str, bool]] = {
    "Baseline with k-d tree guided": dict(local_cues=False, global_cues=False, progressive=False),
    "Only Progressively Aggregation": dict(local_cues=False, global_cues=False, progressive=True),
    "Only Global Cues": dict(local_cues=False, global_cues=True, progressive=False),
    "Only Local Cues": dict(local_cues=True, global_cues=False, progressive=False),
    "Global Cues and Progressively Aggregation": dict(local_cues=False, global_cues=True, progressive=True),
    "Local Cues and Progressively Aggregation": dict(local_cues=True, global_cues=False, progressive=True),
    "Local and Global Cues": dict(local_cues=True, global_cues=True, progressive=False),
    "All three (3DContextNet)": dict(local_cues=True, global_cues=True, progressive=True),
}
#: Choices the paper leaves open, measured as extra rows of the full model with
#: ``--variants``: the literal eq. 2 gate (identity) and a linear gate against the
#: SE gate the presets use, and not passing g(Y) between levels.
ABLATION_VARIANTS: dict[str, dict[str, Any]] = {
    "Full, gate = identity (eq. 2 literally)": dict(gate="identity"),
    "Full, gate = linear": dict(gate="linear"),
    "Full, no region representation passed on": dict(pass_region_representation=False),
}


def row_folder(name: str) -> str:
    """A row's run folder: its name in lower case, non-alphanumerics as ``_``."""
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_").replace("__", "_")


def run_or_resume(
    config: TrainConfig, data_dir: Path, run_dir: Path, *, progress: bool,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:  # fmt: skip
    """The results of ``run_dir``: read when done, else trained (resumed when a
    checkpoint exists)."""
    results = run_dir / "results.json"
    if results.is_file():
        log(f"{run_dir}: done already, kept")
        return json.loads(results.read_text())  # type: ignore[no-any-return]
    resume = (run_dir / "checkpoints" / "last.pt").is_file()
    log(f"{run_dir}: {'resuming' if resume else 'training'}")
    Trainer(config, data_dir, run_dir, resume=resume, progress=progress).fit()
    return json.loads(results.read_text())  # type: ignore[no-any-return]


def cross_validate(
    config_name: str, data_dir: Path, out: Path, *, overrides: Sequence[str] = (),
    folds: Sequence[int] = (1, 2, 3, 4, 5, 6), progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:  # fmt: skip
    """S3DIS k-fold: for each fold train on the other areas and score the held-out
    area; the table pools the confusion counts of every fold, as the paper does."""
    pooled: ConfusionMatrix | None = None
    per_fold: dict[str, Any] = {}
    for k in folds:
        config = load_config(config_name, [*overrides, f"data.test_area={k}"])
        if config.task != "semseg":
            raise ConfigError(f"cross-validation is S3DIS's protocol; {config_name} is a {config.task} config")
        results = run_or_resume(config, data_dir, out / f"fold_{k}", progress=progress, log=log)
        matrix = ConfusionMatrix.from_matrix(np.asarray(results["val"]["confusion"], dtype=np.int64))
        pooled = matrix if pooled is None else pooled + matrix
        per_fold[f"Area_{k}"] = {key: results["val"][key] for key in ("miou", "overall_accuracy", "mean_class_accuracy")}
    assert pooled is not None
    from contextnet3d.s3dis import CLASSES

    pooled_summary = {
        "folds": list(folds),
        "miou": json_number(pooled.miou),
        "overall_accuracy": json_number(pooled.overall_accuracy),
        "mean_class_accuracy": json_number(pooled.mean_class_accuracy),
        "iou": {name: json_number(v) for name, v in zip(CLASSES, pooled.iou)},
        "confusion": pooled.matrix.cpu().tolist(),
    }
    return {"folds": per_fold, "pooled": pooled_summary}


def ablation(
    config_name: str, data_dir: Path, out: Path, *, overrides: Sequence[str] = (),
    variants: bool = False, progress: bool = True, log: Callable[[str], None] = print,
) -> dict[str, dict[str, Any]]:  # fmt: skip
    """Trains each row of the paper's ablation table with the same config, budget and
    seed (only the three switches differ) and returns each row's validation summary."""
    base = load_config(config_name, overrides)
    if base.model.name not in PRESETS:
        raise ConfigError(
            f"the ablation switches belong to 3DContextNet; model.name={base.model.name!r} is not one of its presets"
        )
    rows = dict(ABLATION_ROWS)
    if variants:
        full = ABLATION_ROWS["All three (3DContextNet)"]
        rows.update({name: {**full, **extra} for name, extra in ABLATION_VARIANTS.items()})
    table: dict[str, dict[str, Any]] = {}
    for name, switches in rows.items():
        sets = [f"model.options.{key}={value}" for key, value in switches.items()]
        config = load_config(config_name, [*overrides, *sets])
        results = run_or_resume(config, data_dir, out / row_folder(name), progress=progress, log=log)
        table[name] = results["val"]
    return table
