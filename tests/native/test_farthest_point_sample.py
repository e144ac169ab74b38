"""farthest_point_sample against a plain numpy implementation of the greedy rule."""

from __future__ import annotations

import numpy as np
import pytest

import contextnet3d as c3


def reference_fps(points: np.ndarray, n: int, start: int) -> np.ndarray:
    """The rule: begin with start; then, n - 1 times, pick the point not yet
    picked whose squared distance (float32) to its nearest picked point is
    largest, the lowest such index on ties."""
    points = points.astype(np.float32)
    picked = [start]
    nearest = np.full(len(points), np.inf, dtype=np.float32)
    for _ in range(n - 1):
        d = points - points[picked[-1]]
        nearest = np.minimum(nearest, d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
        candidates = np.setdiff1d(np.arange(len(points)), picked)
        best = nearest[candidates].max()
        picked.append(int(candidates[nearest[candidates] == best][0]))
    return np.array(picked, dtype=np.int64)


def test_matches_the_greedy_reference_on_a_random_cloud():
    points = np.random.default_rng(0).normal(size=(2000, 3)).astype(np.float32)
    np.testing.assert_array_equal(c3.farthest_point_sample(points, 64, start=5), reference_fps(points, 64, 5))


def test_ties_go_to_the_lowest_index():
    # The corners of a cube seen from its centre are all equally far.
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)
    points = np.vstack([[0, 0, 0], corners]).astype(np.float32)
    assert c3.farthest_point_sample(points, 2).tolist() == [0, 1]
    np.testing.assert_array_equal(c3.farthest_point_sample(points, 9), reference_fps(points, 9, 0))


def test_identical_points_give_distinct_indices_lowest_unused_first():
    points = np.full((8, 3), 0.5, np.float32)
    assert c3.farthest_point_sample(points, 4).tolist() == [0, 1, 2, 3]
    assert c3.farthest_point_sample(points, 8, start=5).tolist() == [5, 0, 1, 2, 3, 4, 6, 7]


@pytest.mark.parametrize(
    "make",
    [
        # Two places, four copies each: after one pick per place every distance is 0.
        lambda rng: np.array([[0, 0, 0], [1, 0, 0]] * 4, np.float32),
        # A few distinct points, each repeated many times, in random order.
        lambda rng: rng.random((5, 3), dtype=np.float32)[rng.integers(0, 5, size=64)],
        # A millimetre grid with repeats and equal distances everywhere.
        lambda rng: (rng.integers(0, 3, size=(100, 3)) * 0.001).astype(np.float32),
    ],
    ids=["two-places", "five-points-repeated", "coarse-grid"],
)
def test_ties_and_repeats_match_the_reference_up_to_the_whole_cloud(make):
    rng = np.random.default_rng(11)
    points = make(rng)
    for start in (0, len(points) - 1):
        picked = c3.farthest_point_sample(points, len(points), start=start)
        np.testing.assert_array_equal(picked, reference_fps(points, len(points), start))
        assert len(set(picked.tolist())) == len(points)
    batch = c3.farthest_point_sample(np.stack([points, points[::-1]]), 7, start=1)
    np.testing.assert_array_equal(batch[1], reference_fps(points[::-1], 7, 1))


def test_batches_are_sampled_cloud_by_cloud():
    points = np.random.default_rng(1).random((4, 500, 3), dtype=np.float32)
    batch = c3.farthest_point_sample(points, 32)
    assert batch.shape == (4, 32)
    for cloud, picked in zip(points, batch):
        np.testing.assert_array_equal(picked, reference_fps(cloud, 32, 0))


@pytest.mark.parametrize(
    ("n", "start", "message"),
    [(11, 0, r"cannot pick 11 distinct points from a cloud of 10"), (3, 10, r"start = 10 is not a point index")],
)
def test_impossible_requests_are_refused(n, start, message):
    with pytest.raises(ValueError, match=message):
        c3.farthest_point_sample(np.zeros((10, 3), np.float32), n, start=start)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n": -1}, r"n must be a non-negative whole number \(at most 18446744073709551615\), got -1"),
        ({"n": 2**64}, r"n must be a non-negative whole number .*, got 18446744073709551616"),
        ({"n": 2, "start": -3}, r"start must be a non-negative whole number .*, got -3"),
    ],
)
def test_counts_out_of_range_are_a_value_error_naming_the_argument(kwargs, message):
    with pytest.raises(ValueError, match=message):
        c3.farthest_point_sample(np.zeros((10, 3), np.float32), **kwargs)


def test_numpy_integers_are_accepted_as_counts():
    points = np.random.default_rng(2).random((20, 3), dtype=np.float32)
    np.testing.assert_array_equal(
        c3.farthest_point_sample(points, np.int64(5), start=np.uint8(2)), reference_fps(points, 5, 2)
    )
