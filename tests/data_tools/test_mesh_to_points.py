"""data_tools/mesh_to_points.py: OFF meshes to modelnet40_normal_resampled files."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

TOOL = Path(__file__).resolve().parents[2] / "data_tools" / "mesh_to_points.py"
spec = importlib.util.spec_from_file_location("mesh_to_points", TOOL)
assert spec is not None and spec.loader is not None
mesh_to_points = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mesh_to_points)


def write_cube(path: Path) -> None:
    corners = [[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    lines = ["OFF", "8 6 0"] + [" ".join(map(str, c)) for c in corners] + ["4 " + " ".join(map(str, q)) for q in quads]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def test_meshes_become_xyz_normal_files_on_the_surface(tmp_path):
    write_cube(tmp_path / "meshes" / "box" / "box_0001.off")
    assert mesh_to_points.main([str(tmp_path / "meshes"), str(tmp_path / "out"), "--points", "500"]) == 0
    data = np.loadtxt(tmp_path / "out" / "box" / "box_0001.txt", delimiter=",")
    assert data.shape == (500, 6)
    xyz, normals = data[:, :3], data[:, 3:]
    # Every point is on a face of the unit cube, and its normal is that face's axis.
    on_face = np.isclose(xyz, 0, atol=1e-6) | np.isclose(xyz, 1, atol=1e-6)
    assert on_face.any(axis=1).all()
    np.testing.assert_allclose(np.abs(normals).sum(axis=1), 1, atol=1e-6)
    axis = np.abs(normals).argmax(axis=1)
    assert on_face[np.arange(500), axis].all()


def test_a_rerun_keeps_finished_files_and_the_meshes_untouched(tmp_path, capsys):
    mesh = tmp_path / "meshes" / "box_0001.off"
    write_cube(mesh)
    before = mesh.read_bytes()
    out = tmp_path / "out"
    mesh_to_points.main([str(tmp_path / "meshes"), str(out), "--points", "50"])
    assert "1 meshes written, 0 already done, 0 failed" in capsys.readouterr().out
    first = (out / "box" / "box_0001.txt").stat().st_mtime_ns
    mesh_to_points.main([str(tmp_path / "meshes"), str(out), "--points", "50"])
    assert "0 meshes written, 1 already done, 0 failed" in capsys.readouterr().out
    assert (out / "box" / "box_0001.txt").stat().st_mtime_ns == first
    assert mesh.read_bytes() == before
    # Nothing but the finished file: no temporary left behind.
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()) == ["box/box_0001.txt"]


def test_modelnet40s_tree_becomes_the_resampled_layout_with_its_split_lists(tmp_path):
    # ModelNet40's own tree: <class>/{train,test}/<class>_NNNN.off; class names may
    # hold underscores (night_stand).
    for rel in ["chair/train/chair_0001.off", "chair/test/chair_0890.off", "night_stand/train/night_stand_0003.off"]:
        write_cube(tmp_path / "ModelNet40" / rel)
    out = tmp_path / "out"
    assert mesh_to_points.main([str(tmp_path / "ModelNet40"), str(out), "--points", "20"]) == 0
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*.txt") if p.parent != out)
    assert files == ["chair/chair_0001.txt", "chair/chair_0890.txt", "night_stand/night_stand_0003.txt"]
    assert (out / "modelnet40_train.txt").read_text() == "chair_0001\nnight_stand_0003\n"
    assert (out / "modelnet40_test.txt").read_text() == "chair_0890\n"


def test_two_meshes_for_one_output_file_are_refused(tmp_path, capsys):
    write_cube(tmp_path / "meshes" / "a" / "box_0001.off")
    write_cube(tmp_path / "meshes" / "b" / "box_0001.off")
    assert mesh_to_points.main([str(tmp_path / "meshes"), str(tmp_path / "out")]) == 2
    assert "would both become" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_an_empty_folder_is_an_error(tmp_path):
    assert mesh_to_points.main([str(tmp_path), str(tmp_path / "out")]) == 2
