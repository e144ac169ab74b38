"""The covering of a scene by overlapping blocks, for inference: every point in at
least one block, every block cut into passes of ``num_point`` points that together
see each of its points.

Blocks are PointNet's grid (``contextnet3d.s3dis.room_blocks``): ``block_size``
squares with origins ``(i * stride, j * stride)``, ``ceil((max - block_size) /
stride) + 1`` of them per axis (at least one), membership the closed square
``x0 <= x <= x0 + block_size`` decided on the float64 shifted coordinates, z
unbounded. Only occupied blocks exist (the grid is never allocated densely), and
every block with a point is kept: inference must label every point, so there is
no ``min_points``.

A block of ``n`` points is shuffled and cut into ``ceil(n / num_point)`` passes
without replacement; the last pass is filled up by repeating the block's shuffled
points from the start (a block with fewer than ``num_point`` points repeats them
cyclically). The shuffle of a block is a pure function of ``seed``, the block's
grid position and its members in scene order, so a tile of the scene holding
every point of a block gives that block the very same passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

#: Points whose memberships are computed at once (bounds the temporary arrays).
_CHUNK = 1 << 20
_MASK64 = np.uint64(0xFFFFFFFFFFFFFFFF)


@dataclass(frozen=True)
class CoverOptions:
    """How a scene is covered.

    Attributes:
        block_size: side of a block in metres (1.0, as training).
        stride: distance between block origins (0.5: each point is seen by about
            four blocks); at most ``block_size`` so the blocks leave no gap.
        num_point: points per pass, the network's input size.
        seed: seeds every block's shuffle (with its grid position).
    """

    block_size: float = 1.0
    stride: float = 0.5
    num_point: int = 4096
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.block_size) and self.block_size > 0):
            raise ValueError(f"block_size must be a positive number of metres, got {self.block_size}")
        if not (math.isfinite(self.stride) and 0 < self.stride <= self.block_size):
            raise ValueError(
                f"stride must be in (0, block_size = {self.block_size}] so that the blocks cover every "
                f"point, got {self.stride}"
            )
        n = self.num_point
        if n < 2 or n & (n - 1):
            raise ValueError(f"num_point must be a power of two >= 2 (a balanced k-d tree), got {n}")


@dataclass(frozen=True)
class Cover:
    """The blocks and passes of a scene (or of a tile of it).

    Attributes:
        grid: int64 (B, 2), each block's grid position (i, j), in increasing
            ``(i, j)`` order.
        origins: float64 (B, 2), ``grid * stride``.
        counts: int64 (B,), points in each block.
        pass_block: int64 (P,), the block of each pass (non-decreasing).
        pass_points: int64 (P, num_point), the points of each pass (indices into
            the scene's points), in shuffled order.
        pass_weights: float32 (P, num_point), ``1 / multiplicity`` of the slot's
            point within its pass: a point repeated to fill a pass counts once.
    """

    grid: npt.NDArray[np.int64]
    origins: npt.NDArray[np.float64]
    counts: npt.NDArray[np.int64]
    pass_block: npt.NDArray[np.int64]
    pass_points: npt.NDArray[np.int64]
    pass_weights: npt.NDArray[np.float32]

    def __len__(self) -> int:
        return int(self.grid.shape[0])

    @property
    def num_passes(self) -> int:
        return int(self.pass_block.shape[0])


def grid_shape(maxima: npt.ArrayLike, block_size: float, stride: float) -> tuple[int, int]:
    """Blocks per axis of PointNet's grid over a scene with these (x, y) maxima."""
    limits = np.asarray(maxima, dtype=np.float64)[:2]
    return tuple(max(1, math.ceil((float(v) - block_size) / stride) + 1) for v in limits)  # type: ignore[return-value]


def _axis_memberships(
    v: npt.NDArray[np.float64], count: int, block_size: float, stride: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """Candidate block numbers (n, K) along one axis and whether each holds the point."""
    span = int(math.floor(block_size / stride)) + 3
    first = np.floor((v - block_size) / stride).astype(np.int64) - 1
    candidates = first[:, None] + np.arange(span, dtype=np.int64)[None, :]
    origin = candidates.astype(np.float64) * stride
    inside = (candidates >= 0) & (candidates < count) & (origin <= v[:, None]) & (v[:, None] <= origin + block_size)
    return candidates, inside


def _splitmix64(x: npt.NDArray[np.uint64]) -> npt.NDArray[np.uint64]:
    """SplitMix64's finaliser (wrapping uint64 arithmetic): a well-mixed hash."""
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def shuffle_keys(seed: int, grid: npt.NDArray[np.int64], rank: npt.NDArray[np.int64]) -> npt.NDArray[np.uint64]:
    """Random sort keys of the members of blocks: the ``rank``-th member (in scene
    order) of the block at ``grid`` (rows (i, j)) gets a key from seed, i, j, rank
    alone. Sorting a block's members by key shuffles them."""
    with np.errstate(over="ignore"):
        h = _splitmix64(np.full(rank.shape, np.uint64(seed & 0xFFFFFFFFFFFFFFFF), dtype=np.uint64))
        for column in (grid[:, 0], grid[:, 1], rank):
            h = _splitmix64(h ^ column.astype(np.uint64))
    return h & _MASK64


def cover_scene(
    xy: npt.ArrayLike,
    maxima: npt.ArrayLike,
    options: CoverOptions = CoverOptions(),
    *,
    core: npt.NDArray[np.bool_] | None = None,
) -> Cover:
    """The blocks and passes covering the points ``xy``.

    Args:
        xy: float64 (N, 2), the points' x, y shifted to the scene's minimum corner
            (``Room.xy64``, ``Scene.xy64``).
        maxima: the whole scene's (x, y) maxima in the same frame: they fix the
            grid's extent, so a tile of the scene passes the scene's maxima.
        options: block size, stride, points per pass, seed.
        core: optionally bool (N,): only the blocks holding at least one of
            these points are covered (a tile, whose other points are its halo,
            runs the blocks of its core points).

    Raises:
        ValueError: ``xy`` not (N, 2), non-finite or negative.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy must be (N, 2) float64 shifted coordinates, got shape {xy.shape}")
    if xy.size and not np.isfinite(xy).all():
        bad = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
        raise ValueError(f"xy holds a non-finite value at point {bad}; drop or repair such points first")
    if xy.size and (xy < 0).any():
        bad = int(np.flatnonzero((xy < 0).any(axis=1))[0])
        raise ValueError(
            f"xy holds a negative coordinate at point {bad}: shift the scene to its minimum corner first"
        )
    size, stride = options.block_size, options.stride
    nx, ny = grid_shape(maxima, size, stride)
    members, keys = [], []
    for start in range(0, len(xy), _CHUNK):
        part = xy[start : start + _CHUNK]
        cx, ix = _axis_memberships(part[:, 0], nx, size, stride)
        cy, iy = _axis_memberships(part[:, 1], ny, size, stride)
        inside = ix[:, :, None] & iy[:, None, :]
        # A point no closed square holds (floating-point gaps at the seams when
        # stride == block_size is not a binary fraction) joins the block whose
        # half-open cell holds it, so every point is covered.
        lost = np.flatnonzero(~inside.any(axis=(1, 2)))
        point, a, b = np.nonzero(inside)
        gx, gy = cx[point, a], cy[point, b]
        if len(lost):
            fx = np.minimum(np.floor(part[lost, 0] / stride).astype(np.int64), nx - 1)
            fy = np.minimum(np.floor(part[lost, 1] / stride).astype(np.int64), ny - 1)
            point, gx, gy = np.concatenate([point, lost]), np.concatenate([gx, fx]), np.concatenate([gy, fy])
        members.append(point.astype(np.int64) + start)
        keys.append(gx * ny + gy)
    member = np.concatenate(members) if members else np.zeros(0, np.int64)
    key = np.concatenate(keys) if keys else np.zeros(0, np.int64)
    if core is not None:
        keep = np.isin(key, np.unique(key[np.asarray(core, dtype=bool)[member]]))
        member, key = member[keep], key[keep]
    # Block by block, members in scene order (a stable sort of point-major input).
    order = np.lexsort((member, key))
    member, key = member[order], key[order]
    block_keys, starts, counts = np.unique(key, return_index=True, return_counts=True)
    grid = np.stack([block_keys // ny, block_keys % ny], axis=1).astype(np.int64)
    block_of = np.repeat(np.arange(len(block_keys)), counts)
    rank = np.arange(len(member), dtype=np.int64) - starts[block_of]
    shuffled = member[np.lexsort((shuffle_keys(options.seed, grid[block_of], rank), block_of))]

    n = options.num_point
    passes = -(-counts // n)
    pass_block = np.repeat(np.arange(len(counts), dtype=np.int64), passes)
    first_pass = np.concatenate([[0], np.cumsum(passes)[:-1]]).astype(np.int64)
    k = np.arange(len(pass_block), dtype=np.int64) - first_pass[pass_block]
    size_of = counts[pass_block]
    slot = np.arange(n, dtype=np.int64)[None, :]
    position = (k[:, None] * n + slot) % size_of[:, None]
    pass_points = shuffled[starts[pass_block][:, None] + position]
    # Only a block smaller than a pass repeats a point within one pass: slot t
    # holds member t mod m, which appears n // m times, once more if t mod m < n mod m.
    small = size_of < n
    weights = np.ones((len(pass_block), n), dtype=np.float32)
    if small.any():
        m = size_of[small][:, None]
        multiplicity = n // m + (position[small] < n % m)
        weights[small] = (1.0 / multiplicity).astype(np.float32)
    return Cover(
        grid=grid,
        origins=grid.astype(np.float64) * stride,
        counts=counts.astype(np.int64),
        pass_block=pass_block,
        pass_points=pass_points.astype(np.int64),
        pass_weights=weights,
    )
