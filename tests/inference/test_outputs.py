"""What predict writes: the PLY read back by plyfile with every point, the
labels, the summary's scores against a hand-counted confusion, and resuming."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from contextnet3d.inference import label_files
from contextnet3d.inference.outputs import colours, palette, summarize, write_ply

plyfile = pytest.importorskip("plyfile", reason="plyfile (the test extra) reads the PLY back")


def test_summary_scores_match_a_hand_counted_confusion() -> None:
    predicted = np.array([0, 0, 1, 1, 2, 2, 2])
    truth = np.array([0, 1, 1, 1, 2, 0, 2])
    summary = summarize(predicted, truth, ["a", "b", "c"])
    assert summary["predicted_counts"] == {"a": 2, "b": 2, "c": 3}
    scores = summary["scores"]
    # Rows truth: a -> a, c; b -> a, b, b; c -> c, c.
    assert scores["confusion"] == [[1, 0, 1], [1, 2, 0], [0, 0, 2]]
    assert scores["overall_accuracy"] == pytest.approx(5 / 7)
    # IoU = TP / (TP + FP + FN): a 1/3, b 2/3, c 2/3.
    assert scores["per_class_iou"] == pytest.approx({"a": 1 / 3, "b": 2 / 3, "c": 2 / 3})
    assert scores["miou"] == pytest.approx(5 / 9)
    assert scores["mean_class_accuracy"] == pytest.approx((1 / 2 + 2 / 3 + 1) / 3)


def test_points_without_truth_are_counted_but_left_out_of_the_scores() -> None:
    summary = summarize(np.array([0, 1, 1]), np.array([0, -1, 0]), ["a", "b"], truth_note="a map")
    assert summary["predicted_counts"] == {"a": 1, "b": 2}
    scores = summary["scores"]
    assert scores["scored_points"] == 2 and scores["truth"] == "a map"
    assert scores["confusion"] == [[1, 1], [0, 0]]
    skipped = summarize(np.array([0, 1]), np.array([-1, -1]), ["a", "b"], truth_note="a map")
    assert skipped["scores"] is None and "no point's label maps" in skipped["scores_skipped"]
    unmapped = summarize(np.array([0, 1]), None, ["a", "b"], truth_note="not the network's classes")
    assert unmapped["scores"] is None and unmapped["scores_skipped"] == "not the network's classes"
    assert "scores" not in summarize(np.array([0, 1]), None, ["a", "b"])


def test_error_colours_mark_wrong_points() -> None:
    rgb = colours(np.array([0, 1, 2]), np.array([0, 2, 2]), 13, "error")
    assert rgb[0].tolist() == rgb[2].tolist() != rgb[1].tolist()
    assert colours(np.array([4]), None, 13, "prediction").tolist() == [palette(13)[4].tolist()]
    with pytest.raises(ValueError, match="needs ground-truth"):
        colours(np.array([0]), None, 13, "truth")
    # A point without truth (-1) is black whatever was predicted.
    assert colours(np.array([3, 3]), np.array([-1, 3]), 13, "truth").tolist() == [[0, 0, 0], palette(13)[3].tolist()]


def test_the_ply_reads_back_in_plyfile_with_float64_coordinates(tmp_path: Path) -> None:
    xyz = np.array([[500000.123456, 4100000.654321, 12.5], [500001.0, 4100001.0, 13.0]])
    write_ply(tmp_path / "a.ply", xyz, np.array([[1, 2, 3], [4, 5, 6]], np.uint8), np.array([3, 11]))
    vertex = plyfile.PlyData.read(str(tmp_path / "a.ply"))["vertex"]
    np.testing.assert_array_equal(np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1), xyz)
    assert vertex["label"].tolist() == [3, 11]
    assert vertex["red"].tolist() == [1, 4] and vertex["blue"].tolist() == [3, 6]


def test_predict_writes_every_point_in_the_inputs_coordinates_and_resumes(tiny_run: tuple[Path, Path], tmp_path: Path) -> None:
    data, run = tiny_run
    room = data / "rooms" / "Area_2" / "room_1.room"
    out = tmp_path / "out"
    lines: list[str] = []
    (summary,) = label_files(run, [room], out, color_by="truth", device="cpu", report=lines.append)
    from contextnet3d.s3dis import read_room_file

    scene = read_room_file(room)
    labels = np.load(out / "Area_2_room_1.labels.npy")
    assert labels.shape == (len(scene),) and labels.dtype == np.int64
    vertex = plyfile.PlyData.read(str(out / "Area_2_room_1.ply"))["vertex"]
    assert vertex.count == len(scene)
    np.testing.assert_array_equal(vertex["label"], labels)
    np.testing.assert_allclose(vertex["x"], scene.xy64[:, 0] + scene.offset[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(vertex["z"], scene.xyz[:, 2] + scene.offset[2], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(np.stack([vertex["red"], vertex["green"], vertex["blue"]], 1), palette(13)[scene.label])
    written = json.loads((out / "Area_2_room_1.summary.json").read_text())
    assert written == summary
    assert sum(written["predicted_counts"].values()) == len(scene)
    truth = scene.label.astype(np.int64)
    assert written["scores"]["overall_accuracy"] == pytest.approx(float((labels == truth).mean()))
    # A rerun skips the finished input; a changed option redoes it.
    before = (out / "Area_2_room_1.ply").stat().st_mtime_ns
    label_files(run, [room], out, color_by="truth", device="cpu", report=lines.append)
    assert "skipped" in lines[-1] and (out / "Area_2_room_1.ply").stat().st_mtime_ns == before
    tiled = label_files(run, [room], tmp_path / "tiled", color_by="truth", device="cpu", tile_size=2.0)[0]
    np.testing.assert_array_equal(np.load(tmp_path / "tiled" / "Area_2_room_1.labels.npy"), labels)
    assert tiled["scores"] == written["scores"]
    assert (tmp_path / "tiled" / "Area_2_room_1.ply").read_bytes() == (out / "Area_2_room_1.ply").read_bytes()


def test_a_checkpoint_needing_colour_refuses_an_xyz_file_naming_both(tiny_run: tuple[Path, Path], tmp_path: Path) -> None:
    _, run = tiny_run
    scan = tmp_path / "scan.npy"
    np.save(scan, np.random.default_rng(0).uniform(0, 3, (400, 3)))
    with pytest.raises(ValueError, match=r"scan\.npy has no colour.*best\.pt.*pointnet9"):
        label_files(run, [scan], tmp_path / "out", device="cpu")
    assert not list((tmp_path / "out").glob("scan*"))
