"""resample: fixed-size index sets, PointNet's rule and the default rule."""

from __future__ import annotations

import numpy as np
import pytest

import contextnet3d as c3


def test_downsampling_draws_distinct_indices_in_range():
    idx = c3.resample(5000, 4096, seed=1)
    assert idx.dtype == np.int64 and idx.shape == (4096,)
    assert len(np.unique(idx)) == 4096
    assert idx.min() >= 0 and idx.max() < 5000


def test_equal_sizes_keep_every_point():
    assert sorted(c3.resample(300, 300, seed=2).tolist()) == list(range(300))


def test_upsampling_keeps_every_point_and_spreads_the_copies():
    idx = c3.resample(1000, 4096, seed=3)
    counts = np.bincount(idx, minlength=1000)
    # 4096 = 4 * 1000 + 96: every point four or five times, 96 of them five.
    assert set(counts.tolist()) == {4, 5}
    assert (counts == 5).sum() == 96


def test_pointnet_mode_is_pointnets_sample_data():
    np.testing.assert_array_equal(c3.resample(7, 7, seed=0, mode="pointnet"), np.arange(7))
    up = c3.resample(7, 20, seed=0, mode="pointnet")
    np.testing.assert_array_equal(up[:7], np.arange(7))
    assert ((up[7:] >= 0) & (up[7:] < 7)).all()
    # More points than wanted: PointNet draws with replacement, so 4096 of
    # 5000 repeat some index (a distinct draw has probability ~ 0).
    down = c3.resample(5000, 4096, seed=0, mode="pointnet")
    assert len(np.unique(down)) < 4096


def test_draws_are_uniform():
    counts = np.zeros(50)
    for seed in range(400):
        counts += np.bincount(c3.resample(50, 10, seed=seed), minlength=50)
    # 4000 draws over 50 indices: 80 expected each; a chi-square at 49 dof
    # exceeds 90 with probability < 1e-4.
    chi2 = ((counts - 80) ** 2 / 80).sum()
    assert chi2 < 90, chi2


def test_same_seed_gives_the_same_indices():
    a = c3.resample(10_000, 4096, seed=42)
    np.testing.assert_array_equal(a, c3.resample(10_000, 4096, seed=42))
    assert not np.array_equal(a, c3.resample(10_000, 4096, seed=43))


@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        ((0, 10), {"seed": 0}, r"empty cloud \(n = 0\)"),
        ((10, 0), {"seed": 0}, r"num_point must be at least 1"),
        ((-1, 10), {"seed": 0}, r"non-negative"),
        ((10, 4), {"seed": 0, "mode": "bogus"}, r"unknown sampling mode \"bogus\""),
    ],
)
def test_bad_arguments_get_a_value_error(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        c3.resample(*args, **kwargs)


def test_seed_is_keyword_only():
    with pytest.raises(TypeError):
        c3.resample(10, 4, 0)  # type: ignore[misc]


@pytest.mark.parametrize("num_point", [2**40, 2**62, 2**64 - 1])
@pytest.mark.parametrize("mode", ["no-replacement", "pointnet"])
def test_a_size_beyond_the_machine_is_a_memory_error_not_an_abort(num_point, mode):
    """2**40 int64 indices are 8 TiB: refused before allocating, with what was asked
    and the limit (the available memory, or the largest possible allocation)."""
    with pytest.raises(MemoryError, match=rf"num_point = {num_point}\): {num_point} int64 indices need .* bytes\), more than"):
        c3.resample(10, num_point, seed=0, mode=mode)


def test_a_huge_cloud_drawn_down_to_a_few_points_needs_no_big_buffer():
    indices = c3.resample(2**40, 3, seed=0)
    assert len(set(indices.tolist())) == 3 and all(0 <= i < 2**40 for i in indices)


@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        ((10, 2**64), {"seed": 0}, r"num_point must be a non-negative whole number \(at most 18446744073709551615\), got 18446744073709551616"),
        ((10, -5), {"seed": 0}, r"num_point must be a non-negative whole number .*, got -5"),
        ((10, 4), {"seed": -1}, r"seed must be a non-negative whole number \(at most 18446744073709551615\), got -1"),
        ((10, 4), {"seed": 2**64}, r"seed must be .*, got 18446744073709551616"),
    ],
)
def test_integers_out_of_range_are_a_value_error_naming_the_argument(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        c3.resample(*args, **kwargs)


@pytest.mark.parametrize("value", [2.5, "4", None])
def test_non_integers_are_a_type_error_naming_the_argument(value):
    with pytest.raises(TypeError, match=r"num_point must be an integer, got"):
        c3.resample(10, value, seed=0)
