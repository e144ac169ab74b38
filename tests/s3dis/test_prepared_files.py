"""Prepared files under damage, changed input and a second run (issue 11,
items 2, 7, 8, 9, 13): a damaged file is a DataFormatError naming it and its
room fails alone; a flipped byte is found by read_shard, PreparedBlocks and
a rerun; a rerun redoes rooms whose input changed; one run at a time per
output folder, for the Python command and the Rust CLI alike; arguments are
refused up front in the same words by both commands; Ctrl-C exits 130."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from contextnet3d import DataFormatError, _native
from contextnet3d.s3dis import PreparedBlocks, collect, load_room, prepare, read_room_file, read_shard, room_blocks

from .test_prepare import PARAMS, cli_arguments, cli_commands, synthetic_tree


def array_offset(path: Path, kind: str, name: str) -> int:
    """Byte offset of an array in a prepared file (through the checked header)."""
    header = _native.read_prepared_header(os.fspath(path), kind)
    return next(offset for array, _, _, offset in header["arrays"] if array == name)


def overwrite(path: Path, at: int, data: bytes) -> None:
    raw = bytearray(path.read_bytes())
    raw[at : at + len(data)] = data
    path.write_bytes(bytes(raw))


def test_a_damaged_shard_header_is_a_data_format_error_naming_it_and_a_rerun_redoes_it(tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=2), tmp_path / "out"
    prepare(raw, out, progress=False, **PARAMS)
    shard = out / "Area_1" / "office_1.blocks"
    good = shard.read_bytes()
    for at, data in [(72, b"\xff" * 8), (0, b"\xff" * 8), (0, b"\x00" * 8), (20, b"9999")]:
        shard.write_bytes(good)
        overwrite(shard, at, data)
        with pytest.raises(DataFormatError, match=r"office_1\.blocks.*delete it and make it again"):
            read_shard(shard)
        with pytest.raises(DataFormatError, match=r"office_1\.blocks"):
            PreparedBlocks(out)[0]
    again = prepare(raw, out, progress=False, **PARAMS)
    assert [r["outcome"] for r in again.rooms] == ["redone", "skipped"]
    assert shard.read_bytes() == good


def test_a_flipped_byte_is_found_by_read_shard_prepared_blocks_and_a_rerun(tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=2), tmp_path / "out"
    prepare(raw, out, progress=False, **PARAMS)
    shard = out / "Area_1" / "office_2.blocks"
    good = shard.read_bytes()
    at = array_offset(shard, "blocks", "features") + 1000
    overwrite(shard, at, bytes([good[at] ^ 0x04]))
    with pytest.raises(DataFormatError, match=r"office_2\.blocks.*array features does not match its checksum"):
        read_shard(shard)
    # Unverified, the shard still maps (the caller asked not to pay for the check).
    assert isinstance(read_shard(shard, verify=False).features, np.memmap)
    blocks = PreparedBlocks(out)
    first_of_office_2 = blocks.manifest["room"].to_list().index("office_2")
    blocks[0]  # office_1 is whole
    with pytest.raises(DataFormatError, match="checksum"):
        blocks[first_of_office_2]
    again = prepare(raw, out, progress=False, **PARAMS)
    assert [r["outcome"] for r in again.rooms] == ["skipped", "redone"]
    assert "array features does not match its checksum" in again.rooms[1]["reason"]
    assert shard.read_bytes() == good


def test_read_shard_maps_the_arrays_with_their_dtypes(tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=1), tmp_path / "out"
    prepare(raw, out, progress=False, **PARAMS)
    shard = read_shard(out / "Area_1" / "office_1.blocks")
    dtypes = {name: getattr(shard, name).dtype for name in ("features", "labels", "indices", "origins", "counts")}
    assert dtypes == {"features": np.float32, "labels": np.uint8, "indices": np.int64, "origins": np.float64, "counts": np.int64}
    assert all(isinstance(getattr(shard, name), np.memmap) for name in dtypes)
    assert shard.features.shape == (len(shard), 1024, 9)


def test_a_damaged_room_file_fails_its_room_alone_naming_it(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=3)
    rooms = tmp_path / "rooms"
    collect(raw, rooms, progress=False)
    damaged = rooms / "Area_1" / "office_2.room"
    overwrite(damaged, 72, b"\xff" * 8)  # issue 11's reproducer
    with pytest.raises(DataFormatError, match=r"office_2\.room.*delete it and make it again"):
        read_room_file(damaged)
    result = prepare(rooms, tmp_path / "out", progress=False, raise_on_failure=False, **PARAMS)
    assert [r["name"] for r in result.rooms] == ["office_1", "office_3"]
    assert [(room, type(error)) for room, error in result.failures] == [("Area_1/office_2", DataFormatError)]
    assert "office_2.room" in str(result.failures[0][1])
    assert set(pl.read_parquet(tmp_path / "out" / "manifest.parquet")["room"]) == {"office_1", "office_3"}
    # A rerun of collect makes the damaged room file again.
    again = collect(raw, rooms, progress=False)
    assert [r["outcome"] for r in again.rooms] == ["skipped", "redone", "skipped"]
    read_room_file(damaged)


def test_a_rerun_redoes_every_room_whose_input_changed_and_says_how(tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=5), tmp_path / "out"
    prepare(raw, out, progress=False, **PARAMS)
    annotations = [raw / "Area_1" / f"office_{k}" / "Annotations" for k in range(1, 6)]
    wall = annotations[0] / "wall_1.txt"
    wall.write_text("".join(wall.read_text().splitlines(keepends=True)[:-2000]))  # 2000 lines deleted
    (annotations[1] / "chair_1.txt").unlink()  # a whole file removed
    stat = (annotations[2] / "wall_1.txt").stat()
    os.utime(annotations[2] / "wall_1.txt", ns=(stat.st_atime_ns, stat.st_mtime_ns + 1))  # touched
    (annotations[3] / "door_1.txt").write_text("1 1 1 1 1 1\n" * 200)  # a file added
    again = prepare(raw, out, progress=False, **PARAMS)
    outcomes = [(r["outcome"], r["reason"]) for r in again.rooms]
    assert outcomes == [
        ("redone", "its input changed: wall_1.txt resized"),
        ("redone", "its input changed: chair_1.txt removed"),
        ("redone", "its input changed: wall_1.txt modified"),
        ("redone", "its input changed: door_1.txt added"),
        ("skipped", None),
    ]
    for k in range(4):
        want = room_blocks(load_room(annotations[k].parent), **PARAMS)
        np.testing.assert_array_equal(read_shard(out / "Area_1" / f"office_{k + 1}.blocks").features, want.features)
    assert [r["outcome"] for r in prepare(raw, out, progress=False, **PARAMS).rooms] == ["skipped"] * 5


def test_a_split_of_collected_rooms_redoes_a_room_whose_room_file_changed(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=2)
    rooms = tmp_path / "rooms"
    collect(raw, rooms, progress=False)
    prepare(rooms, tmp_path / "out", progress=False, **PARAMS)
    (raw / "Area_1" / "office_2" / "Annotations" / "chair_1.txt").unlink()
    recollected = collect(raw, rooms, progress=False)
    assert [r["outcome"] for r in recollected.rooms] == ["skipped", "redone"]
    again = prepare(rooms, tmp_path / "out", progress=False, **PARAMS)
    assert [r["outcome"] for r in again.rooms] == ["skipped", "redone"]
    assert "office_2.room" in again.rooms[1]["reason"]


def test_a_temporary_of_a_live_process_is_never_removed(tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=1), tmp_path / "out"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / "Area_1").mkdir(parents=True)
        live = out / "Area_1" / f".office_1.blocks.tmp-{sleeper.pid}"
        live.write_bytes(b"being written by a live process")
        prepare(raw, out, progress=False, **PARAMS)
        assert live.read_bytes() == b"being written by a live process"
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_second_run_into_a_locked_folder_fails_at_once_naming_the_first(tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=1, points=2_000), tmp_path / "out"
    with _native.LockedOutput(os.fspath(out)):
        with pytest.raises(OSError, match=rf"another run is writing to this folder \(pid {os.getpid()} on .*--wait-for-lock"):
            prepare(raw, out, progress=False, **PARAMS)
        for command in cli_commands():
            run = subprocess.run([*command, str(raw), str(out), "--quiet"], capture_output=True, text=True, timeout=60)
            assert run.returncode == 3, run.stderr
            assert f"another run is writing to this folder (pid {os.getpid()}" in run.stderr
        assert not (out / "Area_1").exists()  # nothing was written
    prepare(raw, out, progress=False, **PARAMS)  # free again once released


@pytest.mark.parametrize("command", cli_commands(), ids=lambda c: Path(c[0]).name)
def test_wait_for_lock_waits_for_the_first_run_then_goes_on(command: list[str], tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=1, points=2_000), tmp_path / "out"
    lock = _native.LockedOutput(os.fspath(out))
    log = tmp_path / "stderr.txt"
    with log.open("w") as stderr_file:
        waiting = subprocess.Popen([*command, str(raw), str(out), "--quiet", "--wait-for-lock"],
                                   stdout=subprocess.PIPE, stderr=stderr_file, text=True)  # fmt: skip
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and "waiting for the run" not in log.read_text():
                time.sleep(0.05)
            assert f"waiting for the run that is writing to {out} (pid {os.getpid()}" in log.read_text()
            time.sleep(0.5)
            assert waiting.poll() is None, "the second run must wait while the folder is locked"
            assert not (out / "Area_1").exists()
        finally:
            lock.release()
        stdout, _ = waiting.communicate(timeout=120)
    assert waiting.returncode == 0, log.read_text()
    assert "1 rooms (1 written" in stdout


@pytest.mark.slow
def test_two_commands_at_once_into_one_folder_never_lose_a_room(tmp_path: Path) -> None:
    commands = cli_commands()
    raw = synthetic_tree(tmp_path / "raw", rooms=6, points=40_000, seed=3)
    clean = tmp_path / "clean"
    subprocess.run([*commands[0], str(raw), str(clean), *cli_arguments()], check=True, capture_output=True)
    out = tmp_path / "out"
    env = {**os.environ, "CONTEXTNET3D_NUM_THREADS": "1"}
    pair = [commands[0], commands[-1]]  # the Python command and the Rust CLI, when built
    runs = [subprocess.Popen([*c, str(raw), str(out), *cli_arguments()], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True) for c in pair]  # fmt: skip
    results = [(run.pid, *run.communicate(timeout=300), run.returncode) for run in runs]
    codes = sorted(code for *_, code in results)
    assert codes in ([0, 0], [0, 3]), results
    for pid, _, stderr, code in results:
        if code == 3:
            other = next(p for p, *_ in results if p != pid)
            assert f"another run is writing to this folder (pid {other}" in stderr
    for shard in clean.glob("Area_1/*.blocks"):
        assert (out / "Area_1" / shard.name).read_bytes() == shard.read_bytes()
    assert pl.read_parquet(out / "manifest.parquet").equals(pl.read_parquet(clean / "manifest.parquet"))


BAD_ARGUMENTS = [
    (["--min-points", "-1"], "--min-points must be a whole number from 1 to 100000000, got -1"),
    (["--num-point", "-5"], "--num-point must be a whole number from 1 to 1048576, got -5"),
    (["--num-point", "3000000000"], "--num-point must be a whole number from 1 to 1048576, got 3000000000"),
    (["--seed", "-1"], "--seed must be a whole number from 0 to 18446744073709551615, got -1"),
    (["--threads", "-2"], "--threads must be a whole number >= 1, got -2"),
    (["--stride", "-0.5"], "--stride must be a number of metres > 0, got -0.5"),
    (["--stride", "0.0001"], "the stride must be at least --block-size / 16 = 0.0625 m"),
    (["--block-size", "0"], "--block-size must be a number of metres > 0, got 0"),
]


@pytest.mark.parametrize(("arguments", "message"), BAD_ARGUMENTS, ids=lambda a: " ".join(a) if isinstance(a, list) else "")
def test_both_commands_refuse_a_bad_number_up_front_in_the_same_words(arguments: list[str], message: str, tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=1, points=200)
    errors = []
    for command in cli_commands():
        out = tmp_path / Path(command[0]).name
        run = subprocess.run([*command, str(raw), str(out), "--quiet", *arguments], capture_output=True, text=True, timeout=60)
        assert run.returncode == 2, run.stderr
        assert message in run.stderr and "Traceback" not in run.stderr, run.stderr
        assert not out.exists()  # refused before any work
        errors.append(run.stderr.strip().splitlines()[-1])
    assert len(set(errors)) == 1, errors


def test_both_commands_refuse_a_file_or_a_room_as_raw_and_a_file_as_out(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=1, points=200)
    a_file = tmp_path / "notes.md"  # a .txt file is a scene contextnet3d-blocks split reads
    a_file.write_text("x")
    room = raw / "Area_1" / "office_1"
    cases = [
        ([str(a_file), str(tmp_path / "o1")], 2, "is a file, not a folder; RAW must be the dataset folder"),
        ([str(room), str(tmp_path / "o2")], 2, f"is a single room (it holds Annotations/); give its area folder instead: {raw / 'Area_1'}"),
        ([str(raw), str(a_file)], 2, "is a file; OUT must be a folder"),
        ([str(tmp_path / "nowhere"), str(tmp_path / "o3")], 3, "no such folder"),
    ]
    for command in cli_commands():
        for paths, code, message in cases:
            run = subprocess.run([*command, *paths, "--quiet"], capture_output=True, text=True, timeout=60)
            assert (run.returncode, message in run.stderr) == (code, True), (command, run.stderr)
    assert a_file.read_text() == "x"


@pytest.mark.slow
@pytest.mark.parametrize("command", cli_commands(), ids=lambda c: Path(c[0]).name)
def test_ctrl_c_says_how_to_resume_and_exits_130(command: list[str], tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=8, points=60_000, seed=1)
    out = tmp_path / "out"
    env = {**os.environ, "CONTEXTNET3D_NUM_THREADS": "1"}
    process = subprocess.Popen([*command, str(raw), str(out), *cli_arguments()], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(out.glob("Area_1/*.blocks")):
        time.sleep(0.01)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "interrupted; rerun the same command to resume" in stderr and "Traceback" not in stderr
    rerun = subprocess.run([*command, str(raw), str(out), *cli_arguments()], capture_output=True, text=True)
    assert rerun.returncode == 0 and "already done" in rerun.stdout, rerun.stderr


def test_a_run_whose_output_cannot_fit_on_the_disk_is_refused_up_front(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=1, points=200)
    # A sparse file: 2 TB by its size (what the estimate reads), no disk used.
    with (raw / "Area_1" / "office_1" / "Annotations" / "clutter_1.txt").open("wb") as f:
        f.truncate(2 * 10**12)
    if shutil.disk_usage(tmp_path).free > 3 * 10**11:  # below the split estimate: 2e12 / 30 B x 45 B x 4096/15000
        pytest.skip("this disk has room for the estimate")
    with pytest.raises(OSError, match="the output is estimated at .* free; free some space"):
        collect(raw, tmp_path / "py", progress=False)
    for command in cli_commands():
        out = tmp_path / Path(command[0]).name
        run = subprocess.run([*command, str(raw), str(out), "--quiet"], capture_output=True, text=True, timeout=60)
        assert run.returncode == 3 and "the output is estimated at" in run.stderr, run.stderr
        assert not out.exists()


def test_a_manifest_pointing_past_its_shard_is_a_data_format_error(tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=1), tmp_path / "out"
    result = prepare(raw, out, progress=False, **PARAMS)
    stale = result.manifest.with_columns(pl.col("row") + 1)  # as a manifest of another run would
    with pytest.raises(DataFormatError, match=r"manifest\.parquet lists row \d+ of .*office_1\.blocks, which has \d+ blocks"):
        PreparedBlocks(out, stale)[0]
