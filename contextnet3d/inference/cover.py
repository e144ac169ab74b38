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

The work is the Rust core's (``rust/core/src/blocks/cover.rs``, through
``contextnet3d._native.cover_blocks``), whose membership rule is the training
grid's (``grid.rs``); tests/inference/cover_reference.py is an independent numpy
reading of the rule that it must equal exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from contextnet3d import _native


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
        ValueError: ``xy`` not (N, 2), non-finite or negative (naming the point).
    """
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    limits = np.asarray(maxima, dtype=np.float64).reshape(-1)[:2]
    flags = None if core is None else np.ascontiguousarray(core, dtype=bool).view(np.uint8)
    fields = _native.cover_blocks(
        xy, (float(limits[0]), float(limits[1])), block_size=options.block_size, stride=options.stride,
        num_point=options.num_point, seed=options.seed & 0xFFFFFFFFFFFFFFFF, core=flags,
    )  # fmt: skip
    grid = fields["grid"].reshape(-1, 2)
    return Cover(
        grid=grid,
        origins=grid.astype(np.float64) * options.stride,
        counts=fields["counts"],
        pass_block=fields["pass_block"],
        pass_points=fields["pass_points"],
        pass_weights=fields["pass_weights"],
    )
