"""prepare_modelnet40 on modelnet40_normal_resampled: the arrays hold the
files' points, the manifest and labels follow the lists, bad input is named."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from contextnet3d import DataFormatError
from contextnet3d.modelnet40 import prepare, prepare_modelnet40

from .conftest import random_shape, reference_resampled, write_shape

FILES = {
    "manifest.parquet", "prepared.json", "shape_names.txt",
    "train_points.npy", "train_labels.npy", "test_points.npy", "test_labels.npy",
}  # fmt: skip


def run(root: Path, out: Path, **options: object) -> prepare.ModelNet40Preparation:
    """prepare_modelnet40 on a generated tree, whose files hold 20 points (the release's 10,000)."""
    return prepare_modelnet40(root, out, **{"num_points": 20, "progress": False, **options})  # type: ignore[arg-type]


def listed(root: Path, split: str) -> list[str]:
    return (root / f"modelnet40_{split}.txt").read_text().split()


def test_real_samples_are_stored_as_the_files_hold_them(real_resampled, tmp_path):
    out = tmp_path / "out"
    result = prepare_modelnet40(real_resampled, out, progress=False)
    names = (real_resampled / "modelnet40_shape_names.txt").read_text().split()
    assert result.source == "resampled" and result.num_points == 10_000 and result.num_classes == 40
    manifest = pl.read_parquet(out / "manifest.parquet")
    assert (out / "shape_names.txt").read_text().split() == names
    for split in ("train", "test"):
        ids = listed(real_resampled, split)
        points = np.load(out / f"{split}_points.npy", mmap_mode="r")
        labels = np.load(out / f"{split}_labels.npy")
        assert points.dtype == np.float32 and points.shape == (len(ids), 10_000, 6)
        assert labels.dtype == np.int64
        rows = manifest.filter(pl.col("split") == split)
        assert rows["shape_id"].to_list() == ids
        assert rows["row"].to_list() == list(range(len(ids)))
        classes = [i.rsplit("_", 1)[0] for i in ids]
        assert rows["class_name"].to_list() == classes
        assert labels.tolist() == [names.index(c) for c in classes] == rows["label"].to_list()
        for row, shape_id in enumerate(ids):
            expected = reference_resampled(real_resampled / classes[row] / f"{shape_id}.txt", 10_000)
            np.testing.assert_allclose(points[row], expected, rtol=1e-6, atol=1e-7)
    assert {p.name for p in out.iterdir()} == FILES  # no temporaries or chunks left


def test_num_points_keeps_the_first_points_of_each_file(small_resampled, tmp_path):
    result = run(small_resampled, tmp_path / "out", num_points=8)
    assert result.num_points == 8
    points = np.load(tmp_path / "out" / "train_points.npy")
    assert points.shape == (3, 8, 6)
    expected = reference_resampled(small_resampled / "night_stand" / "night_stand_0002.txt", 8)
    np.testing.assert_allclose(points[1], expected, rtol=1e-6, atol=1e-7)
    # Labels index the class names file, whose order is not the lists' order.
    assert np.load(tmp_path / "out" / "test_labels.npy").tolist() == [2, 0]


def test_more_points_than_a_file_holds_names_the_file(small_resampled, tmp_path):
    with pytest.raises(DataFormatError, match=r"chair_0001\.txt: 20 points, fewer than the 21 asked for"):
        run(small_resampled, tmp_path / "out", num_points=21)


def test_a_missing_shape_names_file_says_what_was_expected_where(small_resampled, tmp_path):
    (small_resampled / "modelnet40_shape_names.txt").unlink()
    (small_resampled / "modelnet40_train.txt").rename(small_resampled / "train.txt")  # nothing to auto-detect
    with pytest.raises(ValueError, match="holds none of the ModelNet40 layouts: expected modelnet40_shape_names.txt"):
        run(small_resampled, tmp_path / "out")
    with pytest.raises(
        DataFormatError,
        match=f"expected modelnet40_shape_names.txt in {small_resampled}: is this modelnet40_normal_resampled",
    ):
        run(small_resampled, tmp_path / "out", source="resampled")


def test_a_missing_split_list_says_what_was_expected_where(small_resampled, tmp_path):
    (small_resampled / "modelnet40_test.txt").unlink()
    with pytest.raises(
        DataFormatError, match=f"expected modelnet40_test.txt in {small_resampled}: is this modelnet40_normal_resampled"
    ):
        run(small_resampled, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_an_id_listed_without_its_file_names_list_line_and_path(small_resampled, tmp_path):
    (small_resampled / "chair" / "chair_0003.txt").unlink()
    expected = f"modelnet40_train.txt, line 3 lists chair_0003, but {small_resampled / 'chair' / 'chair_0003.txt'} does not exist"
    with pytest.raises(DataFormatError, match=expected):
        run(small_resampled, tmp_path / "out")


def test_an_id_of_an_unknown_class_or_shape_names_the_list_line(small_resampled, tmp_path):
    with (small_resampled / "modelnet40_test.txt").open("a") as f:
        f.write("\nsofa_0001\nnot-an-id\n")
    with pytest.raises(DataFormatError) as caught:
        run(small_resampled, tmp_path / "out")
    assert "modelnet40_test.txt, line 4: the class 'sofa' of sofa_0001 is not in" in str(caught.value)
    assert "modelnet40_test.txt, line 5: 'not-an-id' is not an id <class>_NNNN" in str(caught.value)


def test_a_bad_line_names_file_and_line(small_resampled, tmp_path):
    path = small_resampled / "chair" / "chair_0011.txt"
    lines = path.read_text().splitlines()
    # A blank line first: the line named is the one an editor shows, not numpy's row.
    lines[4:5] = ["", "0.1,0.2,oops,0,0,1"]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=rf"{path}, line 6: expected 6 finite float32 numbers.*'0.1,0.2,oops,0,0,1'"):
        run(small_resampled, tmp_path / "out")


def test_non_finite_values_and_short_lines_are_bad_lines(small_resampled, tmp_path):
    path = small_resampled / "chair" / "chair_0001.txt"
    lines = path.read_text().splitlines()
    lines[2] = "nan,0,0,0,0,1"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=rf"{path}, line 3: .*'nan,0,0,0,0,1'"):
        run(small_resampled, tmp_path / "out")
    lines[2] = "1,2,3,4,5"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=rf"{path}, line 3: .*'1,2,3,4,5'"):
        run(small_resampled, tmp_path / "out")


def test_a_rerun_with_the_same_inputs_does_nothing_and_says_so(small_resampled, tmp_path):
    out = tmp_path / "out"
    assert run(small_resampled, out).outcome == "written"
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    again = run(small_resampled, out)
    assert again.outcome == "unchanged"
    assert "nothing to do" in again.summary()
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == stamps


def test_a_changed_input_or_parameter_is_redone(small_resampled, tmp_path):
    out = tmp_path / "out"
    run(small_resampled, out)
    changed = random_shape(np.random.default_rng(7), 20)
    path = write_shape(small_resampled, "chair_0003", changed)
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 10**9))
    result = run(small_resampled, out)
    assert result.outcome == "written"
    np.testing.assert_allclose(np.load(out / "train_points.npy")[2], changed, rtol=1e-6, atol=1e-7)
    fewer = run(small_resampled, out, num_points=10)
    assert fewer.outcome == "written" and np.load(out / "train_points.npy").shape == (3, 10, 6)


def test_an_interrupted_run_keeps_its_finished_chunks(small_resampled, tmp_path, monkeypatch):
    monkeypatch.setattr(prepare, "CHUNK", 2)  # train: chunks of 2 + 1 shapes, test: 2
    bad = small_resampled / "night_stand" / "night_stand_0010.txt"
    good = bad.read_text()
    bad.write_text("1,2,3\n")
    out = tmp_path / "out"
    with pytest.raises(DataFormatError, match=r"1 shape failed \(finished chunks are kept"):
        run(small_resampled, out)
    assert not (out / "prepared.json").exists()
    assert sorted(p.name for p in (out / ".partial").iterdir()) == ["train-00000.npz", "train-00001.npz"]
    bad.write_text(good)
    result = run(small_resampled, out)
    assert (result.chunks_kept, result.chunks_parsed) == (2, 1)
    assert "2 chunks kept from an earlier run" in result.summary()
    expected = reference_resampled(bad, 20)
    np.testing.assert_allclose(np.load(out / "test_points.npy")[0], expected, rtol=1e-6, atol=1e-7)
    assert not (out / ".partial").exists()


def test_the_raw_files_are_only_read(small_resampled, tmp_path):
    before = {p: p.read_bytes() for p in small_resampled.rglob("*") if p.is_file()}
    run(small_resampled, tmp_path / "out")
    assert {p: p.read_bytes() for p in small_resampled.rglob("*") if p.is_file()} == before


def test_the_readers_can_be_sent_to_worker_processes(small_resampled):
    import pickle

    from contextnet3d.modelnet40 import find_layout

    layout = find_layout(small_resampled, num_points=20)
    assert layout.parallel
    shape = layout.shapes["test"][1]
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(shape.read))(), shape.read())
