"""BlockOptions: the Python dataclass reaches the Rust kernels field by field
(each field changed alone changes what the kernel writes, as the reference
semantics say it should), is checked when made, and the one preparation loop
gives the same files from the CLI and from Python, stops on Ctrl-C with exit
130 and resumes."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from contextnet3d import _native
from contextnet3d.blocks import BlockOptions
from contextnet3d.s3dis import Room, prepare, random_blocks, read_shard, room_blocks
from contextnet3d.s3dis.store import read_container
from contextnet3d.synthetic import write_s3dis_tree

from .test_prepare import cli_commands


def lattice_room(seed: int = 0, n: int = 6000) -> Room:
    """A 5 x 4 m room of random points, shifted to the origin."""
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(0, [5.0, 4.0, 3.0], (n, 3)).astype(np.float32)
    xyz -= xyz.min(axis=0)
    return Room(
        area="Area_1", name="room", xyz=xyz, offset=np.zeros(3),
        rgb=rng.integers(0, 256, (n, 3), dtype=np.uint8), label=rng.integers(0, 13, n, dtype=np.uint8),
    )  # fmt: skip


def grid_count(xyz: np.ndarray, block_size: float, stride: float, min_points: int) -> int:
    """Blocks of PointNet's grid with at least min_points points (reference-semantics.md)."""
    limit = xyz.max(axis=0)
    nx = max(1, int(np.ceil((limit[0] - block_size) / stride)) + 1)
    ny = max(1, int(np.ceil((limit[1] - block_size) / stride)) + 1)
    kept = 0
    for i in range(nx):
        for j in range(ny):
            x0, y0 = i * stride, j * stride
            inside = (xyz[:, 0] >= x0) & (xyz[:, 0] <= x0 + block_size) & (xyz[:, 1] >= y0) & (xyz[:, 1] <= y0 + block_size)
            kept += int(inside.sum() >= min_points)
    return kept


def test_every_field_reaches_the_grid_kernel() -> None:
    room = lattice_room()
    base = BlockOptions(num_point=64, min_points=10)
    blocks = room_blocks(room, base)
    assert blocks.features.shape == (grid_count(room.xyz, 1.0, 1.0, 10), 64, 9)
    # block_size, stride, min_points: the grid's count, from the reference.
    for changed in ({"block_size": 2.0}, {"stride": 0.5}, {"min_points": 300}):
        options = dataclasses.replace(base, **changed)
        want = grid_count(room.xyz, options.block_size, options.stride, options.min_points)
        assert len(room_blocks(room, options)) == want != len(blocks), changed
    # num_point: the rows per block.
    assert room_blocks(room, base.replace(num_point=32)).features.shape[1] == 32
    # seed: another sample of the same blocks.
    other_seed = room_blocks(room, base.replace(seed=1))
    np.testing.assert_array_equal(other_seed.counts, blocks.counts)
    assert not np.array_equal(other_seed.indices, blocks.indices)
    # sampling: PointNet's rule draws with replacement from a block of more
    # points than num_point, so some block repeats an index.
    pointnet = room_blocks(room, base.replace(sampling="pointnet"))
    assert any(len(np.unique(row)) < 64 for row in pointnet.indices)
    assert all(len(np.unique(row)) == 64 for row, n in zip(blocks.indices, blocks.counts) if n >= 64)
    # features: "centered" puts cx, cy in [-block/2, block/2] about the block's centre.
    centered = room_blocks(room, base.replace(features="centered"))
    centre = centered.origins[:, None, :] + 0.5
    np.testing.assert_allclose(centered.features[..., :2], room.xyz[centered.indices][..., :2] - centre, atol=1e-5)


def test_keywords_are_changes_of_the_defaults() -> None:
    room = lattice_room(1)
    by_keywords = room_blocks(room, stride=0.5, num_point=16, min_points=5, seed=3)
    by_options = room_blocks(room, BlockOptions(stride=0.5, num_point=16, min_points=5, seed=3))
    np.testing.assert_array_equal(by_keywords.indices, by_options.indices)
    drawn = random_blocks(room, 4, BlockOptions(num_point=16, min_points=5), seed=2)
    assert drawn.features.shape == (4, 16, 9)
    with pytest.raises(TypeError, match="num_points.*the block options are block_size"):
        room_blocks(room, num_points=16)


@pytest.mark.parametrize(
    ("changes", "message"),
    [({"block_size": 0.0}, "block_size must be"), ({"stride": -1.0}, "stride must be"),
     ({"num_point": 0}, "num_point must be at least 1"), ({"min_points": -3}, "min_points must be"),
     ({"seed": -1}, "seed must be"), ({"sampling": "random"}, "sampling"), ({"features": "rgb"}, "features")],
)  # fmt: skip
def test_options_are_checked_when_made(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BlockOptions(**changes)  # type: ignore[arg-type]


def test_every_field_is_recorded_in_the_prepared_shards(tmp_path: Path) -> None:
    raw = write_s3dis_tree(tmp_path / "raw", areas=(1,), points_per_room=4000)
    options = BlockOptions(block_size=1.5, stride=0.75, num_point=128, min_points=20,
                           sampling="pointnet", features="centered", seed=11)  # fmt: skip
    prepare(raw, tmp_path / "out", options, progress=False)
    shard = next((tmp_path / "out").glob("Area_1/*.blocks"))
    _, meta = read_container(shard, "blocks", verify=False)
    recorded = {key: value for key, value in meta if key in {f.name for f in dataclasses.fields(BlockOptions)}}
    assert recorded == {"block_size": "1.5", "stride": "0.75", "num_point": "128", "min_points": "20",
                        "sampling": "pointnet", "features": "centered", "seed": "11"}  # fmt: skip
    assert read_shard(shard).features.shape[1:] == (128, 9)


def test_the_cli_and_python_write_the_same_manifest_report_and_summary(tmp_path: Path) -> None:
    commands = cli_commands()
    if len(commands) < 2:
        pytest.skip("contextnet3d-blocks is not built (cargo build --release -p contextnet3d-blocks)")
    raw = write_s3dis_tree(tmp_path / "raw", areas=(1, 2), rooms_per_area=2, points_per_room=6000)
    arguments = ["--stride", "0.5", "--num-point", "256", "--min-points", "20", "--seed", "3", "--quiet"]
    outputs = []
    for k, command in enumerate(commands):
        run = subprocess.run([*command, str(raw), str(tmp_path / str(k)), *arguments], check=True, capture_output=True, text=True)
        outputs.append(run.stdout.splitlines()[0])
    python = prepare(raw, tmp_path / "api", BlockOptions(stride=0.5, num_point=256, min_points=20, seed=3), progress=False)
    for k in ("1", "api"):
        assert pl.read_parquet(tmp_path / "0" / "manifest.parquet").equals(pl.read_parquet(tmp_path / k / "manifest.parquet"))
        assert (tmp_path / "0" / "report.tsv").read_bytes() == (tmp_path / k / "report.tsv").read_bytes()
        for shard in (tmp_path / "0").glob("Area_*/*.blocks"):
            assert (tmp_path / k / shard.relative_to(tmp_path / "0")).read_bytes() == shard.read_bytes()
    # The summary line is the core's, word for word, from both front ends.
    assert outputs[0] == f"split: {python.summary()}"
    assert outputs[1].startswith(f"split: {python.totals} in ")


@pytest.mark.slow
def test_ctrl_c_stops_between_rooms_with_exit_130_and_the_rerun_resumes(tmp_path: Path) -> None:
    raw = write_s3dis_tree(tmp_path / "raw", areas=(1, 2, 3), rooms_per_area=3, points_per_room=30_000)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "contextnet3d.cli", "prepare", "s3dis", str(raw), str(out), "--quiet"]
    env = {**os.environ, "CONTEXTNET3D_NUM_THREADS": "1"}
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(out.glob("Area_*/*.blocks")):
        time.sleep(0.01)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    done = list(out.glob("Area_*/*.blocks"))
    if process.returncode == 0:
        pytest.skip("the run ended before the signal arrived")
    assert process.returncode == 130, stderr
    assert "interrupted; rerun the same command to resume" in stderr
    assert 1 <= len(done) < 9
    rerun = subprocess.run(command, capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    assert f"9 rooms ({9 - len(done)} written, {len(done)} already done" in rerun.stdout
    assert len(pl.read_parquet(out / "manifest.parquet")["room"].unique()) == 3


def test_the_native_check_names_the_keyword_and_a_run_adds_the_command_line_ranges(tmp_path: Path) -> None:
    class Fields:  # any object with the fields will do
        block_size, stride, num_point, min_points, sampling, features, seed = 1.0, 1.0, 1, -1, "pointnet", "pointnet", 0

    with pytest.raises(ValueError, match="min_points must be a whole number from 0 to"):
        _native.check_block_options(Fields())
    raw = write_s3dis_tree(tmp_path / "raw", areas=(1,), points_per_room=1000)
    with pytest.raises(ValueError, match="num_point must be a whole number from 1 to 1048576, got 2097152"):
        prepare(raw, tmp_path / "out", BlockOptions(num_point=2**21), progress=False)
    assert not (tmp_path / "out").exists()
