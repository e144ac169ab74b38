"""kd_order: the k-d ordering rule, checked against a reference written from
the rule's text (reference-semantics.md, "k-d ordering"), and its input checks."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import contextnet3d as c3


def reference_kd_order(points: np.ndarray) -> np.ndarray:
    """The rule, slowly: at each node split on the axis of largest float32
    extent (lowest on ties), order by (coordinate on that axis, then the other
    two coordinates in axis order, then original index), first half left,
    recurse to single points."""
    points = np.asarray(points, dtype=np.float32)

    def order(node: np.ndarray) -> list[int]:
        if len(node) == 1:
            return [int(node[0])]
        sub = points[node]
        extent = sub.max(axis=0) - sub.min(axis=0)
        axis = int(np.flatnonzero(extent == extent.max())[0])
        first, second = (a for a in range(3) if a != axis)
        # np.lexsort sorts by its last key first.
        ranked = node[np.lexsort((node, sub[:, second], sub[:, first], sub[:, axis]))]
        half = len(node) // 2
        return order(ranked[:half]) + order(ranked[half:])

    return np.array(order(np.arange(len(points))), dtype=np.int64)


def rule_key(point: np.ndarray, index: int, axis: int) -> tuple[float, float, float, int]:
    first, second = (a for a in range(3) if a != axis)
    return (float(point[axis]), float(point[first]), float(point[second]), int(index))


def assert_nodes_follow_the_rule(points: np.ndarray, order: np.ndarray) -> None:
    """Every aligned run of 2^k points splits as the rule says."""
    ordered = points.astype(np.float32)[order]
    size = len(order)
    while size >= 2:
        for start in range(0, len(order), size):
            node, idx = ordered[start : start + size], order[start : start + size]
            extent = node.max(axis=0) - node.min(axis=0)
            axis = int(np.argmax(extent))
            half = size // 2
            left = max(rule_key(p, i, axis) for p, i in zip(node[:half], idx[:half]))
            right = min(rule_key(p, i, axis) for p, i in zip(node[half:], idx[half:]))
            assert left < right, f"node of {size} at {start} is not split on axis {axis}"
        size //= 2


def millimetre_cloud(rng: np.random.Generator, n: int) -> np.ndarray:
    """n points of a 1 m x 1 m x 0.3 m block rounded to millimetres, S3DIS's
    precision: many points share a coordinate on every axis."""
    return (np.round(rng.random((n, 3)) * [1.0, 1.0, 0.3], 3)).astype(np.float32)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def test_random_cloud_matches_the_reference(rng):
    points = rng.normal(size=(512, 3)).astype(np.float32)
    np.testing.assert_array_equal(c3.kd_order(points), reference_kd_order(points))


def test_grid_cloud_with_many_ties_matches_the_reference(rng):
    points = (rng.integers(0, 4, size=(256, 3)) * 0.5).astype(np.float32)
    order = c3.kd_order(points)
    np.testing.assert_array_equal(order, reference_kd_order(points))
    assert_nodes_follow_the_rule(points, order)


def test_millimetre_cloud_matches_the_reference(rng):
    points = millimetre_cloud(rng, 1024)
    order = c3.kd_order(points)
    np.testing.assert_array_equal(order, reference_kd_order(points))
    assert_nodes_follow_the_rule(points, order)


@pytest.mark.parametrize(
    ("points", "expected"),
    [
        # Split on x; 0 and 1 tie on x, y puts 1 first; 2 and 3 tie on x and y, z decides.
        ([[0, 0.5, 0], [0, 0.1, 0], [2, 0.3, 0.2], [2, 0.3, 0.1]], [1, 0, 3, 2]),
        # Split on y; 0, 1, 2 tie on y: x decides which two go left.
        ([[0.3, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0, 5, 0]], [1, 2, 0, 3]),
        # Split on z; 0, 1, 2 tie on z: x before y, so 2 (lowest x, highest y) goes
        # left with 1, and 0 (tied with 1 on x, higher y) goes right.
        ([[0.1, 0.5, 0], [0.1, 0.2, 0], [0, 0.9, 0], [0, 0, 5]], [1, 2, 0, 3]),
    ],
)
def test_ties_on_the_split_axis_fall_to_the_other_coordinates(points, expected):
    points = np.array(points, np.float32)
    assert reference_kd_order(points).tolist() == expected
    assert c3.kd_order(points).tolist() == expected


@pytest.mark.parametrize("make", ["millimetre", "grid", "repeats"])
def test_a_shuffled_cloud_gives_the_same_point_sequence(rng, make):
    """The order is a function of the point set: shuffling the input changes
    which index each point has, not the sequence of points (exact repeats are
    interchangeable, so comparing points, not indices, is the claim)."""
    if make == "millimetre":
        points = millimetre_cloud(rng, 4096)
    elif make == "grid":
        points = (rng.integers(0, 4, size=(512, 3)) * 0.5).astype(np.float32)
    else:
        points = rng.random((60, 3), dtype=np.float32)[rng.integers(0, 60, size=256)]
    for _ in range(3):
        shuffled = points[rng.permutation(len(points))]
        np.testing.assert_array_equal(shuffled[c3.kd_order(shuffled)], points[c3.kd_order(points)])


def test_duplicated_points_split_into_exact_halves(rng):
    base = rng.random((100, 3), dtype=np.float32)
    points = base[c3.resample(100, 1024, seed=3)]
    order = c3.kd_order(points)
    assert sorted(order.tolist()) == list(range(1024))
    np.testing.assert_array_equal(order, reference_kd_order(points))


def test_all_equal_points_give_the_identity():
    points = np.full((64, 3), 0.25, dtype=np.float32)
    np.testing.assert_array_equal(c3.kd_order(points), np.arange(64))


def test_a_single_point_is_its_own_order():
    np.testing.assert_array_equal(c3.kd_order(np.zeros((1, 3))), [0])


def test_batch_orders_each_cloud_independently(rng):
    points = rng.random((5, 128, 3), dtype=np.float32)
    batch = c3.kd_order(points)
    assert batch.shape == (5, 128) and batch.dtype == np.int64
    for cloud, order in zip(points, batch):
        np.testing.assert_array_equal(order, reference_kd_order(cloud))


def test_float64_is_ordered_by_its_float32_values(rng):
    points = rng.random((256, 3))
    np.testing.assert_array_equal(c3.kd_order(points), c3.kd_order(points.astype(np.float32)))


def test_non_contiguous_views_are_accepted(rng):
    wide = rng.random((128, 6), dtype=np.float32)
    view = wide[:, ::2]
    assert not view.flags.c_contiguous
    np.testing.assert_array_equal(c3.kd_order(view), reference_kd_order(np.ascontiguousarray(view)))
    transposed = np.ascontiguousarray(rng.random((3, 64), dtype=np.float32)).T
    np.testing.assert_array_equal(c3.kd_order(transposed), reference_kd_order(transposed))


def test_order_is_deterministic_across_thread_counts(rng):
    points = rng.random((8, 1024, 3), dtype=np.float32)
    before = c3.num_threads()
    try:
        c3.set_num_threads(1)
        one = c3.kd_order(points)
        c3.set_num_threads(2)
        two = c3.kd_order(points)
    finally:
        c3.set_num_threads(before)
    np.testing.assert_array_equal(one, two)


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (np.zeros((8, 2), np.float32), r"shape \(N, 3\) or \(B, N, 3\).*got \(8, 2\)"),
        (np.zeros(24, np.float32), r"got \(24,\)"),
        (np.zeros((2, 2, 8, 3), np.float32), r"got \(2, 2, 8, 3\)"),
        (np.zeros((6, 3), np.float32), r"power-of-two number of points, got 6.*resample\(6, 8"),
        (np.zeros((0, 3), np.float32), r"at least one point, got 0"),
        (np.array([[0, 0, np.nan], [1, 1, 1]], np.float32), r"non-finite value \(NaN\) at index \[0, 2\]"),
        (np.array([[[0, 0, 0], [np.inf, 1, 1]]], np.float64), r"non-finite value \(inf\) at index \[0, 1, 0\]"),
        (
            np.array([[0, 0, 0], [1, 1e300, 1]], np.float64),
            r"points\[1, 1\] = 1e300 is beyond float32's range \(largest magnitude 3.4028235e38\)",
        ),
        (np.array([[0, 0, -4e38], [1, 1, 1]], np.float64), r"points\[0, 2\] = -4e38 is beyond float32's range"),
    ],
)
def test_bad_points_get_a_value_error_that_says_what_arrived(points, message):
    with pytest.raises(ValueError, match=message):
        c3.kd_order(points)


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.uint8, np.bool_, np.complex64])
def test_non_float_dtypes_get_a_type_error(dtype):
    with pytest.raises(TypeError, match=r"float32 or float64, got"):
        c3.kd_order(np.zeros((4, 3), dtype=dtype))


def test_python_lists_are_converted():
    np.testing.assert_array_equal(c3.kd_order([[0.0, 0, 0], [1.0, 0, 0]]), [0, 1])


def test_non_arrays_get_a_type_error():
    with pytest.raises(TypeError):
        c3.kd_order("points")


def test_other_python_threads_run_while_kd_order_works(rng):
    """kd_order releases the GIL: a pure-Python thread keeps running in the
    middle of the call, not just around its edges."""
    points = rng.random((64, 16384, 3), dtype=np.float32)
    stamps: list[float] = []
    done = threading.Event()

    def tick() -> None:
        while not done.is_set():
            stamps.append(time.perf_counter())

    ticker = threading.Thread(target=tick)
    ticker.start()
    try:
        while not stamps:
            time.sleep(0.001)
        start = time.perf_counter()
        c3.kd_order(points)
        end = time.perf_counter()
    finally:
        done.set()
        ticker.join()
    # The inner 60% of the call: were the GIL held, no stamp could fall there
    # (the interpreter hands the GIL over only between bytecodes).
    margin = 0.2 * (end - start)
    inside = sum(start + margin < t < end - margin for t in stamps)
    assert inside > 100, f"only {inside} ticks in the middle of a {end - start:.3f} s call"
