"""prepare_modelnet40 on PointNet's modelnet40_ply_hdf5_2048 (files made here with h5py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from contextnet3d import DataFormatError
from contextnet3d.modelnet40 import prepare_modelnet40

h5py = pytest.importorskip("h5py", reason="the HDF5 layout needs h5py (the hdf5 extra)")

NAMES = ["airplane", "bathtub", "bed"]


def write_h5(path: Path, data: np.ndarray, normal: np.ndarray | None, label: np.ndarray) -> None:
    with h5py.File(path, "w") as f:
        f["data"] = data
        if normal is not None:
            f["normal"] = normal
        f["label"] = label.reshape(-1, 1).astype(np.uint8)


@pytest.fixture
def hdf5_root(tmp_path: Path) -> Path:
    """Two train files and one test file of 16 points a shape; the lists hold
    paths as PointNet's repository does; one file has its id list."""
    rng = np.random.default_rng(3)
    root = tmp_path / "modelnet40_ply_hdf5_2048"
    root.mkdir()
    (root / "shape_names.txt").write_text("".join(f"{n}\n" for n in NAMES))
    for name, count in (("ply_data_train0", 3), ("ply_data_train1", 2), ("ply_data_test0", 2)):
        write_h5(root / f"{name}.h5", rng.normal(size=(count, 16, 3)).astype(np.float32),
                 rng.normal(size=(count, 16, 3)).astype(np.float32), rng.integers(0, 3, count))  # fmt: skip
    (root / "train_files.txt").write_text(
        "data/modelnet40_ply_hdf5_2048/ply_data_train0.h5\ndata/modelnet40_ply_hdf5_2048/ply_data_train1.h5\n"
    )
    (root / "test_files.txt").write_text("data/modelnet40_ply_hdf5_2048/ply_data_test0.h5\n")
    with h5py.File(root / "ply_data_train0.h5", "r") as f:
        labels = f["label"][:, 0]
    ids = [f"{NAMES[label]}/{NAMES[label]}_{k:04d}.ply" for k, label in enumerate(labels, start=1)]
    (root / "ply_data_train_0_id2file.json").write_text(json.dumps(ids))
    return root


def test_the_files_arrays_are_stored_with_their_labels_and_ids(hdf5_root, tmp_path):
    out = tmp_path / "out"
    result = prepare_modelnet40(hdf5_root, out, progress=False)
    assert (result.source, result.num_points, result.counts) == ("hdf5", 16, {"train": 5, "test": 2})
    expected: dict[str, list[np.ndarray]] = {"train": [], "test": []}
    labels: dict[str, list[int]] = {"train": [], "test": []}
    for split, files in (("train", ["ply_data_train0", "ply_data_train1"]), ("test", ["ply_data_test0"])):
        for name in files:
            with h5py.File(hdf5_root / f"{name}.h5", "r") as f:
                expected[split].append(np.concatenate([f["data"][()], f["normal"][()]], axis=2))
                labels[split] += f["label"][:, 0].astype(int).tolist()
        np.testing.assert_array_equal(np.load(out / f"{split}_points.npy"), np.concatenate(expected[split]))
        assert np.load(out / f"{split}_labels.npy").tolist() == labels[split]
    manifest = pl.read_parquet(out / "manifest.parquet")
    ids = manifest["shape_id"].to_list()
    first = [f"{NAMES[label]}_{k:04d}" for k, label in enumerate(labels["train"][:3], start=1)]
    assert ids[:3] == first  # from ply_data_train_0_id2file.json
    assert ids[3:] == ["ply_data_train1.h5:0", "ply_data_train1.h5:1", "ply_data_test0.h5:0", "ply_data_test0.h5:1"]
    assert manifest["class_name"].to_list() == [NAMES[label] for label in labels["train"] + labels["test"]]


def test_num_points_keeps_the_first_points(hdf5_root, tmp_path):
    prepare_modelnet40(hdf5_root, tmp_path / "out", num_points=5, progress=False)
    with h5py.File(hdf5_root / "ply_data_test0.h5", "r") as f:
        expected = np.concatenate([f["data"][:, :5], f["normal"][:, :5]], axis=2)
    np.testing.assert_array_equal(np.load(tmp_path / "out" / "test_points.npy"), expected)


def test_a_listed_file_that_is_missing_names_list_line_and_folder(hdf5_root, tmp_path):
    (hdf5_root / "ply_data_train1.h5").unlink()
    with pytest.raises(
        DataFormatError,
        match=rf"train_files.txt, line 2 lists data/modelnet40_ply_hdf5_2048/ply_data_train1.h5: expected ply_data_train1.h5 in {hdf5_root}",
    ):
        prepare_modelnet40(hdf5_root, tmp_path / "out", progress=False)


def test_a_missing_list_or_names_file_says_what_was_expected(hdf5_root, tmp_path):
    (hdf5_root / "test_files.txt").unlink()
    with pytest.raises(DataFormatError, match=f"expected test_files.txt in {hdf5_root}: is this modelnet40_ply_hdf5_2048"):
        prepare_modelnet40(hdf5_root, tmp_path / "out", progress=False)
    (hdf5_root / "shape_names.txt").unlink()
    with pytest.raises(DataFormatError, match="expected shape_names.txt in"):
        prepare_modelnet40(hdf5_root, tmp_path / "out", source="hdf5", progress=False)


def test_a_file_without_normals_or_with_a_bad_label_is_named(hdf5_root, tmp_path):
    path = hdf5_root / "ply_data_test0.h5"
    write_h5(path, np.zeros((2, 16, 3), np.float32), None, np.array([0, 1]))
    with pytest.raises(DataFormatError, match=rf"{path}: no 'normal' dataset"):
        prepare_modelnet40(hdf5_root, tmp_path / "out", progress=False)
    write_h5(path, np.zeros((2, 16, 3), np.float32), np.zeros((2, 16, 3), np.float32), np.array([0, 3]))
    with pytest.raises(DataFormatError, match=rf"{path}: row 1 has label 3, outside 0-2"):
        prepare_modelnet40(hdf5_root, tmp_path / "out", progress=False)


def test_a_rerun_does_nothing(hdf5_root, tmp_path):
    prepare_modelnet40(hdf5_root, tmp_path / "out", progress=False)
    assert prepare_modelnet40(hdf5_root, tmp_path / "out", progress=False).outcome == "unchanged"
