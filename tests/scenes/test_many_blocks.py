"""Files of many read blocks: uncompressed LAS and binary PLY are read in
blocks of about 4 MiB, decoded in parallel in runs of points (a whole PLY
scene: in parallel parts of about 512 KiB, each read at its own offset),
a whole scene in two passes. These files span several blocks (and runs and
parts), so the boundaries, chunks that do not fall on them, and a file cut
in a later block are checked against laspy and plyfile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contextnet3d import DataFormatError
from contextnet3d.scenes import SceneReader, read_scene

laspy = pytest.importorskip("laspy")
plyfile = pytest.importorskip("plyfile")

# 28-byte PLY rows and 34-byte LAS records: about 150,000 and 123,000 to a block.
N = 400_003
CHUNK = 150_001


def make_ply(path: Path, byte_order: str, coordinate: str) -> np.ndarray:
    rng = np.random.default_rng(11)
    fields = [("x", coordinate), ("y", coordinate), ("z", coordinate), ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("label", "u1")]
    data = np.zeros(N, dtype=fields)
    data["x"] = rng.uniform(300_000, 300_500, N) if coordinate == "f8" else rng.uniform(-40, 60, N)
    data["y"] = rng.uniform(4_000_000, 4_000_500, N) if coordinate == "f8" else rng.uniform(-40, 60, N)
    data["z"] = rng.uniform(10, 60, N)
    for channel in ("red", "green", "blue"):
        data[channel] = rng.integers(0, 256, N)
    data["label"] = rng.integers(0, 13, N)
    plyfile.PlyData([plyfile.PlyElement.describe(data, "vertex")], byte_order=byte_order).write(str(path))
    return plyfile.PlyData.read(str(path))["vertex"].data


def make_las(path: Path) -> laspy.LasData:
    rng = np.random.default_rng(12)
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.array([500_000.0, 5_000_000.0, 0.0])
    las = laspy.LasData(header)
    las.x = rng.uniform(500_000, 500_900, N)
    las.y = rng.uniform(5_000_000, 5_000_800, N)
    las.z = rng.uniform(100, 160, N)
    las.red, las.green, las.blue = (rng.integers(0, 65536, N) for _ in range(3))
    las.classification = rng.integers(0, 32, N)
    las.gps_time = rng.uniform(0, 1e6, N)
    las.write(str(path))
    return laspy.read(str(path))


def check_scene(path: Path, xyz: np.ndarray, rgb: np.ndarray, labels: np.ndarray) -> None:
    scene = read_scene(path)
    offset = xyz.min(axis=0)
    np.testing.assert_array_equal(scene.offset, offset)
    shifted = xyz - offset
    np.testing.assert_array_equal(scene.xy64, shifted[:, :2])
    np.testing.assert_array_equal(scene.xyz, shifted.astype(np.float32))
    np.testing.assert_array_equal(scene.rgb, rgb)
    np.testing.assert_array_equal(scene.labels, labels)


def check_chunks(path: Path, xyz: np.ndarray, rgb: np.ndarray, labels: np.ndarray) -> None:
    with SceneReader(path) as reader:
        chunks = list(reader.chunks(CHUNK))
    assert [len(c) for c in chunks] == [CHUNK, CHUNK, N - 2 * CHUNK]
    np.testing.assert_array_equal(np.concatenate([c.xyz for c in chunks]), xyz)
    np.testing.assert_array_equal(np.concatenate([c.rgb for c in chunks]), rgb)
    np.testing.assert_array_equal(np.concatenate([c.labels for c in chunks]), labels)


@pytest.mark.parametrize("byte_order,coordinate", [("<", "f8"), (">", "f8"), ("<", "f4"), (">", "f4")])
def test_ply_of_many_blocks(tmp_path: Path, byte_order: str, coordinate: str) -> None:
    data = make_ply(tmp_path / "big.ply", byte_order, coordinate)
    xyz = np.column_stack([data["x"], data["y"], data["z"]]).astype(np.float64)
    rgb = np.column_stack([data["red"], data["green"], data["blue"]])
    check_scene(tmp_path / "big.ply", xyz, rgb, data["label"])
    check_chunks(tmp_path / "big.ply", xyz, rgb, data["label"])


@pytest.mark.parametrize("byte_order", ["<", ">"])
@pytest.mark.parametrize("fields", ["side by side", "shuffled"])
def test_ply_of_many_blocks_in_any_field_order_with_ushort_colour(tmp_path: Path, byte_order: str, fields: str) -> None:
    """x, y, z and red, green, blue side by side are decoded by a layout cut
    for them, any other order by the general one: both against plyfile."""
    rng = np.random.default_rng(13)
    layout = {
        "side by side": [("x", "f8"), ("y", "f8"), ("z", "f8"), ("red", "u2"), ("green", "u2"), ("blue", "u2"), ("label", "u1")],
        "shuffled": [("label", "u1"), ("z", "f8"), ("blue", "u2"), ("x", "f8"), ("green", "u2"), ("intensity", "f4"), ("red", "u2"), ("y", "f8")],
    }[fields]
    data = np.zeros(N, dtype=layout)
    data["x"], data["y"], data["z"] = rng.uniform(300_000, 300_500, N), rng.uniform(4_000_000, 4_000_500, N), rng.uniform(10, 60, N)
    for channel in ("red", "green", "blue"):
        data[channel] = rng.integers(0, 65536, N)
    data["label"] = rng.integers(0, 13, N)
    plyfile.PlyData([plyfile.PlyElement.describe(data, "vertex")], byte_order=byte_order).write(str(tmp_path / "big.ply"))
    reference = plyfile.PlyData.read(str(tmp_path / "big.ply"))["vertex"].data
    xyz = np.column_stack([reference["x"], reference["y"], reference["z"]]).astype(np.float64)
    rgb = np.round(np.column_stack([reference["red"], reference["green"], reference["blue"]]) / 257.0).astype(np.uint8)
    check_scene(tmp_path / "big.ply", xyz, rgb, reference["label"])


@pytest.mark.parametrize("columns", ["xyz", "xyz rgb", "xyz label"])
def test_ply_of_many_blocks_without_colour_or_labels(tmp_path: Path, columns: str) -> None:
    """Rows lacking colour or labels are decoded column by column (not in the
    one loop of a full row): the columns they have, and no others."""
    rng = np.random.default_rng(14)
    layout = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    layout += [("red", "u1"), ("green", "u1"), ("blue", "u1")] if "rgb" in columns else []
    layout += [("label", "u1")] if "label" in columns else []
    data = np.zeros(N, dtype=layout)
    for axis in "xyz":
        data[axis] = rng.uniform(-40, 60, N)
    for name in {"red", "green", "blue", "label"} & set(data.dtype.names):
        data[name] = rng.integers(0, 256 if name != "label" else 13, N)
    plyfile.PlyData([plyfile.PlyElement.describe(data, "vertex")], byte_order="<").write(str(tmp_path / "big.ply"))
    reference = plyfile.PlyData.read(str(tmp_path / "big.ply"))["vertex"].data
    xyz = np.column_stack([reference["x"], reference["y"], reference["z"]]).astype(np.float64)
    scene = read_scene(tmp_path / "big.ply")
    shifted = xyz - xyz.min(axis=0)
    np.testing.assert_array_equal(scene.offset, xyz.min(axis=0))
    np.testing.assert_array_equal(scene.xy64, shifted[:, :2])
    np.testing.assert_array_equal(scene.xyz, shifted.astype(np.float32))
    if "rgb" in columns:
        np.testing.assert_array_equal(scene.rgb, np.column_stack([reference["red"], reference["green"], reference["blue"]]))
    else:
        assert scene.rgb is None
    if "label" in columns:
        np.testing.assert_array_equal(scene.labels, reference["label"])
    else:
        assert scene.labels is None


def test_las_of_many_blocks(tmp_path: Path) -> None:
    las = make_las(tmp_path / "big.las")
    xyz = np.column_stack([las.x, las.y, las.z]).astype(np.float64)
    rgb = np.round(np.column_stack([las.red, las.green, las.blue]) / 257.0).astype(np.uint8)
    labels = np.asarray(las.classification).astype(np.uint8)
    check_scene(tmp_path / "big.las", xyz, rgb, labels)
    check_chunks(tmp_path / "big.las", xyz, rgb, labels)


def test_a_file_cut_in_a_later_block_names_the_file_and_place(tmp_path: Path) -> None:
    make_ply(tmp_path / "big.ply", "<", "f8")
    raw = (tmp_path / "big.ply").read_bytes()
    (tmp_path / "cut.ply").write_bytes(raw[: len(raw) - 28 * 100_000 - 5])
    with pytest.raises(DataFormatError, match=r"cut\.ply.*inside element vertex \(row 300002 of 400003\).*truncated"):
        read_scene(tmp_path / "cut.ply")
    with pytest.raises(DataFormatError, match=r"cut\.ply.*inside element vertex \(row 300002 of 400003\).*truncated"):
        with SceneReader(tmp_path / "cut.ply") as reader:
            for _ in reader.chunks(CHUNK):
                pass


def test_a_non_finite_point_deep_in_a_ply_is_named(tmp_path: Path) -> None:
    data = make_ply(tmp_path / "clean.ply", "<", "f8").copy()
    data["z"][345_678] = np.nan
    plyfile.PlyData([plyfile.PlyElement.describe(data, "vertex")], byte_order="<").write(str(tmp_path / "nan.ply"))
    with pytest.raises(DataFormatError, match=r"nan\.ply.*point 345678 has a non-finite coordinate"):
        read_scene(tmp_path / "nan.ply")
