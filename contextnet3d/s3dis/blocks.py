"""Cutting rooms into fixed-size training blocks: PointNet's grid
(``room2blocks``), or blocks at random places for training."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from contextnet3d import _native
from contextnet3d.blocks import BlockOptions, Features, Sampling, block_options
from contextnet3d.s3dis.room import Room

__all__ = ["BlockOptions", "Blocks", "Features", "RandomBlockSampler", "Sampling", "random_blocks", "room_blocks"]


@dataclass(frozen=True, eq=False)
class Blocks:
    """The blocks of one room.

    Attributes:
        features: float32 (B, num_point, 9): ``cx, cy, z, r, g, b, x/max_x,
            y/max_y, z/max_z`` (colour in [0, 1], maxima of the room).
        labels: uint8 (B, num_point).
        indices: int64 (B, num_point), rows of the room's points, so every
            block point maps back to its original point.
        origins: float64 (B, 2), the block's (x0, y0) in the room's frame.
        counts: int64 (B,), points inside the block before sampling.
    """

    features: npt.NDArray[np.float32]
    labels: npt.NDArray[np.uint8]
    indices: npt.NDArray[np.int64]
    origins: npt.NDArray[np.float64]
    counts: npt.NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.origins.shape[0])


def room_blocks(room: Room, options: BlockOptions | None = None, **changes: Any) -> Blocks:
    """Cuts a room into ``block_size`` squares on a ``stride`` grid (z unbounded).

    The grid is PointNet's: ``ceil((max - block_size) / stride) + 1`` blocks per
    axis (at least one), origins ``(i * stride, j * stride)`` in x-major order;
    a point belongs to every block whose closed square contains it; blocks
    with fewer than ``min_points`` points are dropped. The split is one pass of
    bucketing by grid cell in the Rust core; its cost follows the occupied
    cells, not the bounding box.

    Membership and the grid's extent are decided on ``room.xy64`` (the float64
    shifted coordinates, as PointNet decides them) where the room has them,
    as a room from :func:`load_room` does; the features are float32 either
    way. A grid too large to count (an absurd extent, e.g. one point at
    ``1e38`` m) is a :class:`contextnet3d.DataFormatError` naming that point's
    file and line.

    Args:
        room: the room (or any scene) shifted to its minimum corner.
        options: the block parameters (default :class:`BlockOptions`()).
        **changes: fields of :class:`BlockOptions` to change, e.g.
            ``stride=0.5`` (the keywords of earlier versions).
    """
    arrays = _native.room_blocks(
        room.xyz,
        room.rgb,
        room.label,
        block_options(options, changes),
        xy64=room.xy64,
        sources=list(room.sources),
    )
    return Blocks(*arrays)


def random_blocks(
    room: Room, count: int, options: BlockOptions | None = None, *, attempts: int = 16, **changes: Any
) -> Blocks:
    """Draws ``count`` blocks at random places, for training: a different set
    of crops each epoch (pass the epoch in ``seed``) instead of the same grid.

    Each block is centred on a room point drawn uniformly, so blocks fall where
    the points are (dense parts more often); its members are the grid's
    closed square ``x0 <= x <= x0 + block_size`` (and in y, z unbounded), in
    increasing point order. A draw with fewer than ``min_points`` points is
    drawn again, up to ``attempts`` times, after which the fullest draw is
    kept (``counts`` tells). Sampling and the 9 channels are those of
    :func:`room_blocks`; with ``features="centered"`` the drawn point is the
    centre of the frame. Block ``k`` draws from its own stream of ``seed``, so
    results do not depend on the thread count.

    Args:
        room: the room (or any scene) shifted to its minimum corner.
        count: blocks to draw.
        options: the block parameters (``stride`` is not used).
        attempts: draws per block before the fullest is kept.
        **changes: fields of :class:`BlockOptions` to change, e.g. ``seed=epoch``.
    """
    arrays = _native.random_blocks(
        room.xyz, room.rgb, room.label, block_options(options, changes), count=count, attempts=attempts
    )
    return Blocks(*arrays)


class RandomBlockSampler:
    """A room indexed once for drawing random blocks again and again.

    ``sampler.draw(count, seed)`` gives exactly ``random_blocks(room, count,
    seed=seed, ...)`` with the same options, but the cell index and the
    sampling records are built once, in the constructor, instead of on every
    call: for a training loop that draws a fresh set each epoch. The sampler
    holds copies of the room's arrays (28 bytes a point), not the room. It
    cannot be pickled: build it where it is used (inside a DataLoader worker,
    e.g. in the dataset's first ``__getitem__`` or a ``worker_init_fn``).

    Args:
        room: the room (xyz shifted to the origin).
        options: the block parameters (``stride`` and ``seed`` are not used:
            each draw gives its seed).
        attempts: as for :func:`random_blocks`.
        **changes: fields of :class:`BlockOptions` to change.

    Raises:
        ValueError: bad options or arrays.
    """

    def __init__(self, room: Room, options: BlockOptions | None = None, *, attempts: int = 16, **changes: Any) -> None:
        self._sampler = _native.RandomBlockSampler(
            room.xyz, room.rgb, room.label, block_options(options, changes), attempts=attempts
        )

    def draw(self, count: int, seed: int) -> Blocks:
        """Draws ``count`` blocks from ``seed`` (block ``k`` from its own stream).

        Args:
            count: blocks to draw.
            seed: e.g. the epoch; the same seed gives the same blocks.
        """
        return Blocks(*self._sampler.draw(count, seed))

    def __len__(self) -> int:
        """The number of points of the room."""
        return len(self._sampler)

    def __reduce__(self) -> str | tuple[object, ...]:
        raise TypeError(
            "a RandomBlockSampler cannot be pickled; build it inside the process that draws "
            "(for a DataLoader, in the worker: e.g. lazily in the dataset's __getitem__)"
        )
