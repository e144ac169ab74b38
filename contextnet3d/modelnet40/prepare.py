"""Parsing a ModelNet40 source once into memory-mappable arrays.

``out/`` receives, per split, ``<split>_points.npy`` float32 (S, P, 6) (xyz and
normal of every shape, P points each) and ``<split>_labels.npy`` int64 (S,);
``manifest.parquet`` (one row per shape: split, shape_id, class_name, label,
row), ``shape_names.txt`` and, last, ``prepared.json`` (what was prepared from
what). Shapes are parsed in chunks kept under ``out/.partial/`` so a killed run
resumes where it stopped; a rerun with the same parameters and unchanged
inputs does nothing.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import polars as pl

from contextnet3d import DataFormatError, set_num_threads
from contextnet3d.io import write_atomically
from contextnet3d.progress import progress_bar
from contextnet3d.io.chunks import (
    ChunkStore,
    fingerprint,
    join_chunks,
    npy_shape,
    raise_failures,
    read_record,
    write_record,
)
from contextnet3d.modelnet40 import hdf5, meshes, resampled
from contextnet3d.modelnet40.layout import SPLITS, Layout, Shape

MANIFEST = "manifest.parquet"
SHAPE_NAMES = "shape_names.txt"
PREPARED = "prepared.json"
PARTIAL = ".partial"
#: Bumped when the files written change, so older outputs are redone.
FORMAT = 1
#: Shapes per saved chunk: a kill loses at most this many (about 60 MB at 10,000 points).
CHUNK = 256
#: Failures listed in the error before "... and N more".
SHOWN = 10

MANIFEST_SCHEMA = {
    "split": pl.Utf8,
    "shape_id": pl.Utf8,
    "class_name": pl.Utf8,
    "label": pl.Int64,
    "row": pl.Int64,
}

SourceChoice = Literal["auto", "resampled", "hdf5", "meshes"]


def points_file(split: str) -> str:
    return f"{split}_points.npy"


def labels_file(split: str) -> str:
    return f"{split}_labels.npy"


@dataclass
class ModelNet40Preparation:
    """What a run did.

    Attributes:
        out: the output folder.
        source: the layout read (``"resampled"``, ``"hdf5"``, ``"meshes"``).
        num_points: points stored per shape.
        counts: shapes per split.
        num_classes: class names.
        outcome: ``"written"``, or ``"unchanged"`` when the folder already held
            this preparation (nothing was done).
        chunks_kept: chunks of an interrupted run reused.
        chunks_parsed: chunks parsed by this run.
    """

    out: Path
    source: str
    num_points: int
    counts: dict[str, int] = field(default_factory=dict)
    num_classes: int = 0
    outcome: str = "written"
    chunks_kept: int = 0
    chunks_parsed: int = 0

    def summary(self) -> str:
        splits = " + ".join(f"{self.counts.get(split, 0)} {split}" for split in SPLITS)
        what = f"modelnet40 ({self.source}): {splits} shapes of {self.num_points} points, {self.num_classes} classes"
        if self.outcome == "unchanged":
            return f"{what}: already prepared in {self.out} from the same inputs and parameters, nothing to do"
        resumed = f" ({self.chunks_kept} chunks kept from an earlier run)" if self.chunks_kept else ""
        return f"{what}: written to {self.out}{resumed}"


def find_layout(
    raw: Path, source: SourceChoice = "auto", num_points: int | None = None, seed: int = 0
) -> Layout:
    """The shapes of ``raw`` in the layout ``source`` (``"auto"``: the one
    whose files ``raw`` holds).

    Raises:
        FileNotFoundError: ``raw`` is not a folder.
        ValueError: ``"auto"`` found no layout, or a bad ``source`` / ``num_points``.
        DataFormatError: the layout's files are missing or bad.
    """
    if not raw.is_dir():
        raise FileNotFoundError(f"{raw}: no such folder")
    if num_points is not None and num_points < 1:
        raise ValueError(f"num_points must be at least 1, got {num_points}")
    if source == "auto":
        if (raw / resampled.SHAPE_NAMES).is_file():
            source = "resampled"
        elif (raw / hdf5.split_list("train")).is_file() or (raw / hdf5.split_list("test")).is_file():
            source = "hdf5"
        elif any(raw.glob("*/train/*.off")) or any(raw.glob("*/test/*.off")):
            source = "meshes"
        else:
            raise ValueError(
                f"{raw} holds none of the ModelNet40 layouts: expected {resampled.SHAPE_NAMES} "
                f"({resampled.NAME}), {hdf5.split_list('train')} ({hdf5.NAME}) or "
                f"<class>/train/<class>_NNNN.off ({meshes.NAME}) in it"
            )
    if source == "resampled":
        return resampled.find_resampled(raw, num_points)
    if source == "hdf5":
        return hdf5.find_hdf5(raw, num_points)
    if source == "meshes":
        return meshes.find_meshes(raw, num_points, seed)
    raise ValueError(f"source must be 'auto', 'resampled', 'hdf5' or 'meshes', got {source!r}")


def _shape_key(shape: Shape) -> list[Any]:
    return [shape.split, shape.shape_id, shape.label, shape.stamp]


def _read(read: Callable[[], npt.NDArray[np.float32]]) -> tuple[Any, str | None]:
    """Runs one shape's reader: (points, None), or (None, error kind) with the
    message as the first item. Errors travel as text so that a worker process
    returns them whatever the exception class."""
    try:
        return read(), None
    except DataFormatError as error:
        return str(error), "data"
    except OSError as error:
        return str(error), "io"


def _worker_init() -> None:
    # The processes already share the cores: one kernel thread each.
    set_num_threads(1)


def _complete(out: Path, key: str, counts: dict[str, int], num_points: int) -> bool:
    """Whether ``out`` holds a whole preparation made with ``key``."""
    record = read_record(out / PREPARED)
    if record is None or record.get("key") != key or not (out / MANIFEST).is_file():
        return False
    return all(
        npy_shape(out / points_file(split)) == (counts[split], num_points, 6)
        and npy_shape(out / labels_file(split)) == (counts[split],)
        for split in SPLITS
    )


def prepare_modelnet40(
    raw: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    num_points: int | None = None,
    source: SourceChoice = "auto",
    seed: int = 0,
    workers: int = 1,
    progress: bool = True,
) -> ModelNet40Preparation:
    """Parses a ModelNet40 source once into ``out`` (see the module docstring
    for the files).

    Args:
        raw: ``modelnet40_normal_resampled``, ``modelnet40_ply_hdf5_2048`` or
            ModelNet40's mesh tree (``<class>/{train,test}/<class>_NNNN.off``).
        out: output folder (made if missing).
        num_points: points stored per shape. None: all the source has (10,000
            for resampled, 2048 for HDF5) or, for meshes, 10,000 sampled. For
            the point files, the first ``num_points`` are kept.
        source: the layout of ``raw``; ``"auto"`` tells it from its files.
        seed: the sampling seed of meshes (ignored for the point layouts).
        workers: processes parsing or sampling shapes at once (meshes and the
            resampled text files; HDF5 files are read in this process). The
            result does not depend on it.
        progress: a progress bar (one summary line when stderr is not a terminal).

    Returns:
        What was done; ``outcome == "unchanged"`` when ``out`` already held
        this preparation.

    Raises:
        DataFormatError: missing or bad files of the layout; shapes that fail
            are listed together at the end (file and line named), after the
            others are parsed and kept for the rerun.
        ValueError: no layout recognised in ``raw``, or bad arguments.
        OSError: a file cannot be read or written.
    """
    raw_path, out_path = Path(raw), Path(out)
    layout = find_layout(raw_path, source, num_points, seed)
    counts = {split: len(layout.shapes[split]) for split in SPLITS}
    result = ModelNet40Preparation(
        out=out_path, source=layout.source, num_points=layout.num_points, counts=counts,
        num_classes=len(layout.shape_names),
    )  # fmt: skip
    if not any(counts.values()):
        raise DataFormatError(f"{raw_path}: the split lists name no shapes")
    parameters = {"format": FORMAT, "source": layout.source, "num_points": layout.num_points, **layout.parameters}
    shapes = [shape for split in SPLITS for shape in layout.shapes[split]]
    key = fingerprint(parameters, layout.shape_names, layout.stamps, [_shape_key(s) for s in shapes])
    if _complete(out_path, key, counts, layout.num_points):
        result.outcome = "unchanged"
        return result

    out_path.mkdir(parents=True, exist_ok=True)
    store = ChunkStore(out_path / PARTIAL)
    chunk_names: dict[str, list[str]] = {split: [] for split in SPLITS}
    failures: list[tuple[str, Exception]] = []
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    pool = None
    if workers > 1 and layout.parallel:
        # spawn, not fork: a forked child would inherit the Rust thread pool's state without its threads.
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init)
    run_all: Callable[[list[Shape]], Iterable[tuple[Any, str | None]]] = (
        (lambda chunk: map(_read, [s.read for s in chunk]))
        if pool is None
        else (lambda chunk: pool.map(_read, [s.read for s in chunk], chunksize=4))
    )
    bar = progress_bar(total=len(shapes), unit="shape", desc=f"modelnet40 {layout.source}", enabled=progress)
    try:
        for split in SPLITS:
            split_shapes = layout.shapes[split]
            for start in range(0, len(split_shapes), CHUNK):
                chunk = split_shapes[start : start + CHUNK]
                name = f"{split}-{start // CHUNK:05d}"
                chunk_names[split].append(name)
                chunk_key = fingerprint(parameters, [_shape_key(s) for s in chunk])
                if store.has(name, chunk_key):
                    result.chunks_kept += 1
                    bar.update(len(chunk))
                    continue
                points = np.empty((len(chunk), layout.num_points, 6), dtype=np.float32)
                failed = False
                for i, (shape, (value, error)) in enumerate(zip(chunk, run_all(chunk))):
                    if error is None:
                        points[i] = value
                    else:
                        kind = DataFormatError if error == "data" else OSError
                        failures.append((shape.shape_id, kind(value)))
                        failed = True
                    bar.update(1)
                if not failed:
                    labels = np.array([s.label for s in chunk], dtype=np.int64)
                    store.save(name, chunk_key, {"points": points, "labels": labels})
                    result.chunks_parsed += 1
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    if failures:
        raise_failures(failures, SHOWN)

    # From here the old files are replaced one by one: without prepared.json
    # the folder reads as unfinished until the last is in place.
    (out_path / PREPARED).unlink(missing_ok=True)
    for split in SPLITS:
        rows = counts[split]
        join_chunks(store, chunk_names[split], "points", out_path / points_file(split),
                    (layout.num_points, 6), np.float32, rows)  # fmt: skip
        join_chunks(store, chunk_names[split], "labels", out_path / labels_file(split), (), np.int64, rows)
    manifest = pl.DataFrame(
        {
            "split": [s.split for s in shapes],
            "shape_id": [s.shape_id for s in shapes],
            "class_name": [s.class_name for s in shapes],
            "label": [s.label for s in shapes],
            "row": [row for split in SPLITS for row in range(counts[split])],
        },
        schema=MANIFEST_SCHEMA,
    )
    write_atomically(out_path / MANIFEST, lambda p: manifest.write_parquet(p))
    names_text = "".join(f"{name}\n" for name in layout.shape_names)
    write_atomically(out_path / SHAPE_NAMES, lambda p: p.write_text(names_text, encoding="utf-8"))
    record = {
        "dataset": "modelnet40", "key": key, **parameters, "raw": os.fspath(raw_path.resolve()),
        "counts": counts, "num_classes": len(layout.shape_names),
    }  # fmt: skip
    write_record(out_path / PREPARED, record)
    store.remove()
    return result

