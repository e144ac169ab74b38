"""A run's limits and the failures around its last files (issue 11, items 3,
12 and 13): rooms too large for the available memory are refused up front,
in the same words by both commands; a thread count over the bound names
``--threads`` (or CONTEXTNET3D_NUM_THREADS) in both; a report or manifest
that cannot be written never hides the rooms that failed, and what was
already in the output folder stays as it was."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from contextnet3d.s3dis import collect, prepare
from contextnet3d.s3dis.prepare import OutputNotWrittenError

from .test_prepare import PARAMS, cli_arguments, cli_commands, synthetic_tree


def available_memory() -> int | None:
    """MemAvailable + SwapFree of /proc/meminfo, in bytes (None elsewhere)."""
    try:
        fields = dict(line.split(":", 1) for line in Path("/proc/meminfo").read_text().splitlines())
    except OSError:
        return None
    kib = lambda name: int(fields.get(name, "0 kB").split()[0])  # noqa: E731
    return (kib("MemAvailable") + kib("SwapFree")) * 1024


def add_bad_room(raw: Path) -> None:
    """Area_1/office_9 whose one file has a line no repair makes valid."""
    annotations = raw / "Area_1" / "office_9" / "Annotations"
    annotations.mkdir(parents=True)
    (annotations / "wall_1.txt").write_text("1 2 3 4 5 6\n1 2 3 4 5\n")


def test_rooms_that_cannot_fit_in_memory_are_refused_up_front_in_the_same_words(tmp_path: Path) -> None:
    available = available_memory()
    if available is None:
        pytest.skip("no /proc/meminfo: the memory check is skipped on this system")
    raw = synthetic_tree(tmp_path / "raw", rooms=1, points=200)
    # A sparse file whose size (what the estimates read: 30 bytes a line)
    # says 1.5x as many points as 80 bytes each of the available memory hold.
    points = available * 3 // 2 // 80
    with (raw / "Area_1" / "office_1" / "Annotations" / "clutter_1.txt").open("wb") as f:
        f.truncate(points * 30)
    # The output estimate (collect: 16 bytes a point) must fit on the disk,
    # or the disk check refuses first.
    if shutil.disk_usage(tmp_path).free < points * 16 * 2:
        pytest.skip("this disk has too little room for the test's output estimate")
    with pytest.raises(ValueError, match=r"Area_1/office_1 \(about \d+ points\), is estimated to need .* of memory to read"):
        collect(raw, tmp_path / "py", progress=False)
    errors = []
    for command in cli_commands():
        collect_flag = ["--collect"] if "prepare" in command else []
        if "split" in command:  # the Rust binary's collect subcommand
            command = [*command[:-1], "collect"]
        out = tmp_path / Path(command[0]).name
        run = subprocess.run([*command, str(raw), str(out), "--quiet", *collect_flag], capture_output=True, text=True, timeout=60)
        assert run.returncode == 2, run.stderr
        last = run.stderr.strip().splitlines()[-1]
        assert "Traceback" not in run.stderr
        assert re.search(r"the largest room, Area_1/office_1 \(about \d+ points\), is estimated to need [\d.]+ [KMGTPE]iB of memory "
                         r"to read, and this machine has [\d.]+ [KMGTPE]iB available", last), last  # fmt: skip
        assert "free memory" in last
        assert not out.exists()  # refused before anything was made
        # The available memory moves between the runs: compare the words.
        errors.append(re.sub(r"[\d.]+ [KMGTPE]iB", "N", last))
    assert len(set(errors)) == 1, errors


def test_a_split_whose_blocks_cannot_fit_in_memory_says_to_lower_the_points_or_raise_the_stride(tmp_path: Path) -> None:
    available = available_memory()
    if available is None:
        pytest.skip("no /proc/meminfo: the memory check is skipped on this system")
    raw = synthetic_tree(tmp_path / "raw", rooms=1, points=200)
    # At 1 m / 0.0625 m each point is in 256 blocks, and 15,000 points a
    # block keep every one: 256 x (8 + 45) bytes a point for the blocks, 80
    # to read. Reading fits (1 % of the memory); the blocks do not.
    per_point = 80 + 256 * (8 + 45)
    points = available * 3 // 2 // per_point + 1
    with (raw / "Area_1" / "office_1" / "Annotations" / "clutter_1.txt").open("wb") as f:
        f.truncate(points * 30)
    if shutil.disk_usage(tmp_path).free < points * 256 * 45 * 1.2:
        pytest.skip("this disk has too little room for the test's output estimate")
    with pytest.raises(ValueError, match="to read and cut into blocks .* use a smaller num_point or a larger stride, free memory"):
        prepare(raw, tmp_path / "py", progress=False, stride=0.0625, num_point=15_000, min_points=1)
    errors = []
    for command in cli_commands():
        out = tmp_path / Path(command[0]).name
        flags = ["--stride", "0.0625", "--num-point", "15000", "--min-points", "1"]
        run = subprocess.run([*command, str(raw), str(out), *flags, "--quiet"], capture_output=True, text=True, timeout=60)
        assert run.returncode == 2 and "use a smaller --num-point or a larger --stride, free memory" in run.stderr, run.stderr
        assert not out.exists()
        errors.append(re.sub(r"[\d.]+ [KMGTPE]iB", "N", run.stderr.strip().splitlines()[-1]))
    assert len(set(errors)) == 1, errors


@pytest.mark.parametrize("threads", ["100000", str(2**70)])
def test_a_thread_count_over_the_bound_names_the_flag_in_both_commands(threads: str, tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=1, points=200)
    errors = []
    for command in cli_commands():
        out = tmp_path / Path(command[0]).name
        run = subprocess.run([*command, str(raw), str(out), "--quiet", "--threads", threads], capture_output=True, text=True, timeout=60)
        assert run.returncode == 2, run.stderr
        last = run.stderr.strip().splitlines()[-1]
        assert last.startswith("error: --threads asks for ") and "use at most" in last, run.stderr
        assert not out.exists()
        errors.append(last)
    assert len(set(errors)) == 1, errors


def test_a_bad_thread_count_in_the_environment_is_refused_before_any_work(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=1, points=200)
    for value, words in [("100000", 'CONTEXTNET3D_NUM_THREADS="100000" asks for 100000 worker threads'),
                         ("two", 'CONTEXTNET3D_NUM_THREADS="two" is not a positive whole number')]:  # fmt: skip
        errors = []
        for command in cli_commands():
            out = tmp_path / Path(command[0]).name
            env = {**os.environ, "CONTEXTNET3D_NUM_THREADS": value}
            run = subprocess.run([*command, str(raw), str(out), "--quiet"], env=env, capture_output=True, text=True, timeout=60)
            assert run.returncode == 2 and words in run.stderr, run.stderr
            assert "failed" not in run.stderr  # not met room by room
            assert not out.exists()
            errors.append(run.stderr.strip().splitlines()[-1])
        assert len(set(errors)) == 1, errors


def test_a_report_that_cannot_be_written_keeps_the_failures_and_what_was_written(tmp_path: Path) -> None:
    raw, out = synthetic_tree(tmp_path / "raw", rooms=2, points=4_000), tmp_path / "out"
    first = prepare(raw, out, progress=False, **PARAMS)
    add_bad_room(raw)
    # Folders where the manifest and report go: their temporaries cannot be
    # renamed onto them, as a read-only or full folder refuses them (tests
    # run as root, whom chmod does not stop). The core's loop writes both.
    for name in ("manifest.parquet", "report.tsv"):
        (out / name).rename(tmp_path / name)
        (out / name).mkdir()
        (out / name / "kept.txt").write_text("mine")
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file() and not p.name.startswith(".")}
    with pytest.raises(OutputNotWrittenError) as caught:
        prepare(raw, out, progress=False, raise_on_failure=False, **PARAMS)
    message = str(caught.value)
    # Both files are named, then the room that failed with its file and line.
    assert "could not write 2 of the run's files" in message and "report.tsv" in message and "manifest.parquet" in message
    assert "1 rooms failed:" in message and "Area_1/office_9:" in message and "wall_1.txt, line 2" in message, message
    assert "rerun the same command" in message
    assert isinstance(caught.value, OSError)  # what callers that catch OSError expect
    assert all(isinstance(error, OSError) for error in caught.value.errors)
    assert [room for room, _ in caught.value.preparation.failures] == ["Area_1/office_9"]
    assert len(caught.value.preparation.rooms) == len(first.rooms) == 2
    # Nothing that was in the folder changed: the shards and the folders in the way.
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file() and not p.name.startswith(".")}
    assert after == before
    assert not [p for p in out.rglob(".*tmp-*")]  # no temporary left behind
    for name in ("manifest.parquet", "report.tsv"):
        shutil.rmtree(out / name)
    again = prepare(raw, out, progress=False, raise_on_failure=False, **PARAMS)  # writable again: goes on
    assert [room for room, _ in again.failures] == ["Area_1/office_9"]
    assert [r["outcome"] for r in again.rooms] == ["skipped", "skipped"]
    assert (out / "manifest.parquet").read_bytes() == (tmp_path / "manifest.parquet").read_bytes()


def test_both_commands_list_the_failed_rooms_when_the_report_cannot_be_written(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=2, points=4_000)
    add_bad_room(raw)
    for command in cli_commands():
        out = tmp_path / Path(command[0]).name
        # A folder where the report goes: its temporary cannot be renamed onto it.
        (out / "report.tsv").mkdir(parents=True)
        (out / "report.tsv" / "kept.txt").write_text("mine")
        run = subprocess.run([*command, str(raw), str(out), *cli_arguments()], capture_output=True, text=True, timeout=120)
        assert run.returncode == 3, run.stderr
        assert "Area_1/office_9:" in run.stderr and "wall_1.txt, line 2" in run.stderr, run.stderr
        assert "report.tsv" in run.stderr and "rerun the same command" in run.stderr, run.stderr
        assert "Traceback" not in run.stderr
        # The rooms that succeeded are written, the manifest too, and the folder in the way is untouched.
        assert sorted(p.name for p in out.glob("Area_1/*.blocks")) == ["office_1.blocks", "office_2.blocks"]
        assert (out / "manifest.parquet").is_file()
        assert (out / "report.tsv" / "kept.txt").read_text() == "mine"
        assert not [p for p in out.rglob(".*tmp-*")]  # no temporary left behind
