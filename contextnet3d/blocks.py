"""How a scene is cut into blocks: the options every block function, the
preparation loop and the command lines share, defined once.

The Rust core has the same struct (``contextnet3d_core::blocks::BlockOptions``);
the extension converts one into the other in one place (``rust/py/src/options.rs``),
field by field, so a field added here and there reaches every kernel.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

from contextnet3d import _native

Sampling = Literal["no-replacement", "pointnet"]
Features = Literal["pointnet", "centered"]


@dataclass(frozen=True)
class BlockOptions:
    """The parameters of a block split; the defaults are PointNet's training ones.

    Checked when made, with the same ranges and words as ``contextnet3d-blocks
    split`` (a bad value is a ``ValueError`` naming the keyword).

    Attributes:
        block_size: side of a block's square in metres (z is unbounded).
        stride: step of the grid in metres (PointNet's released data used 0.5);
            random blocks do not use it.
        num_point: points per block, sampled by ``sampling``.
        min_points: blocks with fewer points before sampling are dropped
            (random blocks are drawn again instead).
        sampling: ``"no-replacement"`` draws distinct points, or all points plus
            evenly spread copies when a block has fewer than ``num_point``;
            ``"pointnet"`` is PointNet's rule (with replacement when the block has
            more points, all plus random duplicates when fewer).
        features: ``"pointnet"`` centres x, y on the minimum of the block's
            sampled points plus ``block_size / 2`` (PointNet's quirk);
            ``"centered"`` on the block's geometric centre.
        seed: every block draws from its own stream derived from ``seed`` and its
            grid cell, so results do not depend on the thread count.
    """

    block_size: float = 1.0
    stride: float = 1.0
    num_point: int = 4096
    min_points: int = 100
    sampling: Sampling = "no-replacement"
    features: Features = "pointnet"
    seed: int = 0

    def __post_init__(self) -> None:
        _native.check_block_options(self)

    def replace(self, **changes: Any) -> BlockOptions:
        """A copy with ``changes`` (field names; an unknown one is a TypeError)."""
        return dataclasses.replace(self, **changes) if changes else self


def block_options(options: BlockOptions | None, changes: dict[str, Any]) -> BlockOptions:
    """``options`` (default :class:`BlockOptions`) with the keyword ``changes``
    a caller passed, so the old keyword calls (``room_blocks(room, stride=0.5)``)
    keep working without each signature repeating the fields.

    Args:
        options: the options given, or None.
        changes: keyword arguments naming fields of :class:`BlockOptions`.

    Raises:
        TypeError: a keyword that is no field of :class:`BlockOptions`.
        ValueError: a value out of range.
    """
    unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(BlockOptions)})
    if unknown:
        names = ", ".join(f.name for f in dataclasses.fields(BlockOptions))
        raise TypeError(f"unexpected keyword arguments {unknown}; the block options are {names}")
    return (options or BlockOptions()).replace(**changes)
