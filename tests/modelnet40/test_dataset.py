"""The ModelNet40 Dataset: items are the first num_points points in the unit
sphere (normals as stored) with their label, read from the memory maps."""

from __future__ import annotations

import pickle

import numpy as np
import polars as pl
import pytest
import torch

from contextnet3d.modelnet40 import ModelNet40, prepare_modelnet40

from .conftest import reference_resampled, reference_unit_sphere


@pytest.fixture
def prepared(small_resampled, tmp_path):
    out = tmp_path / "prepared"
    prepare_modelnet40(small_resampled, out, num_points=20, progress=False)
    return small_resampled, out


def test_items_are_the_first_points_in_the_unit_sphere(prepared):
    raw, out = prepared
    dataset = ModelNet40(out, "train", num_points=12)
    assert len(dataset) == 3 and dataset.num_classes == 3
    assert dataset.shape_names == ["chair", "lamp", "night_stand"]
    for index, shape_id in enumerate(["chair_0001", "night_stand_0002", "chair_0003"]):
        item = dataset[index]
        assert set(item) == {"points", "label"}
        points = item["points"]
        assert points.dtype == np.float32 and points.shape == (12, 3)
        reference = reference_resampled(raw / shape_id.rsplit("_", 1)[0] / f"{shape_id}.txt", 12)
        np.testing.assert_allclose(points, reference_unit_sphere(reference[:, :3]), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(points, axis=1).max(), 1, rtol=1e-6)
        np.testing.assert_allclose(points.mean(axis=0), 0, atol=1e-6)
        assert isinstance(item["label"], np.int64) and item["label"].shape == ()
        assert dataset.shape_names[int(item["label"])] == shape_id.rsplit("_", 1)[0]


def test_normals_are_channels_3_to_5_unchanged(prepared):
    raw, out = prepared
    item = ModelNet40(out, "test", num_points=20, normals=True)[1]
    assert item["points"].shape == (20, 6)
    reference = reference_resampled(raw / "chair" / "chair_0011.txt", 20)
    np.testing.assert_allclose(item["points"][:, 3:], reference[:, 3:], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(item["points"][:, :3], reference_unit_sphere(reference[:, :3]), rtol=1e-5, atol=1e-6)


def test_labels_match_the_manifest_and_the_names(prepared):
    _, out = prepared
    dataset = ModelNet40(out, "test", num_points=4)
    manifest = pl.read_parquet(out / "manifest.parquet").filter(pl.col("split") == "test")
    assert [dataset.shape_names[int(dataset[i]["label"])] for i in range(len(dataset))] == manifest["class_name"].to_list()
    assert dataset.manifest["shape_id"].to_list() == ["night_stand_0010", "chair_0011"]


def test_the_transform_gets_the_item(prepared):
    _, out = prepared
    dataset = ModelNet40(out, "train", num_points=4, transform=lambda item: {**item, "seen": True})
    assert dataset[0]["seen"] is True


def test_a_loader_batches_items_and_workers_get_paths_not_arrays(prepared):
    _, out = prepared
    dataset = ModelNet40(out, "train", num_points=16)
    dataset[0]  # opens the maps in this process
    assert len(pickle.dumps(dataset)) < 10_000  # the arrays are not pickled to workers
    restored = pickle.loads(pickle.dumps(dataset))
    np.testing.assert_array_equal(restored[2]["points"], dataset[2]["points"])
    batch = next(iter(torch.utils.data.DataLoader(dataset, batch_size=3)))
    assert batch["points"].shape == (3, 16, 3) and batch["label"].dtype == torch.int64


def test_bad_arguments_and_unprepared_folders_say_what_to_do(prepared, tmp_path):
    _, out = prepared
    with pytest.raises(ValueError, match=r"num_points must be 1-20"):
        ModelNet40(out, "train", num_points=21)
    with pytest.raises(ValueError, match="split must be one of"):
        ModelNet40(out, "val")
    with pytest.raises(IndexError):
        ModelNet40(out, "test", num_points=4)[2]
    (out / "prepared.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"expected prepared.json in .*contextnet3d prepare modelnet40"):
        ModelNet40(out)
    with pytest.raises(FileNotFoundError, match="expected prepared.json"):
        ModelNet40(tmp_path / "nothing")


def test_real_samples_at_paper_size(real_resampled, tmp_path):
    prepare_modelnet40(real_resampled, tmp_path / "out", progress=False)
    dataset = ModelNet40(tmp_path / "out", "test", normals=True)
    item = dataset[0]
    assert item["points"].shape == (1024, 6)
    shape_id = dataset.manifest["shape_id"][0]
    reference = reference_resampled(real_resampled / shape_id.rsplit("_", 1)[0] / f"{shape_id}.txt", 1024)
    np.testing.assert_allclose(item["points"][:, :3], reference_unit_sphere(reference[:, :3]), rtol=1e-5, atol=1e-6)
