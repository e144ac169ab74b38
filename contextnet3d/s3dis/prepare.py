"""Bulk preparation of S3DIS from Python: the Rust core's preparation loop,
the same as the ``contextnet3d-blocks`` CLI's, with a tqdm progress bar;
the manifest is read back with polars."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import polars as pl

from contextnet3d import DataFormatError, _native
from contextnet3d.blocks import BlockOptions, block_options
from contextnet3d.progress import progress_bar
from contextnet3d.s3dis.blocks import Blocks
from contextnet3d.s3dis.room import ReportEntry, Room
from contextnet3d.s3dis.store import read_container

MANIFEST = "manifest.parquet"
REPORT = "report.tsv"

#: Columns of ``manifest.parquet``: one row per block.
MANIFEST_SCHEMA = {
    "area": pl.Utf8,
    "room": pl.Utf8,
    "x0": pl.Float64,
    "y0": pl.Float64,
    "n_points": pl.Int64,
    "shard": pl.Utf8,
    "row": pl.Int64,
}
REPORT_SCHEMA = {
    "area": pl.Utf8,
    "room": pl.Utf8,
    "file": pl.Utf8,
    "line": pl.Int64,
    "action": pl.Utf8,
    "text": pl.Utf8,
    "detail": pl.Utf8,
}


@dataclass
class Preparation:
    """What a run did.

    Attributes:
        out: the output folder.
        rooms: one dict per room prepared (area, name, outcome ``"written"`` /
            ``"skipped"`` / ``"redone"``, reason, output, points, origins,
            counts, report).
        failures: (``"Area_N/room"``, error) for rooms that failed.
        manifest: one row per block (empty for ``collect``), as written to
            ``out/manifest.parquet``.
        kind: ``"split"`` or ``"collect"``, the job that ran.
        totals: the core's summary line (rooms by outcome, points and, for a
            split, blocks), the same words as ``contextnet3d-blocks``.
    """

    out: Path
    rooms: list[dict[str, Any]] = field(default_factory=list)
    failures: list[tuple[str, Exception]] = field(default_factory=list)
    manifest: pl.DataFrame = field(default_factory=lambda: pl.DataFrame(schema=MANIFEST_SCHEMA))
    kind: str = "split"
    totals: str = ""

    @property
    def report(self) -> list[ReportEntry]:
        return [ReportEntry(*entry) for room in self.rooms for entry in room["report"]]

    def summary(self) -> str:
        text = self.totals
        report = self.report
        if report:
            repaired = sum(entry.action == "repaired" for entry in report)
            text += f"; {repaired} lines repaired, {len(report) - repaired} skipped (see {self.out / REPORT})"
        return text


class OutputNotWrittenError(OSError):
    """The report or manifest of a run could not be written (a read-only or
    full output folder). The message lists the rooms that failed, so that
    they are not hidden behind it; the files already in the folder are as
    they were (every one is written atomically).

    Attributes:
        preparation: what the run did (rooms prepared, failures).
        errors: the errors of the files that could not be written.
    """

    def __init__(self, preparation: Preparation, errors: list[OSError]) -> None:
        lines = [f"could not write {len(errors)} of the run's files in {preparation.out}:"]
        lines += [f"  {error}" for error in errors]
        lines.append(f"{len(preparation.rooms)} rooms are done (their files are kept)")
        if preparation.failures:
            lines.append(f"{len(preparation.failures)} rooms failed:")
            lines += [f"  {room}: {error}" for room, error in preparation.failures]
        lines.append("make the folder writable (or free space) and rerun the same command; finished rooms are kept")
        super().__init__("\n".join(lines))
        self.preparation = preparation
        self.errors = errors


class _RoomsBar:
    """The core loop's progress events on a tqdm bar (created once the rooms
    are known); a redone room is printed above it."""

    def __init__(self, desc: str, enabled: bool) -> None:
        self.desc = desc
        self.enabled = enabled
        self.bar: Any = None

    def __call__(self, event: str, room: str, total: int, note: str) -> None:
        if event == "planned":
            self.bar = progress_bar(total=total, unit="room", desc=self.desc, enabled=self.enabled)
        elif self.bar is not None and event == "started":
            self.bar.set_postfix_str(room)
        elif self.bar is not None and event == "finished":
            if note:
                self.bar.write(f"{room}: {note}")
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_preparation(
    inputs: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    options: BlockOptions | None,
    areas: Sequence[int] | None,
    on_bad_line: Literal["error", "skip"],
    progress: bool,
    wait_for_lock: bool,
    *,
    flags: bool = False,
) -> Preparation:
    """The core's preparation loop (the same as ``contextnet3d-blocks``'s):
    RAW and OUT checked, the rooms found, the estimated output checked
    against the free disk and the largest room against the available
    memory, OUT locked for the whole run (another run into it, from Python
    or the CLI, fails naming this one) while every room, the report and (for
    a split, ``options`` given) the manifest are written. A manifest or
    report that could not be written is an :class:`OutputNotWrittenError`
    listing the rooms that failed.

    ``inputs`` are S3DIS trees or scene files, folders of them and globs
    (docs/preparation.md); a refused argument is named by its keyword, or by
    its command-line flag with ``flags``."""
    kind = "collect" if options is None else "split"
    bar = _RoomsBar(kind, progress)
    try:
        done = _native.prepare_run(
            [os.fspath(i) for i in inputs], os.fspath(out), options, areas=list(areas or []),
            on_bad_line=on_bad_line, wait_for_lock=wait_for_lock, progress=bar, flags=flags,
        )  # fmt: skip
    finally:
        bar.close()
    result = Preparation(out=Path(out), rooms=done["rooms"], failures=done["failures"], kind=kind, totals=done["summary"])
    if done["not_written"]:
        raise OutputNotWrittenError(result, done["not_written"])
    if options is not None:
        result.manifest = load_manifest(out)
    return result


def raise_failures(result: Preparation) -> None:
    if not result.failures:
        return
    listing = "; ".join(f"{room}: {error}" for room, error in result.failures)
    hint = " (rerun with on_bad_line='skip' to drop lines that cannot be repaired; finished rooms are kept)"
    # Raised as the first failure's type (DataFormatError, OSError, ...).
    kind = type(result.failures[0][1])
    raise kind(f"{len(result.failures)} rooms failed: {listing}{hint}")


def prepare(
    raw: str | os.PathLike[str],
    out: str | os.PathLike[str],
    options: BlockOptions | None = None,
    *,
    areas: Sequence[int] | None = None,
    on_bad_line: Literal["error", "skip"] = "error",
    progress: bool = True,
    raise_on_failure: bool = True,
    wait_for_lock: bool = False,
    **changes: Any,
) -> Preparation:
    """Cuts every room under ``raw`` into blocks: ``out/Area_N/<room>.blocks``
    (one shard per room), ``out/manifest.parquet`` (one row per block: area,
    room, x0, y0, n_points, shard, row) and ``out/report.tsv`` (every repaired
    or skipped line).

    ``raw`` is the dataset folder (holding ``Area_N``), one ``Area_N`` folder,
    or an output of :func:`collect`. Rooms run one at a time (each in parallel
    inside), so memory is bounded by the largest room. Every file is written
    under a temporary name and renamed; a rerun keeps rooms already done with
    the same parameters from the same input files (names, sizes, modification
    times) whose every array matches its checksum, and redoes the others.
    The loop is the Rust core's, the same as ``contextnet3d-blocks split``'s
    (docs/preparation.md); a Ctrl-C stops it between rooms (KeyboardInterrupt),
    and the same call again resumes.

    One run at a time writes into ``out``: it is locked for the run (the
    ``contextnet3d-blocks`` CLI takes the same lock). Another run there makes
    this one fail at once naming it, or wait with ``wait_for_lock=True``.
    Arguments, RAW and OUT are checked before any work, and a run whose
    estimated output exceeds the free disk, or whose largest room would
    need more memory than is available, is refused. A report or manifest
    that cannot be written is an :class:`OutputNotWrittenError` listing the
    rooms that failed.

    A room that fails does not stop the others; with ``raise_on_failure`` the
    failures are raised together at the end (after the manifest of the rooms
    that succeeded is written).

    Args:
        raw: the input (see above).
        out: the output folder.
        options: the block parameters (:class:`contextnet3d.blocks.BlockOptions`).
        areas: only these area numbers (default all).
        on_bad_line: lines no repair makes valid: fail the room, or skip them.
        progress: show a tqdm bar.
        raise_on_failure: raise the rooms' failures at the end.
        wait_for_lock: wait for another run into ``out`` instead of failing.
        **changes: fields of :class:`BlockOptions` to change (``stride=0.5``).
    """
    options = block_options(options, changes)
    # A run also takes the command line's ranges (no kilometre blocks, no 16-fold overlap).
    _native.check_block_arguments(**dataclasses.asdict(options))
    result = run_preparation([raw], out, options, areas, on_bad_line, progress, wait_for_lock)
    if raise_on_failure:
        raise_failures(result)
    return result


def collect(
    raw: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    areas: Sequence[int] | None = None,
    on_bad_line: Literal["error", "skip"] = "error",
    progress: bool = True,
    raise_on_failure: bool = True,
    wait_for_lock: bool = False,
) -> Preparation:
    """Parses every raw room once into ``out/Area_N/<room>.room``, binary and
    memory-mappable (:func:`read_room_file`); :func:`prepare` accepts ``out``
    as its input. Resumable like :func:`prepare`."""
    result = run_preparation([raw], out, None, areas, on_bad_line, progress, wait_for_lock)
    if raise_on_failure:
        raise_failures(result)
    return result


def read_room_file(path: str | os.PathLike[str]) -> Room:
    """A room cached by :func:`collect` (read by the Rust core, not mapped)."""
    fields = _native.read_room_file(os.fspath(path))
    report = [ReportEntry(*entry) for entry in fields.pop("report")]
    return Room(report=report, **fields)


def read_shard(path: str | os.PathLike[str], *, verify: bool = True) -> Blocks:
    """The blocks of one ``.blocks`` shard, memory-mapped (read-only).

    Args:
        path: the shard.
        verify: first read every array once and compare it with its checksum
            (a flipped byte is a DataFormatError naming the file and array).

    Raises:
        DataFormatError: a damaged shard (the message says to delete and re-create it).
    """
    arrays, _ = read_container(path, "blocks", verify=verify)
    return Blocks(
        features=arrays["features"], labels=arrays["labels"], indices=arrays["indices"],
        origins=arrays["origins"], counts=arrays["counts"],
    )  # fmt: skip


def prepared_block_options(out: str | os.PathLike[str]) -> BlockOptions:
    """The block parameters a prepared folder was made with, as its shards record
    them (every shard of a folder has the same: a rerun with others is refused).

    Raises:
        DataFormatError: no manifest, no shards, or a shard without the parameters.
    """
    out = Path(out)
    manifest = load_manifest(out)
    if manifest.height == 0:
        raise DataFormatError(f"{out / MANIFEST} lists no blocks; prepare the data again")
    shard = out / manifest["shard"][0]
    _, meta = read_container(shard, "blocks")
    recorded = dict(meta)
    names = [f.name for f in dataclasses.fields(BlockOptions)]
    missing = sorted(set(names) - set(recorded))
    if missing:
        raise DataFormatError(f"{shard} does not record its block parameters {missing}; prepare the data again")
    numbers = {"block_size": float, "stride": float, "num_point": int, "min_points": int, "seed": int}
    return BlockOptions(**{name: numbers.get(name, str)(recorded[name]) for name in names})  # type: ignore[arg-type]


def load_manifest(out: str | os.PathLike[str]) -> pl.DataFrame:
    """``out/manifest.parquet`` as a polars DataFrame."""
    return pl.read_parquet(Path(out) / MANIFEST)


class PreparedBlocks:
    """The blocks of a prepared folder, indexed by manifest row; shards are
    memory-mapped on first use, so a training loader touches only what it reads.

    Each shard's checksums are verified once, when it is first opened
    (``verify=False`` skips that; see docs/benchmarks.md for its cost).

    ``blocks[i]`` is ``(features float32 (num_point, 9), labels uint8 (num_point,))``,
    copies of the block's rows: writable, so ``torch.utils.data.DataLoader`` and
    in-place augmentation take them as they are, while the shard stays read-only.
    """

    def __init__(
        self, out: str | os.PathLike[str], manifest: pl.DataFrame | None = None, *, verify: bool = True
    ) -> None:
        self.out = Path(out)
        self.verify = verify
        self.manifest = load_manifest(out) if manifest is None else manifest
        self._shards: dict[str, Blocks] = {}
        self._shard = self.manifest["shard"].to_list()
        self._row = self.manifest["row"].to_numpy()
        rows = self.manifest.group_by("shard").agg(pl.col("row").max())
        self._last_row = dict(zip(rows["shard"].to_list(), rows["row"].to_list()))

    def __len__(self) -> int:
        return self.manifest.height

    def shard(self, name: str) -> Blocks:
        if name not in self._shards:
            blocks = read_shard(self.out / name, verify=self.verify)
            if self._last_row.get(name, -1) >= len(blocks):
                raise DataFormatError(
                    f"{self.out / MANIFEST} lists row {self._last_row[name]} of {self.out / name}, "
                    f"which has {len(blocks)} blocks; the two come from different runs: rerun prepare "
                    "with the same arguments to make them agree"
                )
            self._shards[name] = blocks
        return self._shards[name]

    def __getitem__(self, i: int) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8]]:
        blocks = self.shard(self._shard[i])
        row = int(self._row[i])
        return np.array(blocks.features[row]), np.array(blocks.labels[row])
