"""PCD (ascii, binary, binary_compressed), .npy, plain text, S3DIS room
folders, and the float64 shift that keeps a UTM survey's millimetres."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from contextnet3d import DataFormatError
from contextnet3d.scenes import SceneReader, read_scene

RNG = np.random.default_rng(11)
N = 300


def pcd_header(fields: str, size: str, kind: str, count: str, n: int, data: str) -> bytes:
    return (
        f"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {kind}\n"
        f"COUNT {count}\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    ).encode()


def lzf_literals(data: bytes) -> bytes:
    """LZF of ``data`` made of literal runs only (control byte L-1, then L
    bytes, L <= 32): valid LZF that any decoder must read back."""
    out = bytearray()
    for start in range(0, len(data), 32):
        run = data[start : start + 32]
        out.append(len(run) - 1)
        out += run
    return bytes(out)


def packed_rgb(rgb: np.ndarray) -> np.ndarray:
    """PCL's packed colour: the float whose bits are 0x00RRGGBB."""
    bits = (rgb[:, 0].astype(np.uint32) << 16) | (rgb[:, 1].astype(np.uint32) << 8) | rgb[:, 2]
    return bits.view(np.float32)


@pytest.fixture
def cloud() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xyz = RNG.uniform(-3, 3, (N, 3)).astype(np.float32)
    rgb = RNG.integers(0, 256, (N, 3)).astype(np.uint8)
    labels = RNG.integers(0, 20, N).astype(np.uint32)
    return xyz, rgb, labels


@pytest.mark.parametrize("data", ["binary", "binary_compressed", "ascii"])
def test_pcd_encodings(tmp_path: Path, cloud: tuple[np.ndarray, np.ndarray, np.ndarray], data: str) -> None:
    xyz, rgb, labels = cloud
    header = pcd_header("x y z rgb label", "4 4 4 4 4", "F F F F U", "1 1 1 1 1", N, data)
    record = np.zeros(N, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<f4"), ("label", "<u4")])
    record["x"], record["y"], record["z"] = xyz.T
    record["rgb"] = packed_rgb(rgb)
    record["label"] = labels
    if data == "binary":
        body = record.tobytes()
    elif data == "binary_compressed":
        columns = b"".join(record[name].tobytes() for name in record.dtype.names)
        compressed = lzf_literals(columns)
        body = struct.pack("<II", len(compressed), len(columns)) + compressed
    else:
        # The packed colour written as the float it is (exact in float64 text).
        body = "".join(
            f"{float(r['x'])!r} {float(r['y'])!r} {float(r['z'])!r} {float(r['rgb'])!r} {int(r['label'])}\n" for r in record
        ).encode()
    path = tmp_path / f"{data}.pcd"
    path.write_bytes(header + body)
    scene = read_scene(path)
    assert (scene.format, len(scene)) == ("pcd", N)
    np.testing.assert_allclose(scene.points64(), xyz.astype(np.float64), atol=1e-6)
    np.testing.assert_array_equal(scene.rgb, rgb)
    np.testing.assert_array_equal(scene.labels, labels)


def test_pcd_truncated_and_malformed(tmp_path: Path, cloud: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    xyz = cloud[0]
    path = tmp_path / "short.pcd"
    path.write_bytes(pcd_header("x y z", "4 4 4", "F F F", "1 1 1", N, "binary") + xyz.tobytes()[:-7])
    with pytest.raises(DataFormatError, match=rf"short\.pcd.*{N} points of 12 bytes.*{N - 1} whole points"):
        read_scene(path)
    path.write_bytes(pcd_header("x y z", "4 4", "F F F", "1 1 1", N, "binary"))
    with pytest.raises(DataFormatError, match=r"FIELDS names 3 fields but SIZE gives 2"):
        read_scene(path)
    columns = xyz.T.copy().tobytes()
    compressed = lzf_literals(columns)
    path.write_bytes(pcd_header("x y z", "4 4 4", "F F F", "1 1 1", N, "binary_compressed") + struct.pack("<II", len(compressed), len(columns)) + compressed[:50])
    with pytest.raises(DataFormatError, match=r"compressed block has \d+ bytes.*truncated"):
        read_scene(path)


def npy(path: Path, array: np.ndarray) -> Path:
    np.save(path, array)
    return path


@pytest.mark.parametrize("dtype", ["<f4", "<f8", ">f8"])
def test_npy_xyz_and_colour(tmp_path: Path, dtype: str) -> None:
    xyz = RNG.uniform(0, 10, (N, 3))
    scene = read_scene(npy(tmp_path / "xyz.npy", xyz.astype(dtype)))
    expected = xyz.astype(dtype).astype(np.float64)
    np.testing.assert_array_equal(scene.offset, expected.min(axis=0))
    assert scene.rgb is None and scene.labels is None
    rgb = RNG.integers(0, 256, (N, 3))
    scene = read_scene(npy(tmp_path / "colour.npy", np.column_stack([xyz, rgb]).astype(dtype)))
    np.testing.assert_array_equal(scene.rgb, rgb.astype(np.uint8))
    unit = rgb / 255.0
    scene = read_scene(npy(tmp_path / "unit.npy", np.column_stack([xyz, unit]).astype(dtype)))
    np.testing.assert_array_equal(scene.rgb, np.round(unit.astype(dtype).astype(np.float64) * 255).astype(np.uint8))
    labels = RNG.integers(0, 13, N)
    scene = read_scene(npy(tmp_path / "labelled.npy", np.column_stack([xyz, rgb, labels]).astype(dtype)))
    np.testing.assert_array_equal(scene.labels, labels.astype(np.uint8))
    # Fortran order is read by its strides, not as C order.
    scene = read_scene(npy(tmp_path / "fortran.npy", np.asfortranarray(xyz.astype(dtype))))
    np.testing.assert_array_equal(scene.xy64, expected[:, :2] - expected.min(axis=0)[:2])


def test_npy_refusals(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match=r"four\.npy.*shape \(10, 4\)"):
        read_scene(npy(tmp_path / "four.npy", np.zeros((10, 4))))
    with pytest.raises(DataFormatError, match=r"ints\.npy.*not float32 or float64"):
        read_scene(npy(tmp_path / "ints.npy", np.zeros((10, 3), dtype=np.int32)))
    whole = npy(tmp_path / "whole.npy", np.zeros((10, 3)))
    (tmp_path / "cut.npy").write_bytes(whole.read_bytes()[:-8])
    with pytest.raises(DataFormatError, match=r"cut\.npy.*ends early.*240 bytes"):
        read_scene(tmp_path / "cut.npy")
    array = np.zeros((4, 7))
    array[2, 6] = 256
    with pytest.raises(DataFormatError, match=r"point 2 has label 256"):
        read_scene(npy(tmp_path / "label.npy", array))


def test_text_files(tmp_path: Path) -> None:
    xyz = np.round(RNG.uniform(-5, 5, (N, 3)), 4)
    rgb = RNG.integers(0, 256, (N, 3))
    labels = RNG.integers(0, 13, N)
    lines = ["//X,Y,Z,R,G,B,label", "# a comment", ""]
    lines += [f"{x:.4f},{y:.4f},{z:.4f},{r},{g},{b},{c}" for (x, y, z), (r, g, b), c in zip(xyz, rgb, labels)]
    path = tmp_path / "scan.txt"
    path.write_text("\r\n".join(lines) + "\r\n")
    scene = read_scene(path)
    assert (scene.format, len(scene)) == ("text", N)
    np.testing.assert_array_equal(scene.offset, xyz.min(axis=0))
    np.testing.assert_array_equal(scene.xy64, xyz[:, :2] - xyz.min(axis=0)[:2])
    np.testing.assert_array_equal(scene.rgb, rgb.astype(np.uint8))
    np.testing.assert_array_equal(scene.labels, labels.astype(np.uint8))
    plain = tmp_path / "plain.xyz"
    plain.write_text("".join(f"{x} {y}\t{z}\n" for x, y, z in xyz))
    scene = read_scene(plain)
    assert scene.rgb is None and scene.labels is None
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n4 5 6\n7 8\n")
    with pytest.raises(DataFormatError, match=r"bad\.txt, line 3: 2 fields, but the first point's line has 3"):
        read_scene(bad)
    bad.write_text("1 2 3 0 0 0\n4 5 x 0 0 0\n")
    with pytest.raises(DataFormatError, match=r"line 2: field 3 \(\"x\"\) is not a finite number"):
        read_scene(bad)


def test_utm_offset_keeps_millimetres(tmp_path: Path) -> None:
    """A survey 500 km east and 5000 km north: float32 of the raw values has
    a spacing of 0.5 m there; shifted in float64 first, every point comes back
    to well within a millimetre."""
    local = RNG.uniform(0, 1000, (N, 3))
    raw = local + np.array([500_000.0, 5_000_000.0, 200.0])
    raw = np.round(raw, 3)  # millimetre survey values
    scene = read_scene(npy(tmp_path / "utm.npy", raw))
    np.testing.assert_array_equal(scene.offset, raw.min(axis=0))
    assert np.abs(scene.points64() - raw).max() < 1e-4
    # The naive float32 cast of the raw values loses metres: the shift matters.
    assert np.abs(raw.astype(np.float32).astype(np.float64) - raw).max() > 0.05
    with SceneReader(tmp_path / "utm.npy") as reader:
        np.testing.assert_array_equal(np.concatenate([c.xyz for c in reader.chunks(64)]), raw)


def test_s3dis_room_folder_is_a_scene(tmp_path: Path) -> None:
    annotations = tmp_path / "Area_1" / "office_1" / "Annotations"
    annotations.mkdir(parents=True)
    (annotations / "wall_1.txt").write_text("10.5 20.25 3.0 1 2 3\n11.5 21.25 3.5 4 5 6\n")
    (annotations / "chair_1.txt").write_text("10.0 20.0 2.0 7 8 9\n")
    scene = read_scene(tmp_path / "Area_1" / "office_1")
    assert (scene.format, scene.name, len(scene)) == ("s3dis", "office_1", 3)
    np.testing.assert_array_equal(scene.offset, [10.0, 20.0, 2.0])
    # Files in name order: chair_1 (class 8) then wall_1 (class 2).
    np.testing.assert_array_equal(scene.labels, [8, 2, 2])
    np.testing.assert_array_equal(scene.points64(), [[10.0, 20.0, 2.0], [10.5, 20.25, 3.0], [11.5, 21.25, 3.5]])


def test_unknown_and_missing_paths(tmp_path: Path) -> None:
    (tmp_path / "scan.e57").write_bytes(b"x")
    with pytest.raises(ValueError, match=r"scan\.e57.*\.ply.*\.las"):
        read_scene(tmp_path / "scan.e57")
    with pytest.raises(OSError):
        read_scene(tmp_path / "missing.ply")
    empty = tmp_path / "empty.xyz"
    empty.write_text("# nothing\n")
    with pytest.raises(DataFormatError, match=r"empty\.xyz.*holds no points"):
        read_scene(empty)
