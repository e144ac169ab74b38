"""prepare_shapenet_part: every shape's points end to end, parts checked
against their category, a manifest of each shape's rows; bad input named."""

from __future__ import annotations

import json
import os

import numpy as np
import polars as pl
import pytest

from contextnet3d import DataFormatError
from contextnet3d.shapenet_part import CATEGORIES, CATEGORY_PARTS, NUM_PARTS, category_of_part, prepare_shapenet_part
from contextnet3d.shapenet_part import prepare as prepare_module

from .conftest import SYNSETS, reference_parts, reference_shape


def test_the_category_table_is_the_reference_docs():
    assert {name: list(parts) for name, parts in CATEGORY_PARTS.items()} == reference_parts()
    assert CATEGORIES == list(reference_parts()) and NUM_PARTS == 50
    owner = category_of_part()
    for index, parts in enumerate(reference_parts().values()):
        assert owner[parts].tolist() == [index] * len(parts)


def test_real_samples_are_stored_as_the_files_hold_them(real_tree, tmp_path):
    out = tmp_path / "out"
    result = prepare_shapenet_part(real_tree, out, progress=False)
    manifest = pl.read_parquet(out / "manifest.parquet")
    points, parts = np.load(out / "points.npy", mmap_mode="r"), np.load(out / "parts.npy", mmap_mode="r")
    assert points.dtype == np.float32 and parts.dtype == np.uint8
    names = dict(line.split("\t")[::-1] for line in (real_tree / "synsetoffset2category.txt").read_text().splitlines())
    order = [line.split("\t")[0] for line in (real_tree / "synsetoffset2category.txt").read_text().splitlines()]
    start = 0
    for split in ("train", "val", "test"):
        entries = json.loads((real_tree / "train_test_split" / f"shuffled_{split}_file_list.json").read_text())
        rows = manifest.filter(pl.col("split") == split)
        assert rows.height == len(entries) == result.counts[split]
        for entry, row in zip(entries, rows.iter_rows(named=True)):
            _, synset, shape_id = entry.split("/")
            xyz_normal, part = reference_shape(real_tree / synset / f"{shape_id}.txt")
            assert (row["synset"], row["shape_id"], row["category"]) == (synset, shape_id, names[synset])
            assert row["category_index"] == order.index(names[synset])
            assert (row["start"], row["count"]) == (start, len(part))
            np.testing.assert_allclose(points[start : start + len(part)], xyz_normal, rtol=1e-6, atol=1e-7)
            assert parts[start : start + len(part)].tolist() == part.tolist()
            start += len(part)
    assert start == len(points) == len(parts) == result.points
    assert {p.name for p in out.iterdir()} == {"points.npy", "parts.npy", "manifest.parquet", "prepared.json"}


def test_a_missing_category_file_or_split_list_says_what_was_expected_where(small_tree, tmp_path):
    (small_tree / "train_test_split" / "shuffled_val_file_list.json").unlink()
    with pytest.raises(
        DataFormatError,
        match=f"expected train_test_split/shuffled_val_file_list.json in {small_tree}: "
        "is this shapenetcore_partanno_segmentation_benchmark_v0_normal",
    ):
        prepare_shapenet_part(small_tree, tmp_path / "out", progress=False)
    (small_tree / "synsetoffset2category.txt").unlink()
    with pytest.raises(DataFormatError, match=f"expected synsetoffset2category.txt in {small_tree}"):
        prepare_shapenet_part(small_tree, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_a_listed_shape_without_its_file_names_list_entry_and_path(small_tree, tmp_path):
    path = small_tree / SYNSETS["Table"] / "t2.txt"
    path.unlink()
    with pytest.raises(DataFormatError, match=rf"shuffled_test_file_list.json, entry 0 lists shape_data/04379243/t2, but {path} does not exist"):
        prepare_shapenet_part(small_tree, tmp_path / "out", progress=False)


def test_an_unknown_synset_or_category_is_named(small_tree, tmp_path):
    listing = small_tree / "train_test_split" / "shuffled_val_file_list.json"
    listing.write_text(json.dumps(["shape_data/02954340/c2", "shape_data/99999999/x"]))
    with pytest.raises(DataFormatError, match=r"shuffled_val_file_list.json, entry 1: synset 99999999 is not in"):
        prepare_shapenet_part(small_tree, tmp_path / "out", progress=False)
    with (small_tree / "synsetoffset2category.txt").open("a") as f:
        f.write("Sofa\t04256520\n")
    with pytest.raises(DataFormatError, match=r"synsetoffset2category.txt, line 4: 'Sofa' is not one of ShapeNet part's 16"):
        prepare_shapenet_part(small_tree, tmp_path / "out", progress=False)


def test_a_bad_line_names_file_and_line(small_tree, tmp_path):
    path = small_tree / SYNSETS["Cap"] / "c1.txt"
    lines = path.read_text().splitlines()
    lines[3:4] = ["", "0.1 0.2 0.3 0 0 1"]  # a blank line, then six numbers where seven belong
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=rf"{path}, line 5: expected 7 finite float32 numbers separated by whitespace"):
        prepare_shapenet_part(small_tree, tmp_path / "out", progress=False)


@pytest.mark.parametrize(("part", "why"), [("8.000000", "8"), ("7.500000", "7.5"), ("-1.000000", "-1")])
def test_a_part_outside_its_category_names_file_and_line(small_tree, tmp_path, part, why):
    path = small_tree / SYNSETS["Cap"] / "c2.txt"  # Cap: parts 6-7
    lines = path.read_text().splitlines()
    lines[6] = " ".join(lines[6].split()[:6] + [part])
    lines.insert(2, "")  # a blank line: the line named is the editor's (8), not the data row (7)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=rf"{path}, line 8: part {why} is not one of Cap's parts \(6-7\)"):
        prepare_shapenet_part(small_tree, tmp_path / "out", progress=False)


def test_a_rerun_does_nothing_and_a_changed_input_is_redone(small_tree, tmp_path):
    out = tmp_path / "out"
    assert prepare_shapenet_part(small_tree, out, progress=False).outcome == "written"
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    again = prepare_shapenet_part(small_tree, out, progress=False)
    assert again.outcome == "unchanged" and "nothing to do" in again.summary()
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == stamps
    path = small_tree / SYNSETS["Airplane"] / "a2.txt"
    values = np.loadtxt(path)[:5]
    np.savetxt(path, values, fmt="%.6f")
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 10**9))
    redone = prepare_shapenet_part(small_tree, out, progress=False)
    assert redone.outcome == "written"
    manifest = pl.read_parquet(out / "manifest.parquet")
    assert manifest.filter(pl.col("shape_id") == "a2")["count"].to_list() == [5]
    assert len(np.load(out / "points.npy")) == 12 + 30 + 10 + 15 + 20 + 5


def test_an_interrupted_run_keeps_its_finished_chunks(small_tree, tmp_path, monkeypatch):
    monkeypatch.setattr(prepare_module, "CHUNK", 2)  # 6 shapes: 3 chunks
    bad = small_tree / SYNSETS["Airplane"] / "a2.txt"  # the last shape
    good = bad.read_text()
    bad.write_text("1 2 3 4 5 6 9\n")  # Airplane's parts are 0-3
    out = tmp_path / "out"
    with pytest.raises(DataFormatError, match=r"1 shape failed .*a2.txt, line 1: part 9 is not one of Airplane's"):
        prepare_shapenet_part(small_tree, out, progress=False)
    bad.write_text(good)
    result = prepare_shapenet_part(small_tree, out, progress=False)
    assert (result.chunks_kept, result.chunks_parsed) == (2, 1)
    _, part = reference_shape(bad)
    assert np.load(out / "parts.npy")[-len(part) :].tolist() == part.tolist()
    assert not (out / ".partial").exists()
