"""``contextnet3d demo --quick`` writes every artefact: report.json with its keys,
an HTML page whose references exist, PNGs that decode, a PLY per held-out room
and model holding every point of the room."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contextnet3d.demo.export import read_ply
from contextnet3d.s3dis import CLASSES, load_room

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], int]:
    from contextnet3d.cli import main

    out = tmp_path_factory.mktemp("demo") / "out"
    code = main(["demo", "--quick", "--out", str(out), "--quiet", "--seed", "1"])
    return out, json.loads((out / "report.json").read_text()), code


def test_the_quick_demo_succeeds(demo: tuple[Path, dict[str, Any], int]) -> None:
    assert demo[2] == 0


def test_report_json_holds_the_scores_timings_and_machine(demo: tuple[Path, dict[str, Any], int]) -> None:
    _, report, _ = demo
    for key in ("contextnet_miou", "pointnet_miou", "per_class_iou", "overall_accuracy", "timings_s", "machine"):
        assert key in report
    assert set(report["per_class_iou"]) == {"3DContextNet", "PointNet"}
    for per_class in report["per_class_iou"].values():
        assert list(per_class) == list(CLASSES)
    for label in ("3DContextNet", "PointNet"):
        assert 0.0 <= report["overall_accuracy"][label] <= 1.0
    assert 0.0 <= report["contextnet_miou"] <= 1.0 and 0.0 <= report["pointnet_miou"] <= 1.0
    assert {"generate", "prepare", "label", "report", "total"} <= set(report["timings_s"])
    assert {"cpu", "cores", "torch"} <= set(report["machine"])
    assert report["quick"] is True
    # Both models trained for the same budget (the run stops at the first step past it).
    for model in report["models"].values():
        assert model["steps"] >= 1 and model["train_seconds"] > 0


def test_report_mious_agree_with_the_plys(demo: tuple[Path, dict[str, Any], int]) -> None:
    """The mIoU in the report, recomputed here from the PLYs' label and truth columns."""
    out, report, _ = demo
    for label, paths in report["artefacts"]["ply"].items():
        rows = np.concatenate([read_ply(out / p) for p in paths])
        truth, predicted = rows["truth"].astype(np.int64), rows["label"].astype(np.int64)
        ious = []
        for c in range(len(CLASSES)):
            union = np.sum((truth == c) | (predicted == c))
            if union:
                ious.append(np.sum((truth == c) & (predicted == c)) / union)
        expected = report["contextnet_miou"] if label == "3DContextNet" else report["pointnet_miou"]
        assert np.mean(ious) == pytest.approx(expected, abs=1e-9)


def test_html_references_files_that_exist(demo: tuple[Path, dict[str, Any], int]) -> None:
    out, _, _ = demo
    page = (out / "report.html").read_text()
    references = re.findall(r'(?:src|href)="([^"]+)"', page)
    assert any(r.endswith(".png") for r in references) and any(r.endswith(".ply") for r in references)
    for reference in references:
        assert (out / reference).is_file(), reference
    assert "3DContextNet" in page and "PointNet" in page


def test_pngs_decode(demo: tuple[Path, dict[str, Any], int]) -> None:
    import matplotlib.image

    out, report, _ = demo
    figures = report["artefacts"]["figures"]
    paths = [figures["legend"], figures["curves"], *figures["rooms"]]
    assert len(figures["rooms"]) == len(report["test_rooms"])
    for path in paths:
        image = matplotlib.image.imread(out / path)
        assert image.ndim == 3 and image.shape[0] > 50 and image.shape[1] > 50


def test_plys_hold_every_held_out_point(demo: tuple[Path, dict[str, Any], int]) -> None:
    out, report, _ = demo
    for label, paths in report["artefacts"]["ply"].items():
        assert len(paths) == len(report["test_rooms"])
        for path in paths:
            rows = read_ply(out / path)
            area, room_name = Path(path).stem.split("_", 2)[:2], Path(path).stem.split("_", 2)[2]
            room = load_room(out / "raw" / "_".join(area) / room_name)
            assert len(rows) == len(room)
            raw = room.xyz.astype(np.float64) + room.offset
            np.testing.assert_allclose(np.column_stack([rows["x"], rows["y"], rows["z"]]), raw, atol=1e-4)
            np.testing.assert_array_equal(rows["truth"], room.label)
            assert rows["label"].max() < len(CLASSES)


def test_a_rerun_reuses_the_data_and_the_trained_runs(demo: tuple[Path, dict[str, Any], int]) -> None:
    from contextnet3d.cli import main

    out, report, _ = demo
    stamp = (out / "raw" / "synthetic.json").stat().st_mtime_ns
    assert main(["demo", "--quick", "--out", str(out), "--quiet", "--seed", "1"]) == 0
    again = json.loads((out / "report.json").read_text())
    assert (out / "raw" / "synthetic.json").stat().st_mtime_ns == stamp
    assert again["contextnet_miou"] == pytest.approx(report["contextnet_miou"])
    assert again["pointnet_miou"] == pytest.approx(report["pointnet_miou"])


def test_a_bad_budget_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from contextnet3d.cli import main

    assert main(["demo", "--quick", "--out", str(tmp_path / "x"), "--budget", "0"]) == 2
    assert "--budget" in capsys.readouterr().err


def test_a_step_budget_trains_each_model_exactly_that_many_steps_in_its_own_folder(tmp_path: Path) -> None:
    # The longer study's footing (benchmarks/synthetic_rooms.py): a step count,
    # the same on a busy machine as on an idle one; two specs of one preset
    # (ablation rows) train in their own run folders.
    from contextnet3d.demo.pipeline import DemoSettings, ModelSpec, generate, prepare_blocks, train

    settings = DemoSettings.quick_run(tmp_path / "out", steps=4, progress=False)
    blocks = prepare_blocks(settings, generate(settings))
    plain = ModelSpec("Baseline", "tiny_semseg", {"local_cues": False, "global_cues": False}, run_name="baseline")
    full = ModelSpec("Full", "tiny_semseg")
    for spec in (plain, full):
        trained = train(settings, spec, blocks, report=lambda line: None)
        assert trained["steps"] == trained["planned_steps"] == 4
        assert (tmp_path / "out" / "runs" / spec.folder / "results.json").is_file()
    assert sorted(p.name for p in (tmp_path / "out" / "runs").iterdir()) == ["baseline", "tiny_semseg"]
