"""prepare_modelnet40 on ModelNet40's OFF meshes (``--from-meshes``): points
sampled on each mesh's surface with its face normals. These specifications
come from data_tools/mesh_to_points.py, which this replaces."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
import pytest

from contextnet3d import DataFormatError
from contextnet3d.io import read_off
from contextnet3d.modelnet40 import prepare_modelnet40

from .conftest import MESHES, need


def write_cube(path: Path) -> None:
    corners = [[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    lines = ["OFF", "8 6 0"] + [" ".join(map(str, c)) for c in corners] + ["4 " + " ".join(map(str, q)) for q in quads]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def run(root: Path, out: Path, **options: object):  # type: ignore[no-untyped-def]
    return prepare_modelnet40(root, out, **{"source": "meshes", "progress": False, **options})  # type: ignore[arg-type]


def test_meshes_become_surface_points_with_their_face_normals(tmp_path):
    write_cube(tmp_path / "ModelNet40" / "box" / "train" / "box_0001.off")
    run(tmp_path / "ModelNet40", tmp_path / "out", num_points=500)
    data = np.load(tmp_path / "out" / "train_points.npy")
    assert data.shape == (1, 500, 6)
    xyz, normals = data[0, :, :3], data[0, :, 3:]
    # Every point is on a face of the unit cube, and its normal is that face's axis.
    on_face = np.isclose(xyz, 0, atol=1e-6) | np.isclose(xyz, 1, atol=1e-6)
    assert on_face.any(axis=1).all()
    np.testing.assert_allclose(np.abs(normals).sum(axis=1), 1, atol=1e-6)
    axis = np.abs(normals).argmax(axis=1)
    assert on_face[np.arange(500), axis].all()


def test_modelnet40s_tree_gives_splits_classes_and_labels(tmp_path):
    # Class names may hold underscores (night_stand); labels follow the class folders' name order.
    for rel in ["chair/train/chair_0001.off", "chair/test/chair_0890.off", "night_stand/train/night_stand_0003.off",
                "bed/test/bed_0515.off"]:  # fmt: skip
        write_cube(tmp_path / "ModelNet40" / rel)
    out = tmp_path / "out"
    result = run(tmp_path / "ModelNet40", out, num_points=20)
    assert result.summary().startswith("modelnet40 (meshes): 2 train + 2 test shapes of 20 points, 3 classes")
    assert (out / "shape_names.txt").read_text() == "bed\nchair\nnight_stand\n"
    manifest = pl.read_parquet(out / "manifest.parquet")
    assert manifest.rows() == [
        ("train", "chair_0001", "chair", 1, 0),
        ("train", "night_stand_0003", "night_stand", 2, 1),
        ("test", "bed_0515", "bed", 0, 0),
        ("test", "chair_0890", "chair", 1, 1),
    ]
    assert np.load(out / "test_labels.npy").tolist() == [0, 1]


def test_the_sampling_is_seeded_per_mesh(tmp_path):
    write_cube(tmp_path / "a" / "box" / "train" / "box_0001.off")
    write_cube(tmp_path / "b" / "box" / "train" / "box_0001.off")
    write_cube(tmp_path / "b" / "box" / "test" / "box_0002.off")
    run(tmp_path / "a", tmp_path / "out_a", num_points=50)
    run(tmp_path / "b", tmp_path / "out_b", num_points=50)
    run(tmp_path / "a", tmp_path / "out_c", num_points=50, seed=1)
    first = np.load(tmp_path / "out_a" / "train_points.npy")
    # The same mesh gets the same points whatever else is in the tree; another seed, others.
    np.testing.assert_array_equal(first, np.load(tmp_path / "out_b" / "train_points.npy"))
    assert not np.array_equal(first, np.load(tmp_path / "out_c" / "train_points.npy"))


def test_a_rerun_does_nothing_and_leaves_the_meshes_untouched(tmp_path):
    mesh = tmp_path / "ModelNet40" / "box" / "train" / "box_0001.off"
    write_cube(mesh)
    before = mesh.read_bytes()
    out = tmp_path / "out"
    assert run(tmp_path / "ModelNet40", out, num_points=50).outcome == "written"
    first = (out / "train_points.npy").stat().st_mtime_ns
    again = run(tmp_path / "ModelNet40", out, num_points=50)
    assert again.outcome == "unchanged" and "nothing to do" in again.summary()
    assert (out / "train_points.npy").stat().st_mtime_ns == first
    assert mesh.read_bytes() == before
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary or chunk left behind


def test_two_meshes_with_one_id_are_refused(tmp_path):
    write_cube(tmp_path / "ModelNet40" / "box" / "train" / "box_0001.off")
    write_cube(tmp_path / "ModelNet40" / "crate" / "test" / "box_0001.off")
    with pytest.raises(DataFormatError, match="have the same id box_0001; rename one"):
        run(tmp_path / "ModelNet40", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_folder_without_the_tree_says_what_was_expected(tmp_path):
    write_cube(tmp_path / "flat" / "box_0001.off")
    with pytest.raises(DataFormatError, match=r"expected <class>/train/<class>_NNNN.off .* in .*flat: .*found 1 .off files outside"):
        run(tmp_path / "flat", tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataFormatError, match="expected <class>/train/<class>_NNNN.off"):
        run(tmp_path / "empty", tmp_path / "out")


def test_a_broken_mesh_is_named_and_the_others_are_kept(tmp_path):
    write_cube(tmp_path / "ModelNet40" / "box" / "train" / "box_0001.off")
    broken = tmp_path / "ModelNet40" / "box" / "test" / "box_0002.off"
    broken.parent.mkdir(parents=True)
    broken.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 x 0\n3 0 1 2\n")
    with pytest.raises(DataFormatError, match=rf"{broken}, line 5: a vertex needs 3 coordinates"):
        run(tmp_path / "ModelNet40", tmp_path / "out", num_points=10)
    assert (tmp_path / "out" / ".partial" / "train-00000.npz").is_file()


def point_on_its_face(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, scale: float) -> np.ndarray:
    """For each (xyz, normal), whether a face with that normal holds the
    point: in its plane and inside its corners (barycentric coordinates)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    area2 = np.linalg.norm(normal, axis=1)
    keep = area2 > 0
    a, b, c, normal = a[keep], b[keep], c[keep], normal[keep] / area2[keep, None]
    found = np.zeros(len(points), dtype=bool)
    for i, (p, n) in enumerate(zip(points[:, :3].astype(np.float64), points[:, 3:].astype(np.float64))):
        same = np.abs(normal @ n) > 1 - 1e-4
        pa, ba, ca, nn = p - a[same], b[same] - a[same], c[same] - a[same], normal[same]
        in_plane = np.abs((pa * nn).sum(axis=1)) < 1e-5 * scale
        # Barycentric coordinates of p in each triangle.
        d00, d01, d11 = (ba * ba).sum(1), (ba * ca).sum(1), (ca * ca).sum(1)
        d20, d21 = (pa * ba).sum(1), (pa * ca).sum(1)
        det = d00 * d11 - d01 * d01
        u = (d11 * d20 - d01 * d21) / det
        w = (d00 * d21 - d01 * d20) / det
        inside = (u >= -1e-4) & (w >= -1e-4) & (u + w <= 1 + 1e-4)
        found[i] = bool((in_plane & inside).any())
    return found


def test_real_meshes_are_sampled_on_their_faces(tmp_path):
    source = need(MESHES)
    root = tmp_path / "ModelNet40"
    for target, name in (("bed/train/bed_0001.off", "panoview_bed_0001.off"),
                         ("airplane/test/airplane_0003.off", "airplane_0003.off")):  # fmt: skip
        (root / target).parent.mkdir(parents=True)
        (root / target).symlink_to(source / name)
    out = tmp_path / "out"
    run(root, out, num_points=64)
    for split, name in (("train", "panoview_bed_0001.off"), ("test", "airplane_0003.off")):
        vertices, faces = read_off(source / name)
        points = np.load(out / f"{split}_points.npy")[0]
        scale = float(np.abs(vertices).max())
        assert (points[:, :3] >= vertices.min(axis=0) - 1e-3 * scale).all()
        assert (points[:, :3] <= vertices.max(axis=0) + 1e-3 * scale).all()
        np.testing.assert_allclose(np.linalg.norm(points[:, 3:], axis=1), 1, atol=1e-5)
        assert point_on_its_face(points, vertices, faces, scale).all()


@pytest.mark.slow
def test_worker_processes_give_the_same_arrays_and_errors(tmp_path):
    for rel in ["box/train/box_0001.off", "box/train/box_0002.off", "box/test/box_0003.off"]:
        write_cube(tmp_path / "ModelNet40" / rel)
    run(tmp_path / "ModelNet40", tmp_path / "one", num_points=40)
    run(tmp_path / "ModelNet40", tmp_path / "two", num_points=40, workers=2)
    for name in ("train_points.npy", "test_points.npy", "train_labels.npy"):
        np.testing.assert_array_equal(np.load(tmp_path / "one" / name), np.load(tmp_path / "two" / name))
    broken = tmp_path / "ModelNet40" / "box" / "test" / "box_0003.off"
    broken.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 x 0\n3 0 1 2\n")
    with pytest.raises(DataFormatError, match=rf"{broken}, line 5: a vertex needs 3 coordinates"):
        run(tmp_path / "ModelNet40", tmp_path / "three", num_points=40, workers=2)
