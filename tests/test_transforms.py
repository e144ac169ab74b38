"""Sample transforms: reproducible per (seed, epoch, index), labels follow their
points, augmentation as PointNet does it, and k-d order last."""

from __future__ import annotations

import numpy as np
import pytest

import contextnet3d as c3
from contextnet3d.transforms import (
    Jitter,
    KDOrder,
    RandomRotation,
    RandomScale,
    Resample,
    sample_rng,
    training_pipeline,
)


def _sample(n: int = 512, channels: int = 6, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n, channels)).astype(np.float32)
    return {"points": points, "labels": np.arange(n, dtype=np.int64), "category": np.int64(3)}


def test_the_same_seed_epoch_and_index_give_the_same_sample() -> None:
    pipeline = training_pipeline(256, rotate="z", scale=(0.8, 1.25), jitter=(0.01, 0.05))
    a = pipeline(_sample(), sample_rng(5, 2, 17))
    b = pipeline(_sample(), sample_rng(5, 2, 17))
    c = pipeline(_sample(), sample_rng(5, 3, 17))
    np.testing.assert_array_equal(a["points"], b["points"])
    assert not np.array_equal(a["points"], c["points"])


def test_labels_stay_with_their_points_through_resampling_and_ordering() -> None:
    sample = _sample()
    out = training_pipeline(256)(sample, sample_rng(0, 0, 0))
    # labels were the original row numbers: each output point is that row.
    np.testing.assert_array_equal(out["points"], sample["points"][out["labels"]])
    assert len(np.unique(out["labels"])) == 256  # without replacement
    assert out["category"] == 3


def test_too_few_points_are_topped_up_with_copies() -> None:
    out = Resample(512)(_sample(300), sample_rng(0, 0, 0))
    assert out["points"].shape == (512, 6)
    assert set(out["labels"].tolist()) == set(range(300))


def test_rotation_turns_about_the_axis_and_carries_normals() -> None:
    sample = _sample()
    out = RandomRotation("y", normals=True)(sample, sample_rng(1, 0, 0))
    before, after = sample["points"].astype(np.float64), out["points"].astype(np.float64)
    np.testing.assert_allclose(after[:, 1], before[:, 1], atol=1e-6)  # the axis is kept
    np.testing.assert_allclose(np.hypot(after[:, 0], after[:, 2]), np.hypot(before[:, 0], before[:, 2]), atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(after[:, 3:6], axis=1), np.linalg.norm(before[:, 3:6], axis=1), atol=1e-5)
    # One angle for the whole cloud: the (x, z) angle moves by the same amount everywhere.
    turn = np.angle(np.exp(1j * (np.arctan2(after[:, 2], after[:, 0]) - np.arctan2(before[:, 2], before[:, 0]))))
    np.testing.assert_allclose(turn, turn[0], atol=1e-4)
    assert not np.allclose(turn[0], 0.0)


def test_jitter_is_clipped_and_touches_xyz_only() -> None:
    sample = _sample(4000)
    out = Jitter(sigma=0.5, clip=0.05)(sample, sample_rng(0, 0, 0))
    delta = out["points"] - sample["points"]
    assert np.abs(delta[:, :3]).max() <= 0.05 + 1e-6
    assert np.abs(delta[:, :3]).max() == pytest.approx(0.05, abs=1e-6)  # sigma 0.5 reaches the clip
    np.testing.assert_array_equal(delta[:, 3:], 0)


def test_jitter_has_pointnets_spread() -> None:
    sample = {"points": np.zeros((200_000, 3), np.float32)}
    noise = Jitter()(sample, sample_rng(0, 0, 0))["points"]
    assert noise.std() == pytest.approx(0.01, rel=0.02)


def test_scale_multiplies_xyz_by_one_factor_in_range() -> None:
    sample = _sample()
    out = RandomScale(0.8, 1.25)(sample, sample_rng(2, 0, 0))
    ratio = out["points"][:, :3] / sample["points"][:, :3]
    assert 0.8 <= ratio.mean() <= 1.25
    np.testing.assert_allclose(ratio, ratio.mean(), rtol=1e-5)


def test_kd_order_is_computed_on_xyz_after_augmentation() -> None:
    sample = _sample(256)
    out = KDOrder()(sample, sample_rng(0, 0, 0))
    expected = c3.kd_order(np.ascontiguousarray(sample["points"][:, :3]))
    np.testing.assert_array_equal(out["labels"], expected)


def test_an_empty_sample_is_refused() -> None:
    with pytest.raises(ValueError, match="no points"):
        Resample(16)({"points": np.zeros((0, 3), np.float32)}, sample_rng(0, 0, 0))
