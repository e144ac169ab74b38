"""Every reader on the real scans of ../shared/data/scans, checked against
laspy, plyfile and an independent numpy parse of the PCD."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contextnet3d.scenes import SceneReader, read_scene

laspy = pytest.importorskip("laspy")
plyfile = pytest.importorskip("plyfile")


@pytest.fixture(scope="module")
def scans(shared_data: Path) -> Path:
    folder = shared_data / "scans"
    if not folder.is_dir():
        pytest.skip(f"no scans folder in {shared_data}")
    return folder


def streamed(path: Path, chunk: int) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Every point of ``path`` through SceneReader, in chunks of ``chunk``."""
    with SceneReader(path) as reader:
        parts = list(reader.chunks(chunk))
    assert all(len(p) == chunk for p in parts[:-1])
    xyz = np.concatenate([p.xyz for p in parts])
    rgb = None if parts[0].rgb is None else np.concatenate([p.rgb for p in parts])
    labels = None if parts[0].labels is None else np.concatenate([p.labels for p in parts])
    return xyz, rgb, labels


def eight_bit(colour: np.ndarray) -> np.ndarray:
    """LAS colour to 0-255 by the rule of docs/scenes.md: 16-bit values
    (any above 255) divided by 257 and rounded, else kept."""
    colour = colour.astype(np.float64)
    if colour.max() > 255:
        colour = np.round(colour / 257.0)
    return colour.astype(np.uint8)


@pytest.mark.parametrize("name", ["1.2-with-color.las", "autzen_trim.las"])
def test_las_samples_match_laspy(scans: Path, name: str) -> None:
    path = scans / name
    las = laspy.read(path)
    expected = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
    xyz, rgb, labels = streamed(path, 4096)
    np.testing.assert_array_equal(xyz, expected)
    assert rgb is not None
    reference_rgb = np.column_stack([eight_bit(np.asarray(las.red)), eight_bit(np.asarray(las.green)), eight_bit(np.asarray(las.blue))])
    # One rule per file: the whole file's maximum decides for laspy's copy,
    # the first chunk for the reader; these samples are 16-bit throughout.
    np.testing.assert_array_equal(rgb, reference_rgb)
    classes = np.asarray(las.classification).astype(np.uint8)
    if classes.any():
        np.testing.assert_array_equal(labels, classes)
    else:
        assert labels is None

    scene = read_scene(path)
    assert (scene.format, scene.name, len(scene)) == ("las", path.stem, len(expected))
    np.testing.assert_array_equal(scene.offset, expected.min(axis=0))
    np.testing.assert_array_equal(scene.xy64, expected[:, :2] - expected.min(axis=0)[:2])
    np.testing.assert_array_equal(scene.xyz, (expected - expected.min(axis=0)).astype(np.float32))
    np.testing.assert_allclose(scene.points64(), expected, rtol=0, atol=1e-4)
    np.testing.assert_array_equal(scene.rgb, reference_rgb)
    with SceneReader(path) as reader:
        low, high = reader.bounds()
    header = las.header
    np.testing.assert_array_equal(low, header.mins)
    np.testing.assert_array_equal(high, header.maxs)


def test_ply_sample_matches_plyfile(scans: Path) -> None:
    path = scans / "colors.ply"
    vertex = plyfile.PlyData.read(str(path))["vertex"].data
    expected = np.column_stack([vertex["x"], vertex["y"], vertex["z"]]).astype(np.float64)
    colours = np.column_stack([vertex["red"], vertex["green"], vertex["blue"]])
    xyz, rgb, labels = streamed(path, 1000)
    np.testing.assert_array_equal(xyz, expected)
    np.testing.assert_array_equal(rgb, colours)
    assert labels is None
    scene = read_scene(path)
    assert (scene.format, len(scene)) == ("ply", len(expected))
    np.testing.assert_array_equal(scene.xyz, (expected - expected.min(axis=0)).astype(np.float32))
    with SceneReader(path) as reader:
        low, high = reader.bounds()
    np.testing.assert_array_equal(low, expected.min(axis=0))
    np.testing.assert_array_equal(high, expected.max(axis=0))


def test_pcd_sample_matches_a_numpy_parse(scans: Path) -> None:
    path = scans / "bunny.pcd"
    lines = path.read_text().splitlines()
    data_line = next(i for i, line in enumerate(lines) if line.startswith("DATA"))
    assert lines[data_line].split()[1] == "ascii"
    points = int(next(line for line in lines if line.startswith("POINTS")).split()[1])
    # float32 fields written as text: the reader parses the text in float64.
    expected = np.loadtxt(path, skiprows=data_line + 1, dtype=np.float64)
    assert expected.shape == (points, 3)
    scene = read_scene(path)
    assert (scene.format, len(scene), scene.rgb, scene.labels) == ("pcd", points, None, None)
    np.testing.assert_array_equal(scene.offset, expected.min(axis=0))
    np.testing.assert_array_equal(scene.xyz, (expected - expected.min(axis=0)).astype(np.float32))
