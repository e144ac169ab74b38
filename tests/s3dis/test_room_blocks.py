"""room_blocks against a numpy reference of PointNet's room2blocks written
from the reference doc: same block origins and counts, indices drawn from the
right block, features equal given the indices.

Membership is decided on the coordinates the room gives the grid: a room from
load_room carries PointNet's float64 shifted x, y (``Room.xy64``), so the
real-room tests compare against a float64 reference read from the raw files;
the synthetic rooms here are built from float32 arrays (``xy64=None``), so
their reference is the float32 values widened, as the split then uses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contextnet3d.s3dis import Room, load_room, room_blocks

from .conftest import reference_features, reference_load_room, synthetic_room


def reference_grid(xyz: np.ndarray, block_size: float, stride: float, min_points: int) -> list[tuple[float, float, np.ndarray]]:
    """PointNet's grid and membership: (x0, y0, member indices) per kept block,
    decided on ``xyz`` in float64 (float32 values are widened exactly)."""
    points = xyz.astype(np.float64)
    limit = points.max(axis=0)
    nx = max(1, int(np.ceil((limit[0] - block_size) / stride)) + 1)
    ny = max(1, int(np.ceil((limit[1] - block_size) / stride)) + 1)
    blocks = []
    for i in range(nx):
        for j in range(ny):
            x0, y0 = i * stride, j * stride
            inside = (
                (points[:, 0] >= x0) & (points[:, 0] <= x0 + block_size)
                & (points[:, 1] >= y0) & (points[:, 1] <= y0 + block_size)
            )  # fmt: skip
            if inside.sum() < min_points:
                continue
            blocks.append((x0, y0, np.flatnonzero(inside)))
    return blocks


@pytest.mark.parametrize(("block_size", "stride"), [(1.0, 1.0), (1.0, 0.5)])
def test_real_rooms_match_the_reference_grid_counts_and_features(real_room_dir: Path, block_size: float, stride: float) -> None:
    room = load_room(real_room_dir)
    blocks = room_blocks(room, block_size=block_size, stride=stride, sampling="pointnet", features="pointnet", seed=3)
    want = reference_grid(reference_load_room(real_room_dir)["xyz64"], block_size, stride, 100)
    assert len(blocks) == len(want) > 0
    np.testing.assert_array_equal(blocks.origins, [[x0, y0] for x0, y0, _ in want])
    np.testing.assert_array_equal(blocks.counts, [len(m) for _, _, m in want])
    assert blocks.features.shape == (len(want), 4096, 9) and blocks.features.dtype == np.float32
    for b, (_, _, members) in enumerate(want):
        idx = blocks.indices[b]
        assert np.isin(idx, members).all(), f"block {b} holds points from outside it"
        if len(members) < 4096:  # PointNet keeps every point, in order, then duplicates
            np.testing.assert_array_equal(idx[: len(members)], members)
        np.testing.assert_array_equal(blocks.labels[b], room.label[idx])
        np.testing.assert_array_equal(blocks.features[b], reference_features(room, idx, blocks.origins[b], block_size, False))


def test_centered_features_use_the_block_centre(real_room_dir: Path) -> None:
    room = load_room(real_room_dir)
    blocks = room_blocks(room, features="centered", stride=0.5)
    for b in range(len(blocks)):
        want = reference_features(room, blocks.indices[b], blocks.origins[b], 1.0, True)
        np.testing.assert_array_equal(blocks.features[b], want)
    assert np.abs(blocks.features[:, :, :2]).max() <= 0.5


def test_no_replacement_sampling_draws_distinct_points_or_all_of_them(real_room_dir: Path) -> None:
    room = load_room(real_room_dir)
    blocks = room_blocks(room, num_point=2048, stride=0.5)
    want = reference_grid(reference_load_room(real_room_dir)["xyz64"], 1.0, 0.5, 100)
    for b, (_, _, members) in enumerate(want):
        distinct = np.unique(blocks.indices[b])
        if len(members) >= 2048:
            assert len(distinct) == 2048
        else:
            np.testing.assert_array_equal(distinct, members)


def test_a_room_without_float64_coordinates_is_split_on_its_float32_ones(real_room_dir: Path) -> None:
    # The float32 rule differs from PointNet's at block edges (a point at
    # 5.0000000001 m is 5.0 in float32 and lands in both blocks): it is what a
    # room made from float32 arrays gets, and it is not PointNet's.
    loaded = load_room(real_room_dir)
    room = Room(area=loaded.area, name=loaded.name, xyz=loaded.xyz, offset=loaded.offset, rgb=loaded.rgb, label=loaded.label)
    assert room.xy64 is None
    for stride in (1.0, 0.5):
        blocks = room_blocks(room, stride=stride, num_point=64)
        want = reference_grid(room.xyz, 1.0, stride, 100)
        np.testing.assert_array_equal(blocks.counts, [len(m) for _, _, m in want])
    # Both rules keep every point of the room in some block.
    exact = room_blocks(loaded, stride=1.0, num_point=64, min_points=1)
    assert exact.counts.sum() >= len(loaded)


@pytest.mark.parametrize(("block_size", "stride"), [(1.0, 0.5), (1.5, 0.7), (0.5, 1.0)])
def test_points_on_block_boundaries_belong_to_both_blocks(block_size: float, stride: float) -> None:
    room = synthetic_room(20_000, 1)
    blocks = room_blocks(room, block_size=block_size, stride=stride, num_point=64, min_points=1)
    want = reference_grid(room.xyz, block_size, stride, 1)
    np.testing.assert_array_equal(blocks.origins, [[x0, y0] for x0, y0, _ in want])
    np.testing.assert_array_equal(blocks.counts, [len(m) for _, _, m in want])


def test_blocks_below_min_points_are_dropped() -> None:
    room = synthetic_room(3_000, 2)
    counts = room_blocks(room, min_points=1).counts
    kept = room_blocks(room, min_points=int(np.median(counts)) + 1).counts
    assert 0 < len(kept) < len(counts) and kept.min() > np.median(counts)


def test_same_seed_same_blocks_other_seed_other_sample() -> None:
    room = synthetic_room(50_000, 3)
    a, b = room_blocks(room, seed=5), room_blocks(room, seed=5)
    np.testing.assert_array_equal(a.indices, b.indices)
    assert not np.array_equal(a.indices, room_blocks(room, seed=6).indices)


def test_bad_arguments_are_refused() -> None:
    room = synthetic_room(1_000, 4)
    with pytest.raises(ValueError, match="stride"):
        room_blocks(room, stride=0)
    with pytest.raises(ValueError, match="sampling"):
        room_blocks(room, sampling="random")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="features"):
        room_blocks(room, features="raw")  # type: ignore[arg-type]
    broken = Room(area="A", name="r", xyz=room.xyz, offset=room.offset, rgb=room.rgb[:10], label=room.label)
    with pytest.raises(ValueError, match=r"rgb must have shape \(1000, 3\)"):
        room_blocks(broken)
    xyz = room.xyz.copy()
    xyz[700, 1] = np.nan
    holed = Room(area="A", name="r", xyz=xyz, offset=room.offset, rgb=room.rgb, label=room.label)
    with pytest.raises(ValueError, match=r"non-finite value \(NaN\) at index \[700, 1\]; drop or repair"):
        room_blocks(holed)


@pytest.mark.parametrize("cut", ["grid", "random"])
def test_unshifted_coordinates_are_refused_not_cut_into_nothing(cut: str) -> None:
    # The grid starts at the origin: a room not shifted to its minimum corner
    # would lose every point below 0 (it gave 0 blocks, silently).
    from contextnet3d.s3dis import random_blocks

    room = synthetic_room(2000, seed=4)
    shifted = Room(area=room.area, name=room.name, xyz=room.xyz - np.float32(5.0), offset=room.offset,
                   rgb=room.rgb, label=room.label)  # fmt: skip
    with pytest.raises(ValueError, match="negative coordinate .* shifted to its minimum corner"):
        if cut == "grid":
            room_blocks(shifted)
        else:
            random_blocks(shifted, 4)
