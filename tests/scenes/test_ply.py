"""PLY: files written by plyfile (every encoding, odd headers, extra
elements), truncated files, and write_ply read back by plyfile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contextnet3d import DataFormatError
from contextnet3d.scenes import SceneReader, read_scene, write_ply

plyfile = pytest.importorskip("plyfile")

RNG = np.random.default_rng(7)
N = 257


def vertices(coordinate: str, colour: str | None = "u1", label: tuple[str, str] | None = ("label", "u1")) -> np.ndarray:
    """A structured vertex array with an extra property between the fields."""
    fields = [("x", coordinate), ("y", coordinate), ("z", coordinate), ("intensity", "f4")]
    if colour is not None:
        fields += [("red", colour), ("green", colour), ("blue", colour)]
    if label is not None:
        fields.append(label)
    data = np.zeros(N, dtype=fields)
    for axis in "xyz":
        data[axis] = RNG.uniform(-50, 50, N)
    data["intensity"] = RNG.uniform(0, 1, N)
    if colour is not None:
        top = {"u1": 255, "u2": 65535}.get(colour, 1)
        for channel in ("red", "green", "blue"):
            data[channel] = RNG.integers(0, top + 1, N) if top > 1 else RNG.uniform(0, 1, N)
    if label is not None:
        data[label[0]] = RNG.integers(0, 13, N)
    return data


def write(path: Path, data: np.ndarray, *, text: bool, byte_order: str, faces: str = "none") -> Path:
    vertex = plyfile.PlyElement.describe(data, "vertex")
    face_data = np.empty(2, dtype=[("vertex_indices", "O")])
    face_data["vertex_indices"][0] = np.array([0, 1, 2], dtype="i4")
    face_data["vertex_indices"][1] = np.array([2, 3, 4, 5], dtype="i4")
    elements = [vertex]
    if faces != "none":
        face = plyfile.PlyElement.describe(face_data, "face", val_types={"vertex_indices": "i4"}, len_types={"vertex_indices": "u1"})
        elements = [face, vertex] if faces == "before" else [vertex, face]
    ply = plyfile.PlyData(elements, text=text, byte_order=byte_order, comments=["made by a test", "  odd   spacing "], obj_info=["info line"])
    ply.write(str(path))
    return path


def expected_rgb(data: np.ndarray, colour: str) -> np.ndarray:
    rgb = np.column_stack([data["red"], data["green"], data["blue"]]).astype(np.float64)
    if colour == "u2":
        rgb = np.round(rgb / 257.0)
    elif colour in ("f4", "f8"):
        rgb = np.round(rgb * 255.0)
    return rgb.astype(np.uint8)


@pytest.mark.parametrize("text,byte_order", [(True, "="), (False, "<"), (False, ">")])
@pytest.mark.parametrize("coordinate", ["f4", "f8", "i4"])
def test_plyfile_files_read_alike(tmp_path: Path, text: bool, byte_order: str, coordinate: str) -> None:
    data = vertices(coordinate)
    path = write(tmp_path / "scan.ply", data, text=text, byte_order=byte_order)
    reference = plyfile.PlyData.read(str(path))["vertex"].data
    expected = np.column_stack([reference["x"], reference["y"], reference["z"]]).astype(np.float64)
    with SceneReader(path) as reader:
        assert len(reader) == N
        chunks = list(reader.chunks(100))
    assert [len(c) for c in chunks] == [100, 100, 57]
    np.testing.assert_array_equal(np.concatenate([c.xyz for c in chunks]), expected)
    np.testing.assert_array_equal(np.concatenate([c.rgb for c in chunks]), expected_rgb(reference, "u1"))
    np.testing.assert_array_equal(np.concatenate([c.labels for c in chunks]), reference["label"])
    scene = read_scene(path)
    np.testing.assert_array_equal(scene.offset, expected.min(axis=0))
    np.testing.assert_array_equal(scene.labels, reference["label"])


@pytest.mark.parametrize("colour", ["u2", "f4", "f8"])
def test_colour_types_become_eight_bit(tmp_path: Path, colour: str) -> None:
    data = vertices("f8", colour=colour)
    path = write(tmp_path / "colour.ply", data, text=False, byte_order="<")
    np.testing.assert_array_equal(read_scene(path).rgb, expected_rgb(data, colour))


@pytest.mark.parametrize("name", ["class", "classification", "scalar_Label"])
def test_label_property_names(tmp_path: Path, name: str) -> None:
    data = vertices("f4", colour=None, label=(name, "i4"))
    scene = read_scene(write(tmp_path / "labels.ply", data, text=False, byte_order="<"))
    assert scene.rgb is None
    np.testing.assert_array_equal(scene.labels, data[name])


@pytest.mark.parametrize("faces", ["before", "after"])
@pytest.mark.parametrize("text,byte_order", [(True, "="), (False, "<"), (False, ">")])
def test_face_elements_are_skipped(tmp_path: Path, faces: str, text: bool, byte_order: str) -> None:
    data = vertices("f4")
    path = write(tmp_path / "mesh.ply", data, text=text, byte_order=byte_order, faces=faces)
    scene = read_scene(path)
    expected = np.column_stack([data["x"], data["y"], data["z"]]).astype(np.float64)
    np.testing.assert_allclose(scene.points64(), expected, atol=1e-5)
    np.testing.assert_array_equal(scene.labels, data["label"])


def test_a_label_above_255_names_the_file_and_point(tmp_path: Path) -> None:
    data = vertices("f4", colour=None, label=("label", "i4"))
    data["label"][5] = 300
    path = write(tmp_path / "big.ply", data, text=False, byte_order="<")
    with pytest.raises(DataFormatError, match=r"big\.ply.*point 5 has label 300"):
        read_scene(path)


@pytest.mark.parametrize("text,byte_order", [(True, "="), (False, "<"), (False, ">")])
def test_a_truncated_file_names_the_element_and_place(tmp_path: Path, text: bool, byte_order: str) -> None:
    path = write(tmp_path / "whole.ply", vertices("f8"), text=text, byte_order=byte_order)
    raw = path.read_bytes()
    short = tmp_path / "short.ply"
    short.write_bytes(raw[: len(raw) * 2 // 3])
    place = "line" if text else "byte offset"
    with pytest.raises(DataFormatError, match=rf"short\.ply.*ends at {place} \d+, inside element vertex \(row \d+ of {N}\)"):
        read_scene(short)
    header_only = tmp_path / "header.ply"
    header_only.write_bytes(raw[: raw.index(b"end_header")])
    with pytest.raises(DataFormatError, match=r"header\.ply.*no end_header"):
        read_scene(header_only)


def test_not_ply_and_missing_coordinates_are_refused(tmp_path: Path) -> None:
    other = tmp_path / "other.ply"
    other.write_bytes(b"solid cube\nfacet normal 0 0 1\n")
    with pytest.raises(DataFormatError, match=r"other\.ply.*first line must be \"ply\""):
        read_scene(other)
    flat = tmp_path / "flat.ply"
    flat.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n")
    with pytest.raises(DataFormatError, match=r"no property \"z\""):
        read_scene(flat)


def test_write_ply_reads_back_in_plyfile(tmp_path: Path) -> None:
    xyz = np.column_stack([RNG.uniform(500_000, 501_000, N), RNG.uniform(5_000_000, 5_001_000, N), RNG.uniform(0, 50, N)])
    rgb = RNG.integers(0, 256, (N, 3), dtype=np.uint8)
    labels = RNG.integers(0, 13, N, dtype=np.uint8)
    path = tmp_path / "out" / "labelled.ply"
    write_ply(path, xyz, rgb, labels)
    ply = plyfile.PlyData.read(str(path))
    assert not ply.text and ply.byte_order == "<"
    vertex = ply["vertex"]
    assert [p.name for p in vertex.properties] == ["x", "y", "z", "red", "green", "blue", "label"]
    assert [p.val_dtype for p in vertex.properties] == ["f8"] * 3 + ["u1"] * 4
    np.testing.assert_array_equal(np.column_stack([vertex["x"], vertex["y"], vertex["z"]]), xyz)
    np.testing.assert_array_equal(np.column_stack([vertex["red"], vertex["green"], vertex["blue"]]), rgb)
    np.testing.assert_array_equal(vertex["label"], labels)
    assert [p.name for p in path.parent.iterdir()] == ["labelled.ply"]  # no temporary left
    # Without colour or labels, only x y z are written.
    write_ply(path, xyz)
    assert [p.name for p in plyfile.PlyData.read(str(path))["vertex"].properties] == ["x", "y", "z"]
    with pytest.raises(ValueError, match=r"labels must have shape \(257,\)"):
        write_ply(path, xyz, rgb, labels[:-1])
