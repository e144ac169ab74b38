"""Parsing ShapeNet part once into memory-mappable arrays.

Shapes hold different point counts, so all of them go end to end into
``out/points.npy`` float32 (total, 6) (xyz, normal) and ``out/parts.npy``
uint8 (total,) (global part ids 0-49); ``out/manifest.parquet`` has one row
per shape (split, synset, category, category_index, shape_id, start, count:
its points are rows ``start : start + count``), splits in the order train,
val, test. ``prepared.json`` is written last. Shapes are parsed in chunks
kept under ``out/.partial/``, so a killed run resumes; a rerun with unchanged
inputs does nothing.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl

from contextnet3d import DataFormatError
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
from contextnet3d.shapenet_part.layout import SPLITS, PartShape, find_shapes, read_shape

POINTS = "points.npy"
PARTS = "parts.npy"
MANIFEST = "manifest.parquet"
PREPARED = "prepared.json"
PARTIAL = ".partial"
FORMAT = 1
#: Shapes per saved chunk (about 30 MB).
CHUNK = 512
SHOWN = 10

MANIFEST_SCHEMA = {
    "split": pl.Utf8,
    "synset": pl.Utf8,
    "category": pl.Utf8,
    "category_index": pl.Int64,
    "shape_id": pl.Utf8,
    "start": pl.Int64,
    "count": pl.Int64,
}


@dataclass
class ShapeNetPartPreparation:
    """What a run did.

    Attributes:
        out: the output folder.
        counts: shapes per split.
        points: points of all shapes together.
        outcome: ``"written"``, or ``"unchanged"`` when ``out`` already held
            this preparation (nothing was done).
        chunks_kept: chunks of an interrupted run reused.
        chunks_parsed: chunks parsed by this run.
    """

    out: Path
    counts: dict[str, int] = field(default_factory=dict)
    points: int = 0
    outcome: str = "written"
    chunks_kept: int = 0
    chunks_parsed: int = 0

    def summary(self) -> str:
        splits = " + ".join(f"{self.counts.get(split, 0)} {split}" for split in SPLITS)
        what = f"shapenet-part: {splits} shapes, {self.points} points"
        if self.outcome == "unchanged":
            return f"{what}: already prepared in {self.out} from the same inputs, nothing to do"
        resumed = f" ({self.chunks_kept} chunks kept from an earlier run)" if self.chunks_kept else ""
        return f"{what}: written to {self.out}{resumed}"


def _shape_key(shape: PartShape) -> list[Any]:
    return [shape.split, shape.synset, shape.shape_id, list(shape.stamp)]


def _complete(out: Path, key: str) -> int | None:
    """The total point count when ``out`` holds a whole preparation made with ``key``."""
    record = read_record(out / PREPARED)
    if record is None or record.get("key") != key or not (out / MANIFEST).is_file():
        return None
    total = int(record.get("points", -1))
    if npy_shape(out / POINTS) != (total, 6) or npy_shape(out / PARTS) != (total,):
        return None
    return total


def prepare_shapenet_part(
    raw: str | os.PathLike[str], out: str | os.PathLike[str], *, progress: bool = True
) -> ShapeNetPartPreparation:
    """Parses ``shapenetcore_partanno_segmentation_benchmark_v0_normal`` once
    into ``out`` (see the module docstring for the files).

    Args:
        raw: the dataset folder (holding ``synsetoffset2category.txt``).
        out: output folder (made if missing).
        progress: a progress bar (one summary line when stderr is not a terminal).

    Returns:
        What was done; ``outcome == "unchanged"`` when ``out`` already held it.

    Raises:
        DataFormatError: missing or bad files (file and line named); shapes
            that fail are listed together at the end, after the others are
            parsed and kept for the rerun.
        FileNotFoundError: ``raw`` is not a folder.
        OSError: a file cannot be read or written.
    """
    raw_path, out_path = Path(raw), Path(out)
    layout, stamps = find_shapes(raw_path)
    shapes = [shape for split in SPLITS for shape in layout[split]]
    if not shapes:
        raise DataFormatError(f"{raw_path}: the split lists name no shapes")
    result = ShapeNetPartPreparation(out=out_path, counts={split: len(layout[split]) for split in SPLITS})
    key = fingerprint({"format": FORMAT}, stamps, [_shape_key(s) for s in shapes])
    total = _complete(out_path, key)
    if total is not None:
        result.outcome, result.points = "unchanged", total
        return result

    out_path.mkdir(parents=True, exist_ok=True)
    store = ChunkStore(out_path / PARTIAL)
    names: list[str] = []
    failures: list[tuple[str, Exception]] = []
    with progress_bar(total=len(shapes), unit="shape", desc="shapenet-part", enabled=progress) as bar:
        for start in range(0, len(shapes), CHUNK):
            chunk = shapes[start : start + CHUNK]
            name = f"shapes-{start // CHUNK:05d}"
            names.append(name)
            chunk_key = fingerprint({"format": FORMAT}, [_shape_key(s) for s in chunk])
            if store.has(name, chunk_key):
                result.chunks_kept += 1
                bar.update(len(chunk))
                continue
            points, parts = [], []
            for shape in chunk:
                try:
                    xyz_normal, part = read_shape(shape)
                    points.append(xyz_normal)
                    parts.append(part)
                except (DataFormatError, OSError) as error:
                    failures.append((f"{shape.synset}/{shape.shape_id}", error))
                bar.update(1)
            if len(points) == len(chunk):
                store.save(name, chunk_key, {
                    "points": np.concatenate(points), "parts": np.concatenate(parts),
                    "counts": np.array([len(p) for p in parts], dtype=np.int64),
                })  # fmt: skip
                result.chunks_parsed += 1
    if failures:
        raise_failures(failures, SHOWN)

    counts = np.concatenate([store.load(name, "counts") for name in names])
    total = int(counts.sum())
    # Without prepared.json the folder reads as unfinished until the last file is in place.
    (out_path / PREPARED).unlink(missing_ok=True)
    join_chunks(store, names, "points", out_path / POINTS, (6,), np.float32, total)
    join_chunks(store, names, "parts", out_path / PARTS, (), np.uint8, total)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    manifest = pl.DataFrame(
        {
            "split": [s.split for s in shapes],
            "synset": [s.synset for s in shapes],
            "category": [s.category for s in shapes],
            "category_index": [s.category_index for s in shapes],
            "shape_id": [s.shape_id for s in shapes],
            "start": starts,
            "count": counts,
        },
        schema=MANIFEST_SCHEMA,
    )
    write_atomically(out_path / MANIFEST, lambda p: manifest.write_parquet(p))
    write_record(out_path / PREPARED, {
        "dataset": "shapenet_part", "key": key, "format": FORMAT, "raw": os.fspath(raw_path.resolve()),
        "counts": result.counts, "points": total,
    })  # fmt: skip
    store.remove()
    result.points = total
    return result
