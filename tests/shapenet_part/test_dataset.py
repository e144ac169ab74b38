"""The ShapeNetPart Dataset: every point of a shape (unit sphere by default,
as PointNet++'s loader), its global part ids and its category."""

from __future__ import annotations

import numpy as np
import pytest

from contextnet3d.shapenet_part import ShapeNetPart, prepare_shapenet_part

from .conftest import SYNSETS, reference_parts, reference_shape


def unit_sphere(xyz: np.ndarray) -> np.ndarray:
    centred = xyz - xyz.mean(axis=0)
    return centred / np.linalg.norm(centred, axis=1).max()


@pytest.fixture
def prepared(small_tree, tmp_path):
    prepare_shapenet_part(small_tree, tmp_path / "prepared", progress=False)
    return small_tree, tmp_path / "prepared"


def test_items_hold_every_point_its_parts_and_category(prepared):
    raw, out = prepared
    dataset = ShapeNetPart(out, "train", normals=True)
    assert len(dataset) == 3
    categories = list(reference_parts())
    for index, (name, shape_id) in enumerate([("Airplane", "a1"), ("Table", "t1"), ("Cap", "c1")]):
        item = dataset[index]
        assert set(item) == {"points", "labels", "category"}
        xyz_normal, part = reference_shape(raw / SYNSETS[name] / f"{shape_id}.txt")
        assert item["points"].dtype == np.float32 and item["points"].shape == (len(part), 6)
        np.testing.assert_allclose(item["points"][:, :3], unit_sphere(xyz_normal[:, :3]), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(item["points"][:, 3:], xyz_normal[:, 3:], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(np.linalg.norm(item["points"][:, :3], axis=1).max(), 1, rtol=1e-6)
        assert item["labels"].dtype == np.int64 and item["labels"].tolist() == part.tolist()
        assert isinstance(item["category"], np.int64) and categories[int(item["category"])] == name
        assert set(item["labels"].tolist()) <= set(dataset.parts_of_category[int(item["category"])])


def test_normalize_false_gives_the_points_as_stored(prepared):
    raw, out = prepared
    item = ShapeNetPart(out, "test", normalize=False)[1]
    xyz_normal, _ = reference_shape(raw / SYNSETS["Airplane"] / "a2.txt")
    assert item["points"].shape == (11, 3)
    np.testing.assert_allclose(item["points"], xyz_normal[:, :3], rtol=1e-6, atol=1e-7)


def test_trainval_is_train_then_val(prepared):
    _, out = prepared
    trainval = ShapeNetPart(out, "trainval")
    assert trainval.manifest["shape_id"].to_list() == ["a1", "t1", "c1", "c2"]
    np.testing.assert_array_equal(trainval[3]["points"], ShapeNetPart(out, "val")[0]["points"])


def test_the_attributes_describe_the_50_parts_in_16_categories(prepared):
    _, out = prepared
    dataset = ShapeNetPart(out, "val")
    assert (dataset.num_classes, dataset.num_categories) == (50, 16)
    assert dataset.categories == list(reference_parts())
    assert [list(r) for r in dataset.parts_of_category] == list(reference_parts().values())
    assert dataset.category_of_part[[0, 3, 4, 6, 7, 49]].tolist() == [0, 0, 1, 2, 2, 15]


def test_the_transform_gets_the_item(prepared):
    _, out = prepared
    dataset = ShapeNetPart(out, "test", transform=lambda item: item["labels"].shape)
    assert dataset[0] == (20,)


def test_bad_arguments_and_unprepared_folders_say_what_to_do(prepared, tmp_path):
    _, out = prepared
    with pytest.raises(ValueError, match="split must be one of"):
        ShapeNetPart(out, "all")
    with pytest.raises(IndexError):
        ShapeNetPart(out, "val")[1]
    with pytest.raises(FileNotFoundError, match=r"expected prepared.json in .*contextnet3d prepare shapenet-part"):
        ShapeNetPart(tmp_path / "nothing")


def test_real_samples(real_tree, tmp_path):
    prepare_shapenet_part(real_tree, tmp_path / "out", progress=False)
    dataset = ShapeNetPart(tmp_path / "out", "test")
    shape_id, synset = dataset.manifest["shape_id"][0], dataset.manifest["synset"][0]
    xyz_normal, part = reference_shape(real_tree / synset / f"{shape_id}.txt")
    item = dataset[0]
    np.testing.assert_allclose(item["points"], unit_sphere(xyz_normal[:, :3]), rtol=1e-5, atol=1e-6)
    assert item["labels"].tolist() == part.tolist()
