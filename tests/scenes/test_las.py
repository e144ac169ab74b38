"""LAS/LAZ: files written by laspy (versions 1.2 and 1.4, several point
formats, with and without colour, LAZ), truncated files, and labelled copies
that laspy reads back with every other attribute unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contextnet3d import DataFormatError
from contextnet3d.scenes import SceneReader, read_scene, write_las_with_labels

laspy = pytest.importorskip("laspy")

N = 3001


def has_laz() -> bool:
    try:
        return bool(laspy.LazBackend.detect_available())
    except Exception:  # noqa: BLE001 - laspy without any backend
        return False


def make_las(path: Path, version: str, point_format: int, *, seed: int = 3, eight_bit: bool = False) -> laspy.LasData:
    """A UTM-like tile with random values in every dimension of the format."""
    rng = np.random.default_rng(seed)
    header = laspy.LasHeader(point_format=point_format, version=version)
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.array([500_000.0, 5_000_000.0, 0.0])
    header.vlrs.append(laspy.VLR(user_id="contextnet3d", record_id=42, description="test vlr", record_data=b"kept as is"))
    las = laspy.LasData(header)
    las.x = rng.uniform(500_000, 500_900, N)
    las.y = rng.uniform(5_000_000, 5_000_800, N)
    las.z = rng.uniform(100, 160, N)
    las.intensity = rng.integers(0, 65536, N)
    # LAS 1.2 headers count returns 1-5 only (the las crate refuses more).
    max_return = 15 if point_format >= 6 else 5
    las.return_number = rng.integers(1, max_return + 1, N)
    las.number_of_returns = np.maximum(las.return_number, rng.integers(1, max_return + 1, N))
    las.classification = rng.integers(0, 32, N)
    las.user_data = rng.integers(0, 256, N)
    las.point_source_id = rng.integers(0, 65536, N)
    if point_format < 6:
        las.synthetic = rng.integers(0, 2, N).astype(bool)
        las.withheld = rng.integers(0, 2, N).astype(bool)
    names = set(las.point_format.dimension_names)
    if "gps_time" in names:
        las.gps_time = rng.uniform(0, 1e6, N)
    if "red" in names:
        top = 256 if eight_bit else 65536
        las.red, las.green, las.blue = (rng.integers(0, top, N) for _ in range(3))
    las.write(str(path))
    return laspy.read(str(path))


def eight_bit(colour: np.ndarray) -> np.ndarray:
    colour = np.asarray(colour).astype(np.float64)
    return (np.round(colour / 257.0) if colour.max() > 255 else colour).astype(np.uint8)


CASES = [("1.2", 0), ("1.2", 1), ("1.2", 2), ("1.2", 3), ("1.4", 6), ("1.4", 7), ("1.4", 8)]


@pytest.mark.parametrize("version,point_format", CASES)
def test_laspy_files_read_alike(tmp_path: Path, version: str, point_format: int) -> None:
    las = make_las(tmp_path / "tile.las", version, point_format)
    expected = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
    scene = read_scene(tmp_path / "tile.las")
    assert (scene.format, len(scene)) == ("las", N)
    np.testing.assert_array_equal(scene.offset, expected.min(axis=0))
    np.testing.assert_array_equal(scene.xy64, expected[:, :2] - expected.min(axis=0)[:2])
    np.testing.assert_array_equal(scene.labels, np.asarray(las.classification))
    if "red" in las.point_format.dimension_names:
        reference = np.column_stack([eight_bit(las.red), eight_bit(las.green), eight_bit(las.blue)])
        np.testing.assert_array_equal(scene.rgb, reference)
    else:
        assert scene.rgb is None
    with SceneReader(tmp_path / "tile.las") as reader:
        xyz = np.concatenate([c.xyz for c in reader.chunks(1000)])
    np.testing.assert_array_equal(xyz, expected)


def test_eight_bit_colour_is_kept(tmp_path: Path) -> None:
    las = make_las(tmp_path / "eight.las", "1.2", 2, eight_bit=True)
    np.testing.assert_array_equal(read_scene(tmp_path / "eight.las").rgb, np.column_stack([las.red, las.green, las.blue]).astype(np.uint8))


def test_a_never_classified_file_has_no_labels(tmp_path: Path) -> None:
    path = tmp_path / "raw.las"
    las = make_las(path, "1.2", 0)
    las.classification = np.zeros(N, dtype=np.uint8)
    las.write(str(path))
    assert read_scene(path).labels is None


@pytest.mark.skipif(not has_laz(), reason="laspy has no LAZ backend (pip install lazrs)")
def test_laz_reads_like_las(tmp_path: Path) -> None:
    las = make_las(tmp_path / "tile.las", "1.4", 7)
    las.write(str(tmp_path / "tile.laz"))
    plain, compressed = read_scene(tmp_path / "tile.las"), read_scene(tmp_path / "tile.laz")
    assert compressed.format == "laz"
    np.testing.assert_array_equal(compressed.xyz, plain.xyz)
    np.testing.assert_array_equal(compressed.rgb, plain.rgb)
    np.testing.assert_array_equal(compressed.labels, plain.labels)


def test_a_truncated_las_names_the_file_and_what_is_missing(tmp_path: Path) -> None:
    make_las(tmp_path / "whole.las", "1.2", 3)
    raw = (tmp_path / "whole.las").read_bytes()
    (tmp_path / "short.las").write_bytes(raw[:-1000])
    with pytest.raises(DataFormatError, match=rf"short\.las.*announces {N} points.*truncated"):
        read_scene(tmp_path / "short.las")
    (tmp_path / "stub.las").write_bytes(raw[:100])
    with pytest.raises(DataFormatError, match=r"stub\.las"):
        read_scene(tmp_path / "stub.las")


def dimensions(las: laspy.LasData) -> dict[str, np.ndarray]:
    return {name: np.asarray(las[name]) for name in las.point_format.dimension_names}


@pytest.mark.parametrize("version,point_format", [("1.2", 1), ("1.2", 3), ("1.4", 6), ("1.4", 8)])
def test_labels_written_back_keep_every_other_attribute(tmp_path: Path, version: str, point_format: int) -> None:
    source = tmp_path / "tile.las"
    original = make_las(source, version, point_format)
    before = source.read_bytes()
    labels = np.random.default_rng(1).integers(0, 32, N).astype(np.uint8)
    output = tmp_path / "labelled.las"
    write_las_with_labels(source, output, labels, chunk_points=700)
    assert source.read_bytes() == before  # the input is never modified
    copy = laspy.read(str(output))
    np.testing.assert_array_equal(np.asarray(copy.classification), labels)
    for name, values in dimensions(original).items():
        if name != "classification":
            np.testing.assert_array_equal(dimensions(copy)[name], values, err_msg=name)
    for field in ("version", "point_format", "scales", "offsets", "point_count", "system_identifier", "generating_software", "uuid"):
        a, b = getattr(original.header, field), getattr(copy.header, field)
        assert np.all(np.asarray(a == b)), field
    # Bounds are recomputed from the points written by the las crate, which
    # may put them one scale step outside the extreme points: they must
    # still hold every point, within a step.
    points = np.column_stack([np.asarray(copy.x), np.asarray(copy.y), np.asarray(copy.z)])
    step = np.asarray(copy.header.scales) + 1e-9
    assert np.all(copy.header.mins <= points.min(axis=0) + 1e-9) and np.all(copy.header.maxs >= points.max(axis=0) - 1e-9)
    np.testing.assert_array_less(points.min(axis=0) - copy.header.mins, step)
    np.testing.assert_array_less(copy.header.maxs - points.max(axis=0), step)
    vlr = [v for v in copy.header.vlrs if v.user_id == "contextnet3d"]
    assert len(vlr) == 1 and vlr[0].record_data == b"kept as is"


@pytest.mark.skipif(not has_laz(), reason="laspy has no LAZ backend (pip install lazrs)")
def test_labels_written_back_to_laz_stay_laz(tmp_path: Path) -> None:
    original = make_las(tmp_path / "tile.las", "1.4", 7)
    original.write(str(tmp_path / "tile.laz"))
    labels = np.full(N, 200, dtype=np.uint8)
    write_las_with_labels(tmp_path / "tile.laz", tmp_path / "out.laz", labels)
    copy = laspy.read(str(tmp_path / "out.laz"))
    assert copy.header.are_points_compressed
    np.testing.assert_array_equal(np.asarray(copy.classification), labels)
    np.testing.assert_array_equal(np.asarray(copy.gps_time), np.asarray(original.gps_time))
    np.testing.assert_array_equal(np.asarray(copy.red), np.asarray(original.red))


def test_write_back_refuses_what_does_not_fit(tmp_path: Path) -> None:
    make_las(tmp_path / "tile.las", "1.2", 1)
    with pytest.raises(ValueError, match=r"label 40 \(point 0\).*0-31"):
        write_las_with_labels(tmp_path / "tile.las", tmp_path / "out.las", np.full(N, 40, dtype=np.uint8))
    with pytest.raises(ValueError, match=rf"{N - 1} labels for the {N} points"):
        write_las_with_labels(tmp_path / "tile.las", tmp_path / "out.las", np.zeros(N - 1, dtype=np.uint8))
    with pytest.raises(ValueError, match=r"is the input"):
        write_las_with_labels(tmp_path / "tile.las", tmp_path / "tile.las", np.zeros(N, dtype=np.uint8))
    assert not (tmp_path / "out.las").exists()
