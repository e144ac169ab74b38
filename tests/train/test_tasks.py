"""The classification and part-segmentation tasks end to end on real shapes from
../shared/data: a tiny network fits a handful of them (the training and test lists
name the same shapes, so the test split scores what was trained), and part
predictions never leave the shape's own category."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from contextnet3d.modelnet40 import prepare_modelnet40
from contextnet3d.shapenet_part import prepare_shapenet_part
from contextnet3d.train import Trainer, load_config
from contextnet3d.train.tasks import make_task

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data"
RESAMPLED = SHARED / "modelnet40" / "modelnet40_normal_resampled"
PARTS = SHARED / "shapenet_part" / "shapenetcore_partanno_segmentation_benchmark_v0_normal"


@pytest.fixture(scope="module")
def eight_real_shapes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Eight real ModelNet40 shapes of eight classes; the test split holds the same files."""
    if not RESAMPLED.is_dir():
        pytest.skip(f"ModelNet40 samples not found at {RESAMPLED} (../shared/data beside the repository)")
    root = tmp_path_factory.mktemp("modelnet40")
    raw = root / "raw"
    raw.mkdir()
    names = (RESAMPLED / "modelnet40_shape_names.txt").read_text().split()
    (raw / "modelnet40_shape_names.txt").write_text("\n".join(names) + "\n")
    train, test = [], []
    for name in ["airplane", "bathtub", "bed", "bench", "bookshelf", "bottle", "bowl", "car"]:
        source = sorted((RESAMPLED / name).glob("*.txt"))[0]
        number = int(source.stem.rsplit("_", 1)[1])
        twin = f"{name}_{number + 9000:04d}"  # the same file under a test id (ids may not repeat)
        (raw / name).mkdir()
        os.symlink(source, raw / name / source.name)
        os.symlink(source, raw / name / f"{twin}.txt")
        train.append(source.stem)
        test.append(twin)
    (raw / "modelnet40_train.txt").write_text("\n".join(train) + "\n")
    (raw / "modelnet40_test.txt").write_text("\n".join(test) + "\n")
    prepare_modelnet40(raw, root / "prepared", progress=False)
    return root / "prepared"


@pytest.fixture(scope="module")
def seven_real_part_shapes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The seven real ShapeNet part shapes (seven categories); val and test hold the same files."""
    if not PARTS.is_dir():
        pytest.skip(f"ShapeNet part samples not found at {PARTS} (../shared/data beside the repository)")
    root = tmp_path_factory.mktemp("shapenet_part")
    raw = root / "raw"
    raw.mkdir()
    os.symlink(PARTS / "synsetoffset2category.txt", raw / "synsetoffset2category.txt")
    entries: dict[str, list[str]] = {"train": [], "val": [], "test": []}
    for synset in sorted(p for p in PARTS.iterdir() if p.is_dir()):
        (raw / synset.name).mkdir()
        for source in sorted(synset.glob("*.txt")):
            # The same file under an id per split (ids may not repeat across splits).
            for split, suffix in (("train", ""), ("val", "v"), ("test", "t")):
                os.symlink(source, raw / synset.name / f"{source.stem}{suffix}.txt")
                entries[split].append(f"shape_data/{synset.name}/{source.stem}{suffix}")
    (raw / "train_test_split").mkdir()
    for split, listed in entries.items():
        (raw / "train_test_split" / f"shuffled_{split}_file_list.json").write_text(json.dumps(listed))
    prepare_shapenet_part(raw, root / "prepared", progress=False)
    return root / "prepared"


def test_tiny_classification_fits_eight_real_shapes(eight_real_shapes: Path, tmp_path: Path) -> None:
    config = load_config(
        "tiny_cls",
        ["data.num_points=256", "optim.batch_size=8", "optim.epochs=40", "optim.lr=0.01",
         "model.options.dropout=0.0", "run.eval_every=40", "augment.rotate=none"],
    )  # fmt: skip
    summary = Trainer(config, eight_real_shapes, tmp_path / "run", progress=False).fit()
    history = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert history[-1]["train_loss"] < 0.3 * history[0]["train_loss"]
    assert summary["overall_accuracy"] == 1.0


def test_classification_with_normals_feeds_six_channels(eight_real_shapes: Path, tmp_path: Path) -> None:
    config = load_config("tiny_cls", ["data.num_points=256", "optim.batch_size=8", "data.normals=true", "run.max_steps=1"])
    trainer = Trainer(config, eight_real_shapes, tmp_path / "run", progress=False)
    assert trainer.task.in_channels == 6
    batch = next(iter(torch.utils.data.DataLoader(trainer.train_data, batch_size=8)))
    assert batch["points"].shape == (8, 256, 6)
    normals = batch["points"][..., 3:].numpy()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-3)  # rotated with xyz, still unit


def test_tiny_part_segmentation_fits_seven_real_shapes(seven_real_part_shapes: Path, tmp_path: Path) -> None:
    config = load_config(
        "tiny_partseg",
        ["data.num_points=512", "optim.batch_size=7", "optim.epochs=100", "optim.lr=0.01", "augment.scale_low=1.0", "augment.scale_high=1.0",
         "model.options.dropout=0.0", "run.eval_every=100"],
    )  # fmt: skip
    summary = Trainer(config, seven_real_part_shapes, tmp_path / "run", progress=False).fit()
    history = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert history[-1]["train_loss"] < 0.5 * history[0]["train_loss"]
    assert summary["instance_miou"] > 0.7
    assert set(summary["per_category_miou"]) >= {"Airplane", "Chair", "Lamp"}


def test_part_predictions_stay_inside_the_category(seven_real_part_shapes: Path) -> None:
    task = make_task(load_config("tiny_partseg"), seven_real_part_shapes)
    category = torch.tensor([0, 4, 15])  # Airplane 0-3, Chair 12-15, Table 47-49
    logits = torch.randn(3, 64, 50)
    logits[..., 20] = 100.0  # a part of no shape here scores highest everywhere
    pred = task.predict(logits, {"category": category})
    assert pred[0].min() >= 0 and pred[0].max() <= 3
    assert pred[1].min() >= 12 and pred[1].max() <= 15
    assert pred[2].min() >= 47 and pred[2].max() <= 49
    expected = torch.stack([logits[i, :, parts].argmax(-1) + parts[0] for i, parts in
                            enumerate([range(0, 4), range(12, 16), range(47, 50)])])  # fmt: skip
    assert torch.equal(pred, expected)
