"""The synthetic ModelNet-style meshes and ShapeNet part shapes load through the
project's preparations and datasets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from contextnet3d.io import read_off
from contextnet3d.modelnet40 import ModelNet40, prepare_modelnet40
from contextnet3d.shapenet_part import ShapeNetPart, prepare_shapenet_part
from contextnet3d.shapenet_part.categories import CATEGORY_PARTS
from contextnet3d.synthetic import write_synthetic_modelnet, write_synthetic_shapenet_part
from contextnet3d.synthetic.shapes import MESH_CLASSES, SYNSETS


def test_meshes_are_closed_off_files_in_the_modelnet_tree(tmp_path: Path) -> None:
    root = write_synthetic_modelnet(tmp_path / "ModelNet", train_per_class=2, test_per_class=1)
    for name in MESH_CLASSES:
        assert sorted(p.name for p in (root / name / "train").iterdir()) == [f"{name}_0001.off", f"{name}_0002.off"]
        assert [p.name for p in (root / name / "test").iterdir()] == [f"{name}_0003.off"]
    vertices, faces = read_off(root / "cup" / "train" / "cup_0001.off")
    # Closed surfaces: every edge is shared by exactly two triangles.
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 2).all()
    assert vertices.shape[1] == 3


def test_meshes_prepare_and_load_as_modelnet40(tmp_path: Path) -> None:
    raw = write_synthetic_modelnet(tmp_path / "ModelNet", train_per_class=2, test_per_class=1)
    prepare_modelnet40(raw, tmp_path / "prepared", source="meshes", num_points=1024, progress=False)
    train = ModelNet40(tmp_path / "prepared", "train", num_points=1024)
    test = ModelNet40(tmp_path / "prepared", "test", num_points=1024)
    assert list(train.shape_names) == sorted(MESH_CLASSES)
    assert (len(train), len(test)) == (2 * len(MESH_CLASSES), len(MESH_CLASSES))
    sample = train[0]
    assert sample["points"].shape == (1024, 3) and np.isfinite(sample["points"]).all()


def test_part_shapes_prepare_and_load_as_shapenet_part(tmp_path: Path) -> None:
    raw = write_synthetic_shapenet_part(tmp_path / "parts", shapes_per_split=(2, 1, 1), points=512)
    lists = json.loads((raw / "train_test_split" / "shuffled_train_file_list.json").read_text())
    assert len(lists) == 2 * len(SYNSETS) and all(entry.startswith("shape_data/") for entry in lists)
    prepare_shapenet_part(raw, tmp_path / "prepared", progress=False)
    train = ShapeNetPart(tmp_path / "prepared", "train")
    assert len(train) == 2 * len(SYNSETS)
    seen = set()
    for i in range(len(train)):
        item = train[i]
        category = list(CATEGORY_PARTS)[int(item["category"])]
        parts = CATEGORY_PARTS[category]
        labels = np.asarray(item["labels"])
        assert labels.min() >= parts.start and labels.max() < parts.stop
        seen.add(category)
        # Every part of the category is present in each shape (Chair's arms are optional).
        expected = len(parts) - (category == "Chair")
        assert len(np.unique(labels)) >= expected
    assert seen == set(SYNSETS)


def test_unknown_classes_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown synthetic mesh classes"):
        write_synthetic_modelnet(tmp_path / "m", classes=("airplane",))
    with pytest.raises(ValueError, match="unknown synthetic part categories"):
        write_synthetic_shapenet_part(tmp_path / "p", categories=("Guitar",))


@pytest.mark.slow
def test_a_few_training_steps_run_on_both_synthetic_sets(tmp_path: Path) -> None:
    from contextnet3d.train.config import load_config
    from contextnet3d.train.loop import Trainer

    meshes = write_synthetic_modelnet(tmp_path / "ModelNet", train_per_class=2, test_per_class=1)
    prepare_modelnet40(meshes, tmp_path / "mn", source="meshes", num_points=512, progress=False)
    parts = write_synthetic_shapenet_part(tmp_path / "parts", shapes_per_split=(2, 1, 1), points=512)
    prepare_shapenet_part(parts, tmp_path / "sp", progress=False)
    common = ["optim.batch_size=4", "run.max_steps=2", "data.workers=0", "run.device=cpu", "run.precision=fp32"]
    for config_name, data, points in (("tiny_cls", "mn", 256), ("tiny_partseg", "sp", 256)):
        config = load_config(config_name, [*common, f"data.num_points={points}"])
        summary = Trainer(config, tmp_path / data, tmp_path / f"run_{config_name}", progress=False).fit()
        assert np.isfinite(summary[{"tiny_cls": "overall_accuracy", "tiny_partseg": "instance_miou"}[config_name]])
