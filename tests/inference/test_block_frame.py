"""A checkpoint records how its training blocks were cut and centred, and
inference uses that frame unless told otherwise: a network trained on
``centered`` blocks is never fed ``pointnet`` ones by default."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contextnet3d.blocks import BlockOptions
from contextnet3d.cli import main
from contextnet3d.inference import CheckpointMismatch, PredictOptions, Predictor, predict_scene
from contextnet3d.s3dis import collect, prepare, read_room_file
from contextnet3d.synthetic import write_s3dis_tree
from contextnet3d.train import Trainer, load_config
from contextnet3d.train.checkpoints import load_checkpoint, save_checkpoint

#: How the run's blocks are prepared: what its checkpoint must say.
PREPARED = BlockOptions(block_size=1.5, stride=0.75, num_point=256, features="centered", seed=1)


@pytest.fixture(scope="module")
def centered_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(a collected test room, a run folder) of a tiny_semseg trained two steps on
    blocks prepared with ``PREPARED``."""
    root = tmp_path_factory.mktemp("centered_run")
    raw = write_s3dis_tree(root / "raw", areas=(1, 2), rooms_per_area=1, points_per_room=6000, seed=5)
    prepare(raw, root / "data", PREPARED, progress=False)
    collect(raw, root / "data" / "rooms", areas=[2], progress=False)
    config = load_config(
        "tiny_semseg",
        ["data.test_area=2", "data.num_points=256", "optim.batch_size=4", "data.workers=0", "run.max_steps=2"],
    )
    Trainer(config, root / "data", root / "run", progress=False).fit()
    return root / "data" / "rooms" / "Area_2" / "room_1.room", root / "run"


def test_the_checkpoint_records_the_prepared_blocks_frame(centered_run: tuple[Path, Path]) -> None:
    _, run = centered_run
    record = load_checkpoint(run)["model_record"]
    assert (record["features"], record["block_size"]) == ("centered", 1.5)
    predictor = Predictor.from_checkpoint(run, device="cpu")
    assert (predictor.features, predictor.block_size) == ("centered", 1.5)


def test_predict_uses_the_checkpoints_frame_by_default(centered_run: tuple[Path, Path]) -> None:
    room_path, run = centered_run
    room = read_room_file(room_path)
    predictor = Predictor.from_checkpoint(run, device="cpu")
    default = predict_scene(predictor, room, PredictOptions(seed=3))
    # The same network without a record, told the frame explicitly.
    bare = Predictor.from_model(predictor.model, channels=predictor.channels, num_point=256, class_names=predictor.class_names)
    told = predict_scene(bare, room, PredictOptions(seed=3, features="centered", block_size=1.5))
    np.testing.assert_array_equal(default.probabilities, told.probabilities)
    # ...and the frame matters: the other centring gives other probabilities.
    other = predict_scene(bare, room, PredictOptions(seed=3, features="pointnet", block_size=1.5))
    assert not np.allclose(default.probabilities, other.probabilities)


def test_a_frame_other_than_the_checkpoints_is_refused_naming_both(
    centered_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    room_path, run = centered_run
    predictor = Predictor.from_checkpoint(run, device="cpu")
    room = read_room_file(room_path)
    with pytest.raises(CheckpointMismatch, match=r"--features pointnet.*best\.pt.*features centered"):
        predict_scene(predictor, room, PredictOptions(features="pointnet"))
    with pytest.raises(CheckpointMismatch, match=r"--block-size 1\.0.*block_size 1\.5"):
        predict_scene(predictor, room, PredictOptions(block_size=1.0))
    out = tmp_path / "out"
    assert main(["predict", str(run), str(room_path), "--out", str(out), "--device", "cpu", "--features", "pointnet"]) == 2
    assert "trained on blocks with features centered" in capsys.readouterr().err
    assert main(["predict", str(run), str(room_path), "--out", str(out), "--device", "cpu", "--features", "centered", "-q"]) == 0


def test_a_checkpoint_without_the_record_keeps_pointnets_frame(centered_run: tuple[Path, Path], tmp_path: Path) -> None:
    # Checkpoints written before the frame was recorded: inference falls back to
    # the PointNet frame and a 1 m block, as it always did.
    room_path, run = centered_run
    state = load_checkpoint(run)
    for key in ("features", "block_size"):
        del state["model_record"][key]
    state.pop("path")
    old = tmp_path / "old.pt"
    save_checkpoint(old, {k: v for k, v in state.items() if k != "format"})
    predictor = Predictor.from_checkpoint(old, device="cpu")
    assert (predictor.features, predictor.block_size) == (None, None)
    room = read_room_file(room_path)
    resolved = PredictOptions().for_predictor(predictor)
    assert (resolved.features, resolved.block_size) == ("pointnet", 1.0)
    np.testing.assert_array_equal(
        predict_scene(predictor, room).probabilities,
        predict_scene(predictor, room, PredictOptions(features="pointnet", block_size=1.0)).probabilities,
    )
