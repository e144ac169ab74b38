"""Scans larger than memory, tile by tile.

The scene is streamed in chunks twice: once for its bounds, once to write each
point into the temporary file of every tile whose region holds it. A tile is a
square of the block grid (its side a multiple of the stride) plus a halo: every
point within one block (and one stride, for rounding) of the square. Each tile
then runs the blocks that hold at least one of its core points — all their
points lie in the halo — and keeps its core points' results, written into the
caller's (memory-mapped) arrays at the points' positions in the scene.

Blocks, shuffles, features and the summation order of a point's passes are those
of the untiled run (:func:`contextnet3d.inference.scene.predict_scene`): the grid
and the feature maxima are the whole scene's, a block's passes depend only on
the seed, its grid position and its members in scene order, and every forward
call has the same shape. So the tiled labels and probabilities equal the
untiled ones exactly, with memory bounded by one tile and one chunk.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from contextnet3d.inference.predictor import Predictor
from contextnet3d.inference.scene import PredictOptions, SceneArrays, accumulate_probabilities, finish_prediction
from contextnet3d.metrics import ConfusionMatrix

#: One point of a tile's temporary file.
RECORD = np.dtype([("index", "<i8"), ("xyz", "<f4", (3,)), ("xy", "<f8", (2,)), ("rgb", "u1", (3,)), ("label", "<i8")])
#: Label of a point without ground truth, in the tile files.
NO_LABEL = -1


@dataclass(frozen=True, eq=False)
class Chunk:
    """Consecutive points of a scene.

    Attributes:
        xyz: float64 (n, 3) in the scene's own coordinates.
        rgb: uint8 (n, 3) or None.
        labels: int64 (n,) or None.
    """

    xyz: npt.NDArray[np.float64]
    rgb: npt.NDArray[np.uint8] | None
    labels: npt.NDArray[np.int64] | None


class ChunkSource(Protocol):
    """A scene read in consecutive chunks, as often as asked."""

    # Read-only members, so that sources with computed properties qualify.
    @property
    def name(self) -> str: ...
    @property
    def has_colour(self) -> bool: ...
    @property
    def has_labels(self) -> bool: ...

    def chunks(self, max_points: int) -> Iterator[Chunk]: ...


@dataclass(eq=False)
class ArraySource:
    """A scene already in memory, served in chunks (tests, small inputs).

    Args:
        xyz: float64 (N, 3) in the scene's own coordinates.
        rgb: uint8 (N, 3) or None.
        labels: (N,) or None.
        name: for messages.
    """

    xyz: npt.NDArray[np.float64]
    rgb: npt.NDArray[np.uint8] | None
    labels: npt.NDArray[np.int64] | None
    name: str = "scene"

    @property
    def has_colour(self) -> bool:
        return self.rgb is not None

    @property
    def has_labels(self) -> bool:
        return self.labels is not None

    def chunks(self, max_points: int) -> Iterator[Chunk]:
        for start in range(0, len(self.xyz), max_points):
            part = slice(start, start + max_points)
            yield Chunk(
                np.asarray(self.xyz[part], np.float64),
                None if self.rgb is None else np.asarray(self.rgb[part], np.uint8),
                None if self.labels is None else np.asarray(self.labels[part], np.int64),
            )


@dataclass(frozen=True)
class TiledResult:
    """What a tiled run found besides the labels it wrote.

    Attributes:
        points: points labelled.
        tiles: tiles run (those with points).
        blocks: blocks run, summed over tiles (a block meeting two tiles' cores
            is run by both).
        passes: forward passes, summed over tiles.
        predicted_counts: int64 (classes,), points per predicted class.
        confusion: the (classes, classes) counts against the scene's labels, or
            None without labels.
    """

    points: int
    tiles: int
    blocks: int
    passes: int
    predicted_counts: npt.NDArray[np.int64]
    confusion: ConfusionMatrix | None


def scene_bounds(source: ChunkSource, chunk_points: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int]:
    """The scene's minimum and maximum corners and its point count, by one pass.

    Raises:
        ValueError: a non-finite coordinate (naming the point), or no points.
    """
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    count = 0
    for chunk in source.chunks(chunk_points):
        if len(chunk.xyz) == 0:
            continue
        finite = np.isfinite(chunk.xyz).all(axis=1)
        if not finite.all():
            raise ValueError(f"{source.name}: point {count + int(np.flatnonzero(~finite)[0])} has a non-finite coordinate")
        lo, hi = np.minimum(lo, chunk.xyz.min(axis=0)), np.maximum(hi, chunk.xyz.max(axis=0))
        count += len(chunk.xyz)
    if count == 0:
        raise ValueError(f"{source.name} has no points to label")
    return lo, hi, count


def tile_side(tile_size: float, stride: float) -> float:
    """The tile side: ``tile_size`` rounded up to a whole number of strides, so
    tiles are aligned to the block grid."""
    if not (math.isfinite(tile_size) and tile_size > 0):
        raise ValueError(f"tile_size must be a positive number of metres, got {tile_size}")
    return max(1, math.ceil(tile_size / stride - 1e-9)) * stride


def _tile_ranges(v: npt.NDArray[np.float64], side: float, margin: float, count: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    span = int(math.ceil(2 * margin / side)) + 2
    first = np.floor((v - margin) / side).astype(np.int64)
    candidates = first[:, None] + np.arange(span, dtype=np.int64)[None, :]
    start = candidates.astype(np.float64) * side
    inside = (candidates >= 0) & (candidates < count) & (start - margin <= v[:, None]) & (v[:, None] <= start + side + margin)
    return candidates, inside


def predict_tiled(
    predictor: Predictor,
    source: ChunkSource,
    options: PredictOptions,
    *,
    tile_size: float,
    work_dir: Path,
    labels_out: Any,
    probabilities_out: Any = None,
    chunk_points: int = 1 << 20,
    bounds: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int] | None = None,
) -> TiledResult:
    """Labels a scene tile by tile.

    Args:
        predictor: the network.
        source: the scene, read in chunks (twice).
        options: covering and batching, as for ``predict_scene``.
        tile_size: tile side in metres (rounded up to a multiple of the stride).
        work_dir: a folder for the tiles' temporary files (created, then removed).
        labels_out: (N,) integer array (e.g. a ``numpy.memmap``) receiving the labels.
        probabilities_out: optionally a (N, classes) float32 array for the probabilities.
        chunk_points: points read at once.
        bounds: :func:`scene_bounds` of the source when already known.

    Raises:
        CheckpointMismatch: the scene lacks colour the network needs.
    """
    predictor.check_input(source.name, has_colour=source.has_colour)
    options = options.for_predictor(predictor)
    lo, hi, count = bounds if bounds is not None else scene_bounds(source, chunk_points)
    if len(labels_out) != count:
        raise ValueError(f"labels_out holds {len(labels_out)} entries for {count} points of {source.name}")
    extent = hi - lo
    grid_maxima = extent[:2]
    # The untiled run normalises by the maxima of the float32 shifted points:
    # rounding is monotonic, so that is the rounded extent.
    feature_maxima = extent.astype(np.float32).astype(np.float64)
    side = tile_side(tile_size, options.stride)
    margin = options.frame()[1] + options.stride
    tiles_x, tiles_y = (int(math.floor(float(v) / side)) + 1 for v in grid_maxima)
    work_dir.mkdir(parents=True, exist_ok=True)
    try:
        seen = _write_tiles(source, lo, side, margin, (tiles_x, tiles_y), work_dir, chunk_points)
        k = predictor.num_classes
        predicted = np.zeros(k, np.int64)
        confusion = ConfusionMatrix(k) if source.has_labels else None
        blocks = passes = 0
        for key in sorted(seen):
            tx, ty = divmod(key, tiles_y)
            path = work_dir / f"tile_{key}.bin"
            records = np.fromfile(path, dtype=RECORD)
            core = (np.floor(records["xy"][:, 0] / side) == tx) & (np.floor(records["xy"][:, 1] / side) == ty)
            arrays = SceneArrays(
                xyz=records["xyz"], xy64=records["xy"],
                rgb=records["rgb"] if source.has_colour else None, labels=None, name=source.name,
            )  # fmt: skip
            sums, counts, b, q = accumulate_probabilities(
                predictor, arrays, options, feature_maxima=feature_maxima, grid_maxima=grid_maxima, core=core
            )
            blocks, passes = blocks + b, passes + q
            result = finish_prediction(sums[core], counts[core], predictor.class_names, b, q, keep=True)
            index = records["index"][core]
            labels_out[index] = result.labels
            if probabilities_out is not None:
                probabilities_out[index] = result.probabilities
            predicted += np.bincount(result.labels, minlength=k)[:k]
            if confusion is not None:
                truth = records["label"][core]
                known = (truth >= 0) & (truth < k)
                confusion.update(result.labels[known], truth[known])
            path.unlink()
        return TiledResult(count, len(seen), blocks, passes, predicted, confusion)
    finally:
        shutil.rmtree(work_dir, ignore_errors=True)


def _write_tiles(
    source: ChunkSource,
    lo: npt.NDArray[np.float64],
    side: float,
    margin: float,
    tiles: tuple[int, int],
    work_dir: Path,
    chunk_points: int,
) -> set[int]:
    """Appends every point to the file of each tile whose region holds it;
    returns the tiles written."""
    tiles_x, tiles_y = tiles
    seen: set[int] = set()
    start = 0
    for chunk in source.chunks(chunk_points):
        n = len(chunk.xyz)
        shifted = chunk.xyz - lo
        records = np.zeros(n, dtype=RECORD)
        records["index"] = np.arange(start, start + n)
        records["xyz"] = shifted.astype(np.float32)
        records["xy"] = shifted[:, :2]
        if chunk.rgb is not None:
            records["rgb"] = chunk.rgb
        records["label"] = NO_LABEL if chunk.labels is None else chunk.labels
        cx, ix = _tile_ranges(shifted[:, 0], side, margin, tiles_x)
        cy, iy = _tile_ranges(shifted[:, 1], side, margin, tiles_y)
        point, a, b = np.nonzero(ix[:, :, None] & iy[:, None, :])
        key = cx[point, a] * tiles_y + cy[point, b]
        order = np.argsort(key, kind="stable")
        point, key = point[order], key[order]
        keys, firsts = np.unique(key, return_index=True)
        for t, first, last in zip(keys.tolist(), firsts.tolist(), [*firsts[1:].tolist(), len(key)]):
            with open(work_dir / f"tile_{t}.bin", "ab") as f:
                records[point[first:last]].tofile(f)
            seen.add(t)
        start += n
    return seen
