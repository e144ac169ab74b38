"""Bulk preparation: outputs equal room_blocks on each room, the manifest
maps every block to its shard row, reruns skip finished rooms and redo
damaged ones, a killed run leaves no half file, and the Python command and
the Rust CLI produce the same shards and manifest."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pytest

from contextnet3d import DataFormatError
from contextnet3d.s3dis import (
    PreparedBlocks,
    collect,
    load_manifest,
    load_room,
    prepare,
    read_room_file,
    read_shard,
    room_blocks,
)

from .conftest import REPO, write_room

PARAMS: dict[str, Any] = {"stride": 0.5, "num_point": 1024, "min_points": 50, "seed": 7}


def synthetic_tree(root: Path, rooms: int = 3, points: int = 20_000, seed: int = 0) -> Path:
    """A raw tree Area_1/office_K/Annotations/{wall,chair}_1.txt with random rooms."""
    rng = np.random.default_rng(seed)
    for k in range(rooms):
        annotations = root / "Area_1" / f"office_{k + 1}" / "Annotations"
        annotations.mkdir(parents=True)
        for name in ("chair_1.txt", "wall_1.txt"):
            xyz = rng.uniform(0, [4.0 + k, 3.0, 2.5], (points // 2, 3))
            rgb = rng.integers(0, 256, (points // 2, 3))
            lines = [f"{x:.3f} {y:.3f} {z:.3f} {r} {g} {b}" for (x, y, z), (r, g, b) in zip(xyz, rgb)]
            (annotations / name).write_text("\n".join(lines) + "\n")
    return root


def cli_commands() -> list[list[str]]:
    """The Python command, and the Rust binary when it has been built."""
    commands = [[sys.executable, "-m", "contextnet3d.cli", "prepare", "s3dis"]]
    for profile in ("release", "debug"):
        binary = REPO / "target" / profile / "contextnet3d-blocks"
        if binary.is_file():
            commands.append([str(binary), "split"])
            break
    return commands


def cli_arguments() -> list[str]:
    return ["--stride", "0.5", "--num-point", "1024", "--min-points", "50", "--seed", "7", "--quiet"]


def test_shards_equal_room_blocks_and_the_manifest_indexes_them(raw_root: Path, tmp_path: Path) -> None:
    result = prepare(raw_root, tmp_path, progress=False, **PARAMS)
    manifest = load_manifest(tmp_path)
    assert manifest.schema == pl.Schema(
        {"area": pl.Utf8, "room": pl.Utf8, "x0": pl.Float64, "y0": pl.Float64,
         "n_points": pl.Int64, "shard": pl.Utf8, "row": pl.Int64}
    )  # fmt: skip
    assert manifest.equals(result.manifest)
    for room_dir in sorted(raw_root.glob("Area_*/*")):
        want = room_blocks(load_room(room_dir), **PARAMS)
        shard = read_shard(tmp_path / room_dir.parent.name / f"{room_dir.name}.blocks")
        for name in ("features", "labels", "indices", "origins", "counts"):
            np.testing.assert_array_equal(getattr(shard, name), getattr(want, name), err_msg=name)
        rows = manifest.filter((pl.col("area") == room_dir.parent.name) & (pl.col("room") == room_dir.name))
        assert rows["row"].to_list() == list(range(len(want)))
        np.testing.assert_array_equal(rows.select("x0", "y0").to_numpy(), want.origins)
        np.testing.assert_array_equal(rows["n_points"].to_numpy(), want.counts)
    blocks = PreparedBlocks(tmp_path)
    features, labels = blocks[len(blocks) - 1]
    assert features.shape == (1024, 9) and labels.shape == (1024,)
    last = read_shard(sorted(tmp_path.glob("Area_*/*.blocks"))[-1])
    np.testing.assert_array_equal(features, last.features[-1])
    np.testing.assert_array_equal(labels, last.labels[-1])
    # Items are writable copies: a DataLoader takes them without a warning (the
    # suite turns warnings into errors), and changing one leaves the shard as it was.
    torch = pytest.importorskip("torch")
    batch_features, batch_labels = next(iter(torch.utils.data.DataLoader(blocks, batch_size=3)))
    assert tuple(batch_features.shape) == (3, 1024, 9) and batch_labels.dtype == torch.uint8
    features += 1
    np.testing.assert_array_equal(blocks[len(blocks) - 1][0], last.features[-1])
    assert (tmp_path / "report.tsv").read_text().startswith("area\troom\tfile\tline\taction\ttext\tdetail")


def test_collected_rooms_round_trip_and_split_like_raw_rooms(raw_root: Path, tmp_path: Path) -> None:
    collected = collect(raw_root, tmp_path / "rooms", progress=False)
    # A collect makes no blocks, and its summary says none (as the Rust CLI's).
    assert collected.kind == "collect" and "blocks" not in collected.summary()
    assert collected.summary().startswith("2 rooms (2 written, 0 already done, 0 redone), 429431 points")
    for room_dir in sorted(raw_root.glob("Area_*/*")):
        cached = read_room_file(tmp_path / "rooms" / room_dir.parent.name / f"{room_dir.name}.room")
        direct = load_room(room_dir)
        for name in ("xyz", "offset", "rgb", "label"):
            np.testing.assert_array_equal(getattr(cached, name), getattr(direct, name))
        assert (cached.area, cached.name) == (direct.area, direct.name)
    from_rooms = prepare(tmp_path / "rooms", tmp_path / "a", progress=False, **PARAMS)
    from_raw = prepare(raw_root, tmp_path / "b", progress=False, **PARAMS)
    assert from_rooms.manifest.equals(from_raw.manifest)
    assert from_raw.summary().endswith(f"points, {from_raw.manifest.height} blocks")
    for shard in from_raw.manifest["shard"].unique():
        np.testing.assert_array_equal(read_shard(tmp_path / "a" / shard).features, read_shard(tmp_path / "b" / shard).features)


def test_rerun_skips_done_rooms_and_redoes_damaged_stale_or_missing_ones(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=4)
    out = tmp_path / "out"
    first = prepare(raw, out, progress=False, **PARAMS)
    assert [r["outcome"] for r in first.rooms] == ["written"] * 4
    reference = {p.name: p.read_bytes() for p in (out / "Area_1").iterdir()}

    shard_2 = out / "Area_1" / "office_2.blocks"
    shard_2.write_bytes(shard_2.read_bytes()[:1000])  # cut short
    (out / "Area_1" / "office_3.blocks").unlink()
    stale = out / "Area_1" / ".office_4.blocks.tmp-4194999"  # as a killed run leaves it (no such pid)
    stale.write_bytes(b"half a file")
    second = prepare(raw, out, progress=False, **PARAMS)
    assert [r["outcome"] for r in second.rooms] == ["skipped", "redone", "written", "skipped"]
    assert "truncated" in second.rooms[1]["reason"]
    assert not stale.exists()
    assert {p.name: p.read_bytes() for p in (out / "Area_1").iterdir()} == reference
    assert second.manifest.equals(first.manifest)

    third = prepare(raw, out, progress=False, **{**PARAMS, "seed": 8})
    assert {r["outcome"] for r in third.rooms} == {"redone"}
    assert third.rooms[0]["reason"] == "made with other parameters"


@pytest.mark.slow
@pytest.mark.parametrize("command", cli_commands(), ids=lambda c: Path(c[0]).name)
def test_a_killed_run_leaves_no_half_file_and_a_rerun_completes_it(command: list[str], tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=8, points=60_000, seed=1)
    clean = tmp_path / "clean"
    subprocess.run([*command, str(raw), str(clean), *cli_arguments()], check=True, capture_output=True)

    out = tmp_path / "out"
    env = {**os.environ, "CONTEXTNET3D_NUM_THREADS": "1"}
    process = subprocess.Popen([*command, str(raw), str(out), *cli_arguments()], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(out.glob("Area_1/*.blocks")):
        time.sleep(0.002)
    process.send_signal(signal.SIGKILL)
    process.wait()
    # Whatever the moment of the kill, every file under a final name is whole.
    done = sorted(p.name for p in out.glob("Area_1/*.blocks"))
    for name in done:
        assert (out / "Area_1" / name).read_bytes() == (clean / "Area_1" / name).read_bytes()
    assert not (out / "manifest.parquet").exists() or len(done) == 8

    rerun = subprocess.run([*command, str(raw), str(out), *cli_arguments()], capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(done)} already done" in rerun.stdout
    assert not list(out.glob("Area_1/.*"))  # no temporary file is left behind
    for shard in clean.glob("Area_1/*.blocks"):
        assert (out / "Area_1" / shard.name).read_bytes() == shard.read_bytes()
    assert pl.read_parquet(out / "manifest.parquet").equals(pl.read_parquet(clean / "manifest.parquet"))


def test_a_failing_room_does_not_stop_the_others(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=2)
    write_room(raw, {"wall_1.txt": b"1 2 3 4 5 6\n" * 200 + b"1 2 3 4 5\n"}, area="Area_1", room="office_9")
    with pytest.raises(DataFormatError, match=r"1 rooms failed: Area_1/office_9: .*wall_1\.txt, line 201"):
        prepare(raw, tmp_path / "out", progress=False, **PARAMS)
    assert load_manifest(tmp_path / "out")["room"].unique().sort().to_list() == ["office_1", "office_2"]
    result = prepare(raw, tmp_path / "out", progress=False, on_bad_line="skip", **PARAMS)
    assert [r["outcome"] for r in result.rooms] == ["skipped", "skipped", "written"]
    report = pl.read_csv(tmp_path / "out" / "report.tsv", separator="\t")
    assert report.select("room", "line", "action").rows() == [("office_9", 201, "skipped")]


@pytest.mark.parametrize("command", cli_commands(), ids=lambda c: Path(c[0]).name)
def test_commands_exit_with_codes_a_shell_user_can_tell_apart(command: list[str], tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=1, points=2_000)
    ok = subprocess.run([*command, str(raw), str(tmp_path / "a"), "--quiet"], capture_output=True, text=True)
    assert ok.returncode == 0 and "1 rooms (1 written" in ok.stdout
    missing = subprocess.run([*command, str(tmp_path / "nowhere"), str(tmp_path / "b")], capture_output=True, text=True)
    assert missing.returncode == 3 and "nowhere" in missing.stderr
    bad = subprocess.run([*command, str(raw), str(tmp_path / "c"), "--stride", "0"], capture_output=True, text=True)
    assert bad.returncode == 2 and "stride" in bad.stderr
    write_room(raw, {"wall_1.txt": b"1 2 3 4 5 6\n1 2 x 4 5 6\n"}, area="Area_1", room="office_9")
    data = subprocess.run([*command, str(raw), str(tmp_path / "d"), "--quiet"], capture_output=True, text=True)
    assert data.returncode == 1 and "wall_1.txt, line 2" in data.stderr and "--on-bad-line skip" in data.stderr


def test_python_command_and_rust_cli_write_the_same_blocks(tmp_path: Path) -> None:
    commands = cli_commands()
    if len(commands) < 2:
        pytest.skip("contextnet3d-blocks is not built (cargo build --release -p contextnet3d-blocks)")
    raw = synthetic_tree(tmp_path / "raw", rooms=2)
    # A repaired line and a skipped one with quotes, so report.tsv has rows to compare.
    lines = b"1.0 2.0 3.0 4 5 6\n" * 300 + b'1.0 2.0\x013.0 4 5 6\n1.0 2.0 3.0 4 5 "6"\n'
    write_room(raw, {"wall_1.txt": lines}, area="Area_1", room="office_9")
    for k, command in enumerate(commands):
        arguments = [*cli_arguments(), "--on-bad-line", "skip"]
        subprocess.run([*command, str(raw), str(tmp_path / str(k)), *arguments], check=True, capture_output=True)
    for shard in (tmp_path / "0").glob("Area_1/*.blocks"):
        assert (tmp_path / "1" / "Area_1" / shard.name).read_bytes() == shard.read_bytes()
    assert pl.read_parquet(tmp_path / "0" / "manifest.parquet").equals(pl.read_parquet(tmp_path / "1" / "manifest.parquet"))
    report = (tmp_path / "0" / "report.tsv").read_bytes()
    assert report == (tmp_path / "1" / "report.tsv").read_bytes()
    rows = pl.read_csv(tmp_path / "0" / "report.tsv", separator="\t")
    assert rows.select("room", "line", "action").rows() == [("office_9", 301, "repaired"), ("office_9", 302, "skipped")]
    assert rows["text"][1] == '1.0 2.0 3.0 4 5 "6"'
    shutil.rmtree(raw)
