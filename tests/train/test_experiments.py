"""6-fold cross-validation and the ablation table: each run is an ordinary run folder,
done runs are kept on a rerun, folds pool their confusion counts, and ablation rows
differ only in the paper's three switches."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from contextnet3d.cli import main
from contextnet3d.train.config import ConfigError, load_config
from contextnet3d.train.experiments import ABLATION_ROWS, ABLATION_VARIANTS, ablation, cross_validate

QUICK = ["data.num_points=256", "optim.batch_size=4", "data.workers=0", "run.max_steps=2"]


def test_cross_validation_pools_the_folds_confusion_counts(synthetic_s3dis: Path, tmp_path: Path) -> None:
    out = tmp_path / "cv"
    lines: list[str] = []
    result = cross_validate("tiny_semseg", synthetic_s3dis, out, overrides=QUICK, folds=(1, 2),
                            progress=False, log=lines.append)  # fmt: skip
    folds = [np.array(json.loads((out / f"fold_{k}" / "results.json").read_text())["val"]["confusion"]) for k in (1, 2)]
    pooled = np.array(result["pooled"]["confusion"])
    np.testing.assert_array_equal(pooled, folds[0] + folds[1])
    assert pooled.sum() == folds[0].sum() + folds[1].sum() > 0
    tp, gt, pred = np.diag(pooled), pooled.sum(1), pooled.sum(0)
    present = gt + pred - tp > 0
    assert result["pooled"]["miou"] == pytest.approx(np.mean(tp[present] / (gt + pred - tp)[present]))
    assert result["pooled"]["overall_accuracy"] == pytest.approx(tp.sum() / pooled.sum())
    # Each fold held its own area out.
    for k in (1, 2):
        assert load_config(out / f"fold_{k}" / "config.yaml").data.test_area == k

    again: list[str] = []
    assert cross_validate("tiny_semseg", synthetic_s3dis, out, overrides=QUICK, folds=(1, 2),
                          progress=False, log=again.append) == result  # fmt: skip
    assert all("done already" in line for line in again)


def test_cross_validation_is_for_s3dis(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="S3DIS"):
        cross_validate("tiny_cls", tmp_path, tmp_path / "cv", folds=(1,), progress=False)


def test_the_cv_command_prints_the_pooled_table(synthetic_s3dis: Path, tmp_path: Path, capsys) -> None:
    argv = ["cv", "tiny_semseg", "--data", str(synthetic_s3dis), "--out", str(tmp_path / "cv"),
            "--folds", "1,2", "-q", *[a for s in QUICK for a in ("--set", s)]]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "2-fold" in out and "ceiling" in out
    assert (tmp_path / "cv" / "cv.json").is_file() and (tmp_path / "cv" / "cv.csv").is_file()


@pytest.mark.slow
def test_ablation_trains_every_row_with_only_the_switches_changed(synthetic_s3dis: Path, tmp_path: Path) -> None:
    out = tmp_path / "ablation"
    sets = [*QUICK, "data.test_area=2", "run.max_steps=1"]
    table = ablation("tiny_semseg", synthetic_s3dis, out, overrides=sets, variants=True, progress=False,
                     log=lambda _: None)  # fmt: skip
    assert list(table) == [*ABLATION_ROWS, *ABLATION_VARIANTS]
    configs = {p.name: load_config(p / "config.yaml") for p in out.iterdir()}
    assert len(configs) == len(ABLATION_ROWS) + len(ABLATION_VARIANTS)
    reference = load_config("tiny_semseg", sets)
    for config in configs.values():
        # Everything but the model's switches is the same run.
        assert (config.data, config.optim, config.run, config.augment) == (
            reference.data, reference.optim, reference.run, reference.augment
        )
    switches = sorted(tuple(sorted(c.model.options.items())) for c in configs.values())
    expected = sorted(tuple(sorted(r.items())) for r in ABLATION_ROWS.values())
    full = ABLATION_ROWS["All three (3DContextNet)"]
    expected += sorted(tuple(sorted({**full, **v}.items())) for v in ABLATION_VARIANTS.values())
    assert switches == sorted(expected)
    assert all(row["miou"] is not None for row in table.values())


def test_ablation_needs_a_contextnet_model(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="3DContextNet"):
        ablation("tiny_semseg", tmp_path, tmp_path / "a", overrides=["model.name=pointnet_semseg"], progress=False)
