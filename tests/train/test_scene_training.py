"""Training on a user's own labelled scans: ``prepare scenes`` blocks, areas held
out by folder name, the scans' own class names, and points without a label
(255) left out of the loss, the class counts and the scores."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from contextnet3d import DataFormatError
from contextnet3d.inference import Predictor
from contextnet3d.s3dis.dataset import S3DISBlocks
from contextnet3d.s3dis.prepare import load_manifest, read_shard
from contextnet3d.scene_blocks import prepare_scenes
from contextnet3d.scenes import write_ply
from contextnet3d.train import Trainer, load_config
from contextnet3d.train.tasks import make_task

CLASSES = ["ground", "low", "high"]


def write_site(path: Path, seed: int, n: int = 9000) -> np.ndarray:
    """A 3 m x 3 m scan in UTM coordinates: label by height band (ground, low,
    high), every seventh point unlabelled (255). Returns the labels."""
    rng = np.random.default_rng(seed)
    xyz = np.column_stack([500_000 + rng.uniform(0, 3, n), 5_000_000 + rng.uniform(0, 3, n), 40 + rng.uniform(0, 2, n)])
    labels = np.digitize(xyz[:, 2] - 40, [0.3, 1.2]).astype(np.uint8)
    labels[::7] = 255
    rgb = rng.integers(0, 256, (n, 3)).astype(np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_ply(path, xyz, rgb, labels)
    return labels


@pytest.fixture(scope="module")
def scene_blocks(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("scene_training")
    write_site(root / "scans" / "site_a" / "tile_1.ply", seed=1)
    write_site(root / "scans" / "site_b" / "tile_2.ply", seed=2)
    prepare_scenes([root / "scans" / "site_a", root / "scans" / "site_b"], root / "blocks", num_point=256, progress=False)
    return root / "blocks"


def scene_config(*changes: str):  # type: ignore[no-untyped-def]
    return load_config(
        "tiny_semseg",
        [
            "data.test_areas=[site_b]", f"data.classes=[{','.join(CLASSES)}]", "data.num_points=256",
            "optim.batch_size=4", "data.workers=0", "run.max_steps=3", "optim.class_weights=inverse_sqrt_frequency",
            *changes,
        ],
    )  # fmt: skip


def shard_labels(blocks: Path, area: str) -> np.ndarray:
    manifest = load_manifest(blocks)
    shards = sorted(set(manifest.filter(manifest["area"] == area)["shard"].to_list()))
    return np.concatenate([read_shard(blocks / s).labels.ravel() for s in shards])


def test_class_counts_leave_unlabelled_points_out(scene_blocks: Path) -> None:
    labels = shard_labels(scene_blocks, "site_a")
    assert (labels == 255).any()  # the test means something only with unlabelled points
    counts = S3DISBlocks(scene_blocks, ["site_a"], num_classes=3).label_counts()
    assert counts.tolist() == [int((labels == k).sum()) for k in range(3)]


def test_labels_past_the_classes_are_refused_naming_the_shard(scene_blocks: Path) -> None:
    with pytest.raises(DataFormatError, match=r"site_a.*tile_1\.blocks: labels \[2\] are past the 2 classes"):
        S3DISBlocks(scene_blocks, ["site_a"], num_classes=2).label_counts()


def test_held_out_areas_are_split_by_name(scene_blocks: Path) -> None:
    task = make_task(scene_config(), scene_blocks)
    train, test = task.dataset("train"), task.dataset("test")
    manifest = load_manifest(scene_blocks)
    assert len(train) == int((manifest["area"] == "site_a").sum()) and len(test) == int((manifest["area"] == "site_b").sum())
    with pytest.raises(DataFormatError, match=r"data.test_areas names \['site_c'\].*\['site_a', 'site_b'\]"):
        make_task(scene_config("data.test_areas=[site_c]"), scene_blocks).dataset("test")


def test_a_batch_of_unlabelled_points_gives_a_zero_loss_and_finite_gradients(scene_blocks: Path) -> None:
    task = make_task(scene_config(), scene_blocks)
    logits = torch.randn(2, 8, 3, requires_grad=True)
    loss = task.loss(logits, {"labels": torch.full((2, 8), 255)})
    loss.backward()
    assert loss.item() == 0.0 and logits.grad is not None and torch.equal(logits.grad, torch.zeros_like(logits))
    # With some labelled points, only those count: the mean over them.
    target = torch.full((2, 8), 255)
    target[0, :3] = torch.tensor([0, 1, 2])
    expected = torch.nn.functional.cross_entropy(logits[0, :3].detach(), target[0, :3])
    assert task.loss(logits.detach(), {"labels": target}).item() == pytest.approx(expected.item())


def test_a_run_trains_on_the_scans_and_scores_only_labelled_points(scene_blocks: Path, tmp_path: Path) -> None:
    Trainer(scene_config(), scene_blocks, tmp_path / "run", progress=False).fit()
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    confusion = np.asarray(results["val"]["confusion"])
    held_out = shard_labels(scene_blocks, "site_b")
    assert confusion.shape == (3, 3)
    # Every labelled sampled point of site_b scored once, each in its own row.
    assert confusion.sum(axis=1).tolist() == [int((held_out == k).sum()) for k in range(3)]
    predictor = Predictor.from_checkpoint(tmp_path / "run", device="cpu")
    assert predictor.class_names == CLASSES and predictor.num_classes == 3
