"""PointNet's staircase schedules, counted in samples (reference-semantics.md)."""

from __future__ import annotations

import pytest

from contextnet3d.train.config import load_config
from contextnet3d.train.loop import batchnorm_momentum, learning_rate_factor


def test_classification_learning_rate_steps_by_0_7_every_200000_samples() -> None:
    config = load_config("paper_cls")  # batch 32: 6250 steps per 200,000 samples
    assert learning_rate_factor(0, config) == 1.0
    assert learning_rate_factor(6249, config) == 1.0
    assert learning_rate_factor(6250, config) == pytest.approx(0.7)
    assert learning_rate_factor(2 * 6250, config) == pytest.approx(0.49)


def test_learning_rate_stops_at_its_floor() -> None:
    config = load_config("paper_cls")
    assert learning_rate_factor(10**9, config) == pytest.approx(1e-5 / 1e-3)


def test_batchnorm_momentum_is_one_minus_pointnets_decay() -> None:
    # PointNet: decay = min(0.99, 1 - 0.5 * 0.5^floor(samples / 300000)) for S3DIS, batch 24.
    config = load_config("paper_semseg")
    steps_per_decay = 300_000 // 24  # 12500
    for k in range(8):
        decay = min(0.99, 1 - 0.5 * 0.5**k)
        assert batchnorm_momentum(k * steps_per_decay, config) == pytest.approx(1 - decay)
