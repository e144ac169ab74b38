"""The covering of a scene by blocks, checked against a brute-force reading of
PointNet's grid rule (reference-semantics.md, "Blocks") and against the training
grid of the Rust core."""

from __future__ import annotations

import math

import numpy as np
import pytest

from contextnet3d.inference import CoverOptions, cover_scene
from contextnet3d.inference.features import network_input, pass_batch, pass_features
from contextnet3d.s3dis import Room, room_blocks

from .conftest import room_arrays
from .cover_reference import reference_cover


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


@pytest.mark.parametrize("block, stride", [(1.0, 0.5), (0.3, 0.1), (1.0, 0.3)])
def test_blocks_and_members_are_pointnets_grid_and_every_pass_set_sees_the_whole_block(block: float, stride: float) -> None:
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 4.3, (3000, 2)).round(2)  # centimetre grid: many points on block edges
    options = CoverOptions(block_size=block, stride=stride, num_point=64, seed=9)
    cover = cover_scene(xy, xy.max(axis=0), options)
    expected = brute_force_blocks(xy, block, stride)
    assert [tuple(g) for g in cover.grid] == sorted(expected)
    assert cover.counts.tolist() == [len(expected[tuple(g)]) for g in cover.grid]
    np.testing.assert_array_equal(cover.origins, cover.grid * stride)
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


@pytest.mark.parametrize(
    "block, stride, num_point", [(1.0, 0.5, 64), (1.0, 1.0, 32), (0.3, 0.1, 8), (1.0, 0.3, 128)]
)
def test_the_rust_covering_equals_the_numpy_reference_exactly(block: float, stride: float, num_point: int) -> None:
    rng = np.random.default_rng(11)
    # Centimetre coordinates (many on block edges) and a few past the grid's extent
    # (no closed square holds them: the half-open fallback).
    xy = rng.uniform(0, 5.0, (6000, 2)).round(2)
    maxima = np.array([4.9, 5.0])
    options = CoverOptions(block_size=block, stride=stride, num_point=num_point, seed=7)
    core = xy[:, 0] < 2.0
    for flags in (None, core):
        got, expected = cover_scene(xy, maxima, options, core=flags), reference_cover(xy, maxima, options, core=flags)
        for field in ("grid", "origins", "counts", "pass_block", "pass_points", "pass_weights"):
            np.testing.assert_array_equal(getattr(got, field), getattr(expected, field), err_msg=field)
            assert getattr(got, field).dtype == getattr(expected, field).dtype, field


def test_the_rust_covering_equals_the_numpy_reference_on_a_real_room(real_room: Room) -> None:
    options = CoverOptions(num_point=512, seed=3)
    got = cover_scene(real_room.xy64, real_room.xy64.max(axis=0), options)
    expected = reference_cover(real_room.xy64, real_room.xy64.max(axis=0), options)
    np.testing.assert_array_equal(got.pass_points, expected.pass_points)
    np.testing.assert_array_equal(got.pass_weights, expected.pass_weights)
    np.testing.assert_array_equal(got.grid, expected.grid)


@pytest.mark.parametrize("channels", ["xyz", "xyzrgb", "pointnet9"])
@pytest.mark.parametrize("features", ["pointnet", "centered"])
def test_the_native_pass_batch_is_the_numpy_features_in_kd_order(real_room: Room, channels: str, features: str) -> None:
    arrays, _ = room_arrays(real_room)
    cover = cover_scene(arrays.xy64, arrays.xy64.max(axis=0), CoverOptions(num_point=256, seed=4))
    take = np.arange(0, cover.num_passes, 7)
    maxima = arrays.xyz.max(axis=0).astype(np.float64)
    origins = cover.origins[cover.pass_block[take]]
    points, weights = cover.pass_points[take], cover.pass_weights[take]
    rgb = None if channels == "xyz" else arrays.rgb
    got, index, weight = pass_batch(arrays.xyz, rgb, maxima, points, weights, origins, block_size=1.0, channels=channels, features=features)
    expected, order = network_input(pass_features(arrays.xyz, rgb, maxima, points, origins, block_size=1.0, features=features), channels)
    np.testing.assert_array_equal(got.view(np.uint32), expected.view(np.uint32))
    np.testing.assert_array_equal(index, np.take_along_axis(points, order, axis=1))
    np.testing.assert_array_equal(weight, np.take_along_axis(weights, order, axis=1))


def test_accumulate_adds_every_slot_in_order_in_float64() -> None:
    from contextnet3d import _native

    rng = np.random.default_rng(3)
    index = rng.integers(0, 50, 4000)
    probabilities = rng.random((4000, 5), dtype=np.float32)
    weight = rng.choice(np.array([1.0, 0.5, 1 / 3], np.float32), 4000)
    sums, counts = np.zeros((50, 5)), np.zeros(50)
    _native.accumulate_passes(sums, counts, index, probabilities, weight)
    expected_sums, expected_counts = np.zeros((50, 5)), np.zeros(50)
    # np.add.at adds the rows in index order, one after the other: the same sums bit for bit.
    np.add.at(expected_sums, index, probabilities.astype(np.float64) * weight.astype(np.float64)[:, None])
    np.add.at(expected_counts, index, weight.astype(np.float64))
    np.testing.assert_array_equal(sums, expected_sums)
    np.testing.assert_array_equal(counts, expected_counts)
    with pytest.raises(ValueError, match="names point 50"):
        _native.accumulate_passes(sums, counts, np.array([50]), probabilities[:1], weight[:1])
