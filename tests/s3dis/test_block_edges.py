"""Block edges as PointNet decides them (issue 14): on every real room of
../shared/data, each block's member set from room_blocks equals the member set
of PointNet's rule run in float64 on the raw files (reference-semantics.md:
shift to the minimum corner in float64, ``limit = max``, ``ceil((limit -
block) / stride) + 1`` blocks per axis, closed squares ``x0 <= x <= x0 +
block`` in x and y). The reference reads the files with numpy, not with the
code under test."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from contextnet3d.s3dis import load_room, room_blocks

from .conftest import all_real_room_dirs, reference_load_room

ROOMS = all_real_room_dirs()


@lru_cache(maxsize=None)
def reference_xy64(room_dir: Path) -> np.ndarray:
    return reference_load_room(room_dir)["xyz64"][:, :2]


def pointnet_member_sets(xy: np.ndarray, block_size: float, stride: float) -> list[tuple[float, float, np.ndarray]]:
    """(x0, y0, members) of every non-empty block, x outer, y inner, in float64."""
    limit = xy.max(axis=0)
    # The reference's count, as written (every real room is wider than a block).
    nx = int(np.ceil((limit[0] - block_size) / stride)) + 1
    ny = int(np.ceil((limit[1] - block_size) / stride)) + 1
    out = []
    for i in range(nx):
        x0 = i * stride
        in_x = (xy[:, 0] >= x0) & (xy[:, 0] <= x0 + block_size)
        for j in range(ny):
            y0 = j * stride
            members = np.flatnonzero(in_x & (xy[:, 1] >= y0) & (xy[:, 1] <= y0 + block_size))
            if len(members):
                out.append((x0, y0, members))
    return out


@pytest.mark.skipif(not ROOMS, reason="sample S3DIS rooms not found under ../shared/data/s3dis (beside the repository)")
@pytest.mark.parametrize("room_dir", ROOMS, ids=lambda p: f"{p.parent.name}/{p.name}")
@pytest.mark.parametrize("stride", [1.0, 0.5])
def test_every_block_holds_pointnets_float64_member_set(room_dir: Path, stride: float) -> None:
    room = load_room(room_dir)
    xy = reference_xy64(room_dir)
    # The parser's float64 values are numpy's (both correctly rounded).
    np.testing.assert_array_equal(room.xy64, xy)
    want = pointnet_member_sets(xy, 1.0, stride)
    largest = max(len(m) for _, _, m in want)
    # Without replacement and num_point >= every count, a block's indices
    # are all its members (then evenly spread copies): its member set.
    blocks = room_blocks(room, stride=stride, num_point=largest, min_points=1)
    assert len(blocks) == len(want)
    np.testing.assert_array_equal(blocks.origins, [[x0, y0] for x0, y0, _ in want])
    for b, (x0, y0, members) in enumerate(want):
        assert blocks.counts[b] == len(members), f"block at ({x0}, {y0})"
        np.testing.assert_array_equal(np.unique(blocks.indices[b]), members, err_msg=f"block at ({x0}, {y0})")
