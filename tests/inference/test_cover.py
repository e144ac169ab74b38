"""The covering of a scene by blocks, checked against a brute-force reading of
PointNet's grid rule (reference-semantics.md, "Blocks") and against the training
grid of the Rust core."""

from __future__ import annotations

import math

import numpy as np
import pytest

from contextnet3d.inference import CoverOptions, cover_scene
from contextnet3d.inference.features import pass_features
from contextnet3d.s3dis import Room, room_blocks

from .conftest import room_arrays


def brute_force_blocks(xy: np.ndarray, block: float, stride: float) -> dict[tuple[int, int], list[int]]:
    """Every non-empty block of PointNet's grid and its members, by testing every
    point against every block's closed square."""
    limit = xy.max(axis=0)
    counts = [max(1, math.ceil((float(v) - block) / stride) + 1) for v in limit]
    out = {}
    for i in range(counts[0]):
        x0 = i * stride
        in_x = (xy[:, 0] >= x0) & (xy[:, 0] <= x0 + block)
        for j in range(counts[1]):
            y0 = j * stride
            members = np.flatnonzero(in_x & (xy[:, 1] >= y0) & (xy[:, 1] <= y0 + block))
            if len(members):
                out[(i, j)] = members.tolist()
    return out


def test_blocks_and_members_are_pointnets_grid_and_every_pass_set_sees_the_whole_block() -> None:
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 4.3, (3000, 2)).round(2)  # centimetre grid: many points on block edges
    options = CoverOptions(block_size=1.0, stride=0.5, num_point=64, seed=9)
    cover = cover_scene(xy, xy.max(axis=0), options)
    expected = brute_force_blocks(xy, 1.0, 0.5)
    assert [tuple(g) for g in cover.grid] == sorted(expected)
    assert cover.counts.tolist() == [len(expected[tuple(g)]) for g in cover.grid]
    np.testing.assert_array_equal(cover.origins, cover.grid * 0.5)
    for b, g in enumerate(cover.grid):
        members = expected[tuple(g)]
        passes = cover.pass_points[cover.pass_block == b]
        n = len(members)
        assert len(passes) == math.ceil(n / 64)
        flat = passes.reshape(-1)
        # Without replacement: each member once, then the last pass filled up
        # by repeating members.
        assert sorted(set(flat.tolist())) == members
        first_round = flat[:n]
        assert sorted(first_round.tolist()) == members
    assert set(np.unique(cover.pass_points)) == set(range(len(xy)))


def test_a_block_smaller_than_a_pass_repeats_its_points_and_each_counts_once() -> None:
    xy = np.array([[0.1, 0.1], [0.2, 0.3], [0.4, 0.2]])
    cover = cover_scene(xy, xy.max(axis=0), CoverOptions(num_point=8))
    assert len(cover) == 1 and cover.num_passes == 1
    points, weights = cover.pass_points[0], cover.pass_weights[0]
    for p in range(3):
        # 8 slots over 3 points: multiplicities 3, 3, 2; the weights of a point sum to 1.
        assert weights[points == p].sum() == pytest.approx(1.0)
    assert sorted(np.bincount(points).tolist()) == [2, 3, 3]


def test_the_grid_is_sparse_on_a_scene_spanning_kilometres() -> None:
    # Two small clusters 3 km apart: a dense grid would have 36 million cells.
    rng = np.random.default_rng(1)
    xy = np.concatenate([rng.uniform(0, 2, (500, 2)), rng.uniform(2998, 3000, (500, 2))])
    cover = cover_scene(xy, xy.max(axis=0), CoverOptions(num_point=128))
    assert len(cover) <= 2 * 25
    assert set(np.unique(cover.pass_points)) == set(range(1000))


def test_a_blocks_passes_depend_on_its_members_not_on_the_rest_of_the_scene() -> None:
    rng = np.random.default_rng(2)
    xy = rng.uniform(0, 6, (4000, 2))
    maxima = xy.max(axis=0)
    options = CoverOptions(num_point=32, seed=5)
    whole = cover_scene(xy, maxima, options)
    # A tile: the points of x < 3 (in scene order), covered with the scene's maxima.
    keep = np.flatnonzero(xy[:, 0] < 3.0)
    part = cover_scene(xy[keep], maxima, options)
    for b, g in enumerate(part.grid):
        if g[0] * 0.5 + 1.0 >= 3.0:
            continue  # a block cut by the tile's edge
        w = int(np.flatnonzero((whole.grid == g).all(axis=1))[0])
        np.testing.assert_array_equal(keep[part.pass_points[part.pass_block == b]], whole.pass_points[whole.pass_block == w])


def test_a_different_seed_shuffles_differently() -> None:
    xy = np.random.default_rng(0).uniform(0, 1, (500, 2))
    a = cover_scene(xy, xy.max(axis=0), CoverOptions(num_point=64, seed=0)).pass_points
    b = cover_scene(xy, xy.max(axis=0), CoverOptions(num_point=64, seed=1)).pass_points
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("bad", [np.array([[0.0, -1.0]]), np.array([[np.nan, 0.0]]), np.zeros((3, 3))])
def test_bad_coordinates_are_refused_with_the_point(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="point 0|shape"):
        cover_scene(bad, [1.0, 1.0])


def test_options_are_checked() -> None:
    with pytest.raises(ValueError, match="stride"):
        CoverOptions(stride=1.5)
    with pytest.raises(ValueError, match="power of two"):
        CoverOptions(num_point=1000)


def test_the_grid_equals_the_training_grid_of_a_real_room(real_room: Room) -> None:
    blocks = room_blocks(real_room, stride=0.5, min_points=1, num_point=256)
    cover = cover_scene(real_room.xy64, real_room.xy64.max(axis=0), CoverOptions(num_point=256))
    np.testing.assert_array_equal(cover.origins, blocks.origins)
    np.testing.assert_array_equal(cover.counts, blocks.counts)


@pytest.mark.parametrize("features", ["pointnet", "centered"])
def test_pass_features_are_the_training_blocks_features_bit_for_bit(real_room: Room, features: str) -> None:
    blocks = room_blocks(real_room, stride=0.5, num_point=512, features=features, seed=3)
    arrays, _ = room_arrays(real_room)
    maxima = real_room.xyz.max(axis=0).astype(np.float64)
    got = pass_features(real_room.xyz, real_room.rgb, maxima, blocks.indices, blocks.origins, block_size=1.0, features=features)
    np.testing.assert_array_equal(got.view(np.uint32), blocks.features.view(np.uint32))
