"""farthest_point_sample against a plain numpy implementation of the greedy rule."""

from __future__ import annotations

import numpy as np
import pytest

import contextnet3d as c3


def reference_fps(points: np.ndarray, n: int, start: int) -> np.ndarray:
    points = points.astype(np.float32)
    picked = [start]
    nearest = np.full(len(points), np.inf, dtype=np.float32)
    for _ in range(n - 1):
        d = points - points[picked[-1]]
        nearest = np.minimum(nearest, d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
        picked.append(int(np.argmax(nearest)))  # first maximum: lowest index on ties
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
