"""Bulk preparation of S3DIS from Python: the same Rust code as the
``contextnet3d-blocks`` CLI, driven room by room with a tqdm progress bar;
the manifest is written and read with polars."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from functools import partial
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import polars as pl

from contextnet3d import DataFormatError, _native
from contextnet3d.io import write_atomically
from contextnet3d.progress import progress_bar
from contextnet3d.s3dis.blocks import Blocks, Features, Sampling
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
        manifest: one row per block (empty for ``collect``).
        kind: ``"split"`` or ``"collect"``, the job that ran.
    """

    out: Path
    rooms: list[dict[str, Any]] = field(default_factory=list)
    failures: list[tuple[str, Exception]] = field(default_factory=list)
    manifest: pl.DataFrame = field(default_factory=lambda: pl.DataFrame(schema=MANIFEST_SCHEMA))
    kind: str = "split"

    @property
    def report(self) -> list[ReportEntry]:
        return [ReportEntry(*entry) for room in self.rooms for entry in room["report"]]

    def summary(self) -> str:
        outcomes = [room["outcome"] for room in self.rooms]
        report = self.report
        text = (
            f"{len(self.rooms)} rooms ({outcomes.count('written')} written, "
            f"{outcomes.count('skipped')} already done, {outcomes.count('redone')} redone), "
            f"{sum(room['points'] for room in self.rooms)} points"
        )
        if self.kind == "split":  # a collect makes no blocks
            text += f", {self.manifest.height} blocks"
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


def _write_report(out: Path, rooms: list[dict[str, Any]]) -> None:
    rows = [(room["area"], room["name"], *entry) for room in rooms for entry in room["report"]]
    frame = pl.DataFrame(rows, schema=REPORT_SCHEMA, orient="row")
    write_atomically(out / REPORT, lambda p: frame.write_csv(p, separator="\t"))


def _manifest(rooms: list[dict[str, Any]]) -> pl.DataFrame:
    frames = [
        pl.DataFrame(
            {
                "area": [room["area"]] * len(room["counts"]),
                "room": [room["name"]] * len(room["counts"]),
                "x0": room["origins"][:, 0],
                "y0": room["origins"][:, 1],
                "n_points": room["counts"],
                "shard": [room["output"]] * len(room["counts"]),
                "row": np.arange(len(room["counts"]), dtype=np.int64),
            },
            schema=MANIFEST_SCHEMA,
        )
        for room in rooms
    ]
    return pl.concat(frames) if frames else pl.DataFrame(schema=MANIFEST_SCHEMA)


def _run(
    raw: str | os.PathLike[str],
    out: str | os.PathLike[str],
    areas: Sequence[int] | None,
    progress: bool,
    work: Callable[[tuple[str, str, str, bool], Any], dict[str, Any]],
    kind: str,
    split: tuple[float, float, int, int] | None,
    wait_for_lock: bool,
    finish: Callable[[Preparation], None] | None = None,
) -> Preparation:
    """The loop over rooms both jobs share: RAW and OUT checked, the rooms
    found, the estimated output checked against the free disk and the
    largest room against the available memory, then OUT
    locked for the whole run (another run into it, from Python or the CLI,
    fails naming this one) while every room and the report are written."""
    out_path = Path(out)
    _native.check_paths(os.fspath(raw), os.fspath(out_path))
    sources = _native.find_rooms(os.fspath(raw), areas=list(areas or []))
    _native.check_disk(sources, os.fspath(out_path), split=split)
    _native.check_memory(sources, split=split)  # the loop below holds one room at a time
    result = Preparation(out=out_path, kind=kind)
    with _native.LockedOutput(os.fspath(out_path), wait=wait_for_lock) as lock:
        bar = progress_bar(sources, unit="room", desc=kind, enabled=progress)
        for source in bar:
            bar.set_postfix_str(f"{source[0]}/{source[1]}")
            try:
                done = work(source, lock)
            except (DataFormatError, OSError) as error:
                result.failures.append((f"{source[0]}/{source[1]}", error))
                continue
            if done["outcome"] == "redone":
                bar.write(f"{done['area']}/{done['name']}: redone ({done['reason']})")
            result.rooms.append(done)
        # Each file is tried even when another fails, and a failure to write
        # them keeps the rooms' failures in its message.
        writes: list[Callable[[], None]] = [partial(_write_report, out_path, result.rooms)]
        if finish is not None:
            writes.append(partial(finish, result))
        unwritten = []
        for write in writes:
            try:
                write()
            except OSError as error:
                unwritten.append(error)
        if unwritten:
            raise OutputNotWrittenError(result, unwritten)
    return result


def _raise_failures(result: Preparation) -> None:
    if not result.failures:
        return
    listing = "; ".join(f"{room}: {error}" for room, error in result.failures)
    hint = " (rerun with on_bad_line='skip' to drop lines that cannot be repaired; finished rooms are kept)"
    first = result.failures[0][1]
    # _run records only DataFormatError and OSError: raise the first one's type.
    kind = type(first)
    raise kind(f"{len(result.failures)} rooms failed: {listing}{hint}")


def prepare(
    raw: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    block_size: float = 1.0,
    stride: float = 1.0,
    num_point: int = 4096,
    min_points: int = 100,
    sampling: Sampling = "no-replacement",
    features: Features = "pointnet",
    seed: int = 0,
    areas: Sequence[int] | None = None,
    on_bad_line: Literal["error", "skip"] = "error",
    progress: bool = True,
    raise_on_failure: bool = True,
    wait_for_lock: bool = False,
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
    that succeeded is written). Block parameters are those of
    :func:`contextnet3d.s3dis.room_blocks`.
    """

    _native.check_block_arguments(
        block_size=block_size, stride=stride, num_point=num_point, min_points=min_points,
        seed=seed, sampling=sampling, features=features,
    )  # fmt: skip

    def work(source: tuple[str, str, str, bool], lock: Any) -> dict[str, Any]:
        return _native.split_room(
            source, lock,
            block_size=block_size, stride=stride, num_point=num_point, min_points=min_points,
            sampling=sampling, features=features, seed=seed, on_bad_line=on_bad_line,
        )  # fmt: skip

    def write_manifest(result: Preparation) -> None:
        result.manifest = _manifest(result.rooms)
        write_atomically(result.out / MANIFEST, lambda p: result.manifest.write_parquet(p))

    split = (block_size, stride, num_point, min_points)
    result = _run(raw, out, areas, progress, work, "split", split, wait_for_lock, write_manifest)
    if raise_on_failure:
        _raise_failures(result)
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

    def work(source: tuple[str, str, str, bool], lock: Any) -> dict[str, Any]:
        return _native.collect_room(source, lock, on_bad_line=on_bad_line)

    result = _run(raw, out, areas, progress, work, "collect", None, wait_for_lock)
    if raise_on_failure:
        _raise_failures(result)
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
