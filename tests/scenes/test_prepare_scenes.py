"""Scene files through the one preparation loop (issue 9: ``split`` and
``prepare scenes`` accept any scene input): a LAS written by laspy and a
binary PLY written by plyfile, named by a glob and a path, become shards in
the S3DIS layout whose blocks equal the block kernel on the points laspy and
plyfile read back (shifted to the scene minimum in float64), under the area
named by their folder; a rerun keeps them; the Rust CLI writes the same."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contextnet3d.blocks import BlockOptions
from contextnet3d.s3dis import PreparedBlocks, Room, load_manifest, read_shard, room_blocks
from contextnet3d.scene_blocks import prepare_scenes

laspy = pytest.importorskip("laspy")
plyfile = pytest.importorskip("plyfile")

REPO = Path(__file__).resolve().parents[2]
OPTIONS = BlockOptions(block_size=2.0, stride=1.0, num_point=64, min_points=5, seed=3)


def write_las(path: Path, n: int = 4000) -> Any:
    """A UTM-referenced tile without colour (point format 1), classified."""
    rng = np.random.default_rng(1)
    header = laspy.LasHeader(point_format=1, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.array([500_000.0, 5_000_000.0, 0.0])
    las = laspy.LasData(header)
    las.x = rng.uniform(500_000, 500_008, n)
    las.y = rng.uniform(5_000_000, 5_000_006, n)
    las.z = rng.uniform(100, 103, n)
    las.classification = rng.integers(0, 8, n)
    las.write(path)
    return laspy.read(path)


def write_ply(path: Path, n: int = 3000) -> np.ndarray:
    """A big-endian binary PLY with float coordinates and uchar colour, no labels."""
    rng = np.random.default_rng(2)
    vertex = np.empty(n, dtype=[("x", ">f4"), ("y", ">f4"), ("z", ">f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    vertex["x"], vertex["y"], vertex["z"] = rng.uniform(-3, 3, n), rng.uniform(10, 14, n), rng.uniform(0, 2, n)
    for channel in ("red", "green", "blue"):
        vertex[channel] = rng.integers(0, 256, n)
    plyfile.PlyData([plyfile.PlyElement.describe(vertex, "vertex")], byte_order=">").write(str(path))
    return vertex


def reference(name: str, xyz64: np.ndarray, rgb: np.ndarray, label: np.ndarray) -> Room:
    """The room the loop must cut: shifted to the minimum in float64, then float32."""
    offset = xyz64.min(axis=0)
    shifted = xyz64 - offset
    return Room(
        area="scans", name=name, xyz=shifted.astype(np.float32), offset=offset,
        rgb=rgb, label=label, xy64=shifted[:, :2].copy(),
    )  # fmt: skip


def scans(tmp_path: Path) -> tuple[Path, dict[str, Room]]:
    folder = tmp_path / "scans"
    folder.mkdir()
    las = write_las(folder / "tile_a.las")
    vertex = write_ply(folder / "room_b.ply")
    las_xyz = np.stack([las.x, las.y, las.z], axis=1).astype(np.float64)
    ply_xyz = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(np.float64)
    rooms = {
        "tile_a": reference("tile_a", las_xyz, np.zeros((len(las_xyz), 3), np.uint8), np.asarray(las.classification, np.uint8)),
        "room_b": reference("room_b", ply_xyz, np.stack([vertex["red"], vertex["green"], vertex["blue"]], axis=1), np.full(len(ply_xyz), 255, np.uint8)),
    }
    (folder / "notes.md").write_text("not a scene: passed over in a folder")
    return folder, rooms


def test_scene_files_become_shards_equal_to_the_block_kernel(tmp_path: Path) -> None:
    folder, rooms = scans(tmp_path)
    out = tmp_path / "out"
    result = prepare_scenes([folder / "*.las", folder / "room_b.ply"], out, OPTIONS, progress=False)
    assert [(r["area"], r["name"], r["outcome"]) for r in result.rooms] == [("scans", "tile_a", "written"), ("scans", "room_b", "written")]
    manifest = load_manifest(out)
    assert set(manifest["shard"].unique()) == {"scans/tile_a.blocks", "scans/room_b.blocks"}
    assert set(manifest["area"].unique()) == {"scans"}
    for name, room in rooms.items():
        shard = read_shard(out / "scans" / f"{name}.blocks")
        want = room_blocks(room, OPTIONS)
        assert len(shard) == len(want) > 1
        np.testing.assert_array_equal(shard.indices, want.indices)
        np.testing.assert_array_equal(shard.labels, want.labels)
        np.testing.assert_array_equal(shard.features, want.features)
        np.testing.assert_array_equal(shard.origins, want.origins)
        # Every sampled point's label is its file's own (classification, or 255 = none).
        np.testing.assert_array_equal(shard.labels, room.label[shard.indices])
        rows = manifest.filter(manifest["room"] == name)
        np.testing.assert_array_equal(rows["n_points"].to_numpy(), want.counts)
    assert len(PreparedBlocks(out)) == manifest.height
    again = prepare_scenes(folder, out, OPTIONS, progress=False)  # the folder: both scenes, notes.md passed over
    assert [r["outcome"] for r in again.rooms] == ["skipped", "skipped"]
    assert again.summary().startswith(f"2 scenes (0 written, 2 already done, 0 redone), {4000 + 3000} points")
    write_las(folder / "tile_a.las", n=3500)  # a changed input is redone, the other kept
    changed = prepare_scenes(folder, out, OPTIONS, progress=False)
    assert [r["outcome"] for r in changed.rooms] == ["skipped", "redone"]  # room_b, tile_a (name order)
    assert "its input changed" in changed.rooms[1]["reason"], changed.rooms[1]["reason"]
    assert read_shard(out / "scans" / "tile_a.blocks").indices.max() < 3500


def test_bad_scene_inputs_are_refused_before_any_work(tmp_path: Path) -> None:
    folder, _ = scans(tmp_path)
    (folder / "tile_a.ply").write_bytes((folder / "room_b.ply").read_bytes())
    with pytest.raises(ValueError, match=r"would both be prepared as scans/tile_a"):
        prepare_scenes(folder, tmp_path / "o1", OPTIONS, progress=False)
    with pytest.raises(OSError, match="no file matches this pattern"):
        prepare_scenes(folder / "*.pcd", tmp_path / "o2", OPTIONS, progress=False)
    with pytest.raises(ValueError, match="is a file, not a folder; RAW must be"):
        prepare_scenes(folder / "notes.md", tmp_path / "o3", OPTIONS, progress=False)
    assert not any((tmp_path / name).exists() for name in ("o1", "o2", "o3"))


def test_both_commands_split_scene_files_into_the_same_blocks(tmp_path: Path) -> None:
    folder, _ = scans(tmp_path)
    flags = ["--block-size", "2", "--stride", "1", "--num-point", "64", "--min-points", "5", "--seed", "3", "--quiet"]
    commands = [[sys.executable, "-m", "contextnet3d.cli", "prepare", "scenes"]]
    binary = REPO / "target" / "release" / "contextnet3d-blocks"
    if binary.is_file():
        commands.append([str(binary), "split"])
    outs = []
    for k, command in enumerate(commands):
        out = tmp_path / f"out{k}"
        run = subprocess.run([*command, str(folder / "tile_a.las"), str(folder / "room_b.ply"), str(out), *flags],
                             capture_output=True, text=True, timeout=120)  # fmt: skip
        assert run.returncode == 0, run.stderr
        assert "split: 2 scenes (2 written, 0 already done, 0 redone), 7000 points" in run.stdout, run.stdout
        outs.append(out)
    for out in outs[1:]:
        for name in ("tile_a", "room_b"):
            first, other = read_shard(outs[0] / "scans" / f"{name}.blocks"), read_shard(out / "scans" / f"{name}.blocks")
            np.testing.assert_array_equal(first.features, other.features)
            np.testing.assert_array_equal(first.indices, other.indices)
        assert load_manifest(out).equals(load_manifest(outs[0]))
    if binary.is_file():  # stats reads a scenes output too: its area, blocks, and no class for label 255
        stats = subprocess.run([str(binary), "stats", str(outs[0])], capture_output=True, text=True, timeout=60)
        assert stats.returncode == 0, stats.stderr
        assert "scans" in stats.stdout, stats.stdout
        blocks = load_manifest(outs[0]).height
        assert str(blocks) in stats.stdout, stats.stdout


def test_paths_relative_to_the_current_folder_name_the_area_and_the_new_out(tmp_path: Path) -> None:
    folder, _ = scans(tmp_path)
    commands = [[sys.executable, "-m", "contextnet3d.cli", "prepare", "scenes"]]
    binary = REPO / "target" / "release" / "contextnet3d-blocks"
    if binary.is_file():
        commands.append([str(binary), "split"])
    for k, command in enumerate(commands):
        out = folder / f"out{k}"
        # "room_b.ply" has the parent "" until made absolute: its area is still
        # "scans"; so has the new OUT, whose free disk is the current folder's.
        run = subprocess.run([*command, "room_b.ply", out.name, "--num-point", "64", "--min-points", "5", "--quiet"],
                             cwd=folder, capture_output=True, text=True, timeout=120)  # fmt: skip
        assert run.returncode == 0, run.stderr
        assert (out / "scans" / "room_b.blocks").is_file()
