"""The training loop end to end on small prepared S3DIS folders: it learns, it
stops with a message on a diverged loss, its folder and data errors say what to do,
``evaluate`` reproduces its last validation, and a run killed with SIGKILL resumes
to the very weights of a run that was never stopped."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from contextnet3d import DataFormatError
from contextnet3d.cli import main
from contextnet3d.s3dis import collect
from contextnet3d.train import Trainer, TrainingDiverged, load_config
from contextnet3d.train.checkpoints import load_checkpoint
from contextnet3d.train.loop import RunFolderError

from .conftest import subprocess_env

SMALL = ["data.test_area=2", "data.num_points=256", "optim.batch_size=4", "data.workers=0"]


def _history(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def test_a_tiny_run_learns_a_real_room_and_overfits_it(same_room_twice: Path, tmp_path: Path) -> None:
    # Area_2 is the same room as Area_1: validation scores the blocks trained on.
    config = load_config(
        "tiny_semseg",
        ["data.test_area=2", "data.num_points=1024", "optim.batch_size=7", "optim.epochs=40",
         "optim.lr=0.01", "run.eval_every=20", "data.workers=0"],
    )  # fmt: skip
    summary = Trainer(config, same_room_twice, tmp_path / "run", progress=False).fit()
    history = _history(tmp_path / "run")
    assert len(history) == 40 and history[-1]["step"] == 80
    assert history[-1]["train_loss"] < 0.5 * history[0]["train_loss"]
    assert summary["overall_accuracy"] > 0.85
    assert summary == history[-1]["val"]


def test_the_run_folder_holds_config_logs_checkpoints_and_events(synthetic_s3dis: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    config = load_config("tiny_semseg", [*SMALL, "optim.epochs=2"])
    Trainer(config, synthetic_s3dis, run, progress=False).fit()
    assert load_config(run / "config.yaml") == config
    assert [r["epoch"] for r in _history(run)] == [1, 2]
    assert {"epoch", "step", "train_loss", "val", "lr", "seconds"} <= set(_history(run)[0])
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    last = load_checkpoint(run / "checkpoints" / "last.pt")
    assert (last["epoch"], last["step_in_epoch"]) == (2, 0)
    assert {"model", "optimizer", "scheduler", "scaler", "rng", "config", "model_record"} <= set(last)
    assert last["model_record"]["in_channels"] == 9 and last["model_record"]["channels"] == "pointnet9"
    assert (run / "checkpoints" / "best.pt").is_file()
    results = json.loads((run / "results.json").read_text())
    assert results["val"] == _history(run)[-1]["val"]


def test_evaluate_reproduces_the_last_validation(synthetic_s3dis: Path, tmp_path: Path, capsys) -> None:
    run = tmp_path / "run"
    Trainer(load_config("tiny_semseg", [*SMALL, "optim.epochs=1"]), synthetic_s3dis, run, progress=False).fit()
    logged = _history(run)[-1]["val"]
    assert main(["evaluate", str(run / "checkpoints" / "last.pt"), "--data", str(synthetic_s3dis), "-q"]) == 0
    written = json.loads((run / "checkpoints" / "last.test.json").read_text())
    assert written["miou"] == pytest.approx(logged["miou"], abs=1e-12)
    assert written["overall_accuracy"] == pytest.approx(logged["overall_accuracy"], abs=1e-12)
    assert (run / "checkpoints" / "last.test.csv").is_file()
    assert "ceiling" in capsys.readouterr().out


def test_a_max_steps_budget_stops_and_still_scores(synthetic_s3dis: Path, tmp_path: Path) -> None:
    config = load_config("tiny_semseg", [*SMALL, "optim.epochs=50", "run.max_steps=3"])
    Trainer(config, synthetic_s3dis, tmp_path / "run", progress=False).fit()
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    assert results["step"] == 3 and results["val"]["miou"] is not None


def test_a_diverged_loss_stops_naming_the_step_and_keeps_the_good_checkpoint(
    synthetic_s3dis: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run = tmp_path / "run"
    config = load_config("tiny_semseg", [*SMALL, "optim.epochs=3", "run.log_every=1"])
    trainer = Trainer(config, synthetic_s3dis, run, progress=False)
    steps_per_epoch = len(trainer.sampler) // trainer.local_batch
    honest = trainer.task.loss
    calls = {"n": 0}

    def loss_that_breaks(logits, batch, weight=None):
        calls["n"] += 1
        loss = honest(logits, batch, weight)
        return loss * float("nan") if calls["n"] == steps_per_epoch + 2 else loss

    monkeypatch.setattr(trainer.task, "loss", loss_that_breaks)
    with pytest.raises(TrainingDiverged, match=f"step {steps_per_epoch + 2} .*last.pt"):
        trainer.fit()
    kept = load_checkpoint(run / "checkpoints" / "last.pt")
    assert kept["step"] == steps_per_epoch  # the end of epoch 1, the last good state
    assert all(torch.isfinite(t).all() for t in kept["model"].values() if t.is_floating_point())


def test_a_used_run_folder_needs_resume_and_resume_needs_a_checkpoint(synthetic_s3dis: Path, tmp_path: Path) -> None:
    config = load_config("tiny_semseg", [*SMALL, "optim.epochs=1"])
    run = tmp_path / "run"
    with pytest.raises(RunFolderError, match="nothing to resume"):
        Trainer(config, synthetic_s3dis, run, resume=True, progress=False)
    Trainer(config, synthetic_s3dis, run, progress=False).fit()
    with pytest.raises(RunFolderError, match="--resume"):
        Trainer(config, synthetic_s3dis, run, progress=False)
    other = load_config("tiny_semseg", [*SMALL, "optim.epochs=1", "optim.lr=0.5"])
    with pytest.raises(RunFolderError, match="another config"):
        Trainer(other, synthetic_s3dis, run, resume=True, progress=False)


def test_a_missing_or_mismatched_data_folder_says_what_it_expected(synthetic_s3dis: Path, tmp_path: Path) -> None:
    config = load_config("tiny_semseg", SMALL)
    with pytest.raises(DataFormatError, match="manifest.parquet.*contextnet3d prepare s3dis"):
        Trainer(config, tmp_path, tmp_path / "run", progress=False)
    far = load_config("tiny_semseg", [*SMALL, "data.test_area=4"])  # only Areas 1 and 2 exist
    with pytest.raises(DataFormatError, match="no blocks of Area_4 in manifest.parquet"):
        Trainer(far, synthetic_s3dis, tmp_path / "run", progress=False)


def test_the_cli_reports_config_errors_as_bad_arguments(synthetic_s3dis: Path, tmp_path: Path, capsys) -> None:
    code = main(["train", "tiny_semseg", "--data", str(synthetic_s3dis), "--out", str(tmp_path / "r"),
                 "--set", "optim.bacth_size=3", "-q"])  # fmt: skip
    assert code == 2
    assert "optim.bacth_size" in capsys.readouterr().err


def test_random_blocks_are_drawn_afresh_each_epoch_and_train(tmp_path: Path) -> None:
    from contextnet3d.s3dis import prepare, read_room_file
    from contextnet3d.s3dis.dataset import S3DISRandomBlocks
    from contextnet3d.synthetic import write_s3dis_tree

    raw = write_s3dis_tree(tmp_path / "raw", areas=(1, 2), rooms_per_area=1, points_per_room=8000, seed=5)
    data = tmp_path / "data"
    collect(raw, data / "rooms", progress=False)  # the rooms, for random training blocks
    prepare(data / "rooms", data, progress=False)  # and the grid, which validation scores
    blocks = S3DISRandomBlocks(data / "rooms", [1], num_point=256, seed=0)
    points = len(read_room_file(data / "rooms" / "Area_1" / "room_1.room").xyz)
    assert len(blocks) == int(np.ceil(points / 256))
    first = blocks[0]["points"]
    blocks.set_epoch(1)
    assert not np.array_equal(first, blocks[0]["points"])
    blocks.set_epoch(0)
    np.testing.assert_array_equal(first, blocks[0]["points"])

    config = load_config("tiny_semseg", [*SMALL, "data.blocks=random", "optim.epochs=2"])
    trainer = Trainer(config, data, tmp_path / "run", progress=False)
    assert isinstance(trainer.train_data.base, S3DISRandomBlocks)
    summary = trainer.fit()
    assert [r["epoch"] for r in _history(tmp_path / "run")] == [1, 2]
    assert summary["miou"] is not None


def test_resume_after_sigkill_reaches_the_uninterrupted_weights(synthetic_s3dis: Path, tmp_path: Path) -> None:
    sets = [*SMALL, "optim.epochs=3", "run.checkpoint_every=3", "run.deterministic=true"]
    straight = tmp_path / "straight"
    Trainer(load_config("tiny_semseg", sets), synthetic_s3dis, straight, progress=False).fit()

    killed = tmp_path / "killed"
    command = [sys.executable, "-m", "contextnet3d", "train", "tiny_semseg", "--data", str(synthetic_s3dis),
               "--out", str(killed), "-q", *[a for s in sets for a in ("--set", s)]]  # fmt: skip
    process = subprocess.Popen(command, env=subprocess_env(), stderr=subprocess.PIPE)
    checkpoint = killed / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 300
    while not checkpoint.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    _, stderr = process.communicate()
    assert process.returncode == -signal.SIGKILL, stderr.decode()
    at_kill = load_checkpoint(checkpoint)
    assert 0 < at_kill["step_in_epoch"], "the kill should land mid-epoch"

    assert main(["train", "tiny_semseg", "--data", str(synthetic_s3dis), "--out", str(killed), "--resume", "-q"]) == 0
    a = load_checkpoint(straight / "checkpoints" / "last.pt")
    b = load_checkpoint(checkpoint)
    assert (a["epoch"], a["step"]) == (b["epoch"], b["step"])
    for name, tensor in a["model"].items():
        assert torch.equal(tensor, b["model"][name]), name
    assert [r["train_loss"] for r in _history(straight)] == [r["train_loss"] for r in _history(killed)]
    assert [r["val"] for r in _history(straight)] == [r["val"] for r in _history(killed)]
