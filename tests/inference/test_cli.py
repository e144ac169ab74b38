"""contextnet3d predict, evaluate --whole-rooms and export from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from contextnet3d.cli import main
from contextnet3d.inference import PredictOptions, Predictor, predict_scene
from contextnet3d.s3dis import read_room_file


def test_predict_labels_inputs_and_reports_exit_codes(tiny_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data, run = tiny_run
    room = data / "rooms" / "Area_1" / "room_1.room"
    assert main(["predict", str(run), str(room), "--out", str(tmp_path / "out"), "--device", "cpu", "--color-by", "error"]) == 0
    assert "points labelled" in capsys.readouterr().out
    assert (tmp_path / "out" / "Area_1_room_1.labels.npy").is_file()
    assert main(["predict", str(run), str(tmp_path / "missing.las"), "--out", str(tmp_path / "o2")]) == 3
    assert "missing.las not found" in capsys.readouterr().err
    scan = tmp_path / "grey.npy"
    np.save(scan, np.random.default_rng(0).uniform(0, 2, (300, 3)))
    assert main(["predict", str(run), str(scan), "--out", str(tmp_path / "o3"), "--device", "cpu"]) == 2
    err = capsys.readouterr().err
    assert "grey.npy has no colour" in err and "best.pt" in err
    assert main(["predict", str(run), str(room), "--out", str(tmp_path / "o4"), "--stride", "3"]) == 2
    assert "stride" in capsys.readouterr().err


def test_evaluate_whole_rooms_scores_every_point_beside_the_block_protocol(
    tiny_run: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    data, run = tiny_run
    assert main(["evaluate", str(run), "--data", str(data), "--device", "cpu", "--whole-rooms"]) == 0
    printed = capsys.readouterr().out
    assert "PointNet's protocol" in printed and "Every original point of 1 rooms" in printed
    results = json.loads((run / "checkpoints" / "best.test.json").read_text())
    whole = results["whole_rooms"]
    # The reference: the test area's one room labelled by predict_scene, its
    # confusion counted here.
    room = read_room_file(data / "rooms" / "Area_2" / "room_1.room")
    predictor = Predictor.from_checkpoint(run, device="cpu")
    # evaluate batches as the run did (optim.batch_size 4).
    labels = predict_scene(predictor, room, PredictOptions(batch_size=4, probabilities=False)).labels
    truth = room.label.astype(np.int64)
    confusion = np.zeros((13, 13), np.int64)
    np.add.at(confusion, (truth, labels), 1)
    assert whole["points"] == len(room) and whole["confusion"] == confusion.tolist()
    assert whole["overall_accuracy"] == pytest.approx(np.trace(confusion) / len(room))
    assert "miou" in results and results["miou"] is not None  # the block protocol, still there


@pytest.mark.slow
def test_export_onnx_matches_pytorch_to_1e_4(tiny_run: tuple[Path, Path], tmp_path: Path) -> None:
    onnxruntime = pytest.importorskip("onnxruntime", reason="the onnx extra is not installed")
    pytest.importorskip("onnxscript", reason="the onnx extra is not installed")
    _, run = tiny_run
    out = tmp_path / "model.onnx"
    assert main(["export", str(run), "--format", "onnx", "--out", str(out), "--check"]) == 0
    contract = json.loads((tmp_path / "model.onnx.json").read_text())
    assert contract["shape"] == ["batch", 256, 9] and contract["onnxruntime_max_abs_difference"] <= 1e-4
    # An input the export never saw: a real batch of five passes in k-d order.
    from contextnet3d.inference.export import example_input

    predictor = Predictor.from_checkpoint(run, device="cpu")
    x = example_input(predictor, batch=5, seed=42)
    with torch.no_grad():
        expected = predictor.model(x).numpy()
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    np.testing.assert_allclose(session.run(["logits"], {"points": x.numpy()})[0], expected, atol=1e-4, rtol=0)


@pytest.mark.slow
def test_export_torch_program_loads_and_matches(tiny_run: tuple[Path, Path], tmp_path: Path) -> None:
    _, run = tiny_run
    out = tmp_path / "model.pt2"
    assert main(["export", str(run), "--format", "torch-export", "--out", str(out)]) == 0
    from contextnet3d.inference.export import example_input

    predictor = Predictor.from_checkpoint(run, device="cpu")
    x = example_input(predictor, batch=3, seed=7)
    with torch.no_grad():
        np.testing.assert_allclose(torch.export.load(str(out)).module()(x).numpy(), predictor.model(x).numpy(), atol=1e-5)
