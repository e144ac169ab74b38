"""The cosine schedule with linear warm-up that fixed-budget runs (the demo) use."""

from __future__ import annotations

import math

import pytest

from contextnet3d.train.config import ConfigError, load_config
from contextnet3d.train.loop import learning_rate_factor


def _config(warmup: int = 10):  # type: ignore[no-untyped-def]
    return load_config(
        "tiny_semseg", ["optim.schedule=cosine", f"optim.warmup_steps={warmup}", "optim.lr=0.01", "optim.lr_min=0.0001"]
    )


def test_warm_up_rises_linearly_to_the_full_rate() -> None:
    config = _config(warmup=10)
    assert [learning_rate_factor(s, config, 110) for s in (0, 4, 9)] == pytest.approx([0.1, 0.5, 1.0])


def test_cosine_falls_from_one_to_the_floor_over_the_run() -> None:
    config = _config(warmup=10)
    floor = 0.0001 / 0.01
    assert learning_rate_factor(10, config, 110) == pytest.approx(1.0)
    # Half-way through the decay (step 60 of 10..110) the cosine term is 1/2.
    assert learning_rate_factor(60, config, 110) == pytest.approx(floor + (1 - floor) * 0.5)
    assert learning_rate_factor(35, config, 110) == pytest.approx(floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi / 4)))
    assert learning_rate_factor(110, config, 110) == pytest.approx(floor)
    assert learning_rate_factor(500, config, 110) == pytest.approx(floor)


def test_no_warm_up_starts_at_the_full_rate() -> None:
    assert learning_rate_factor(0, _config(warmup=0), 100) == pytest.approx(1.0)


def test_unknown_schedule_is_refused_naming_the_key() -> None:
    with pytest.raises(ConfigError, match="optim.schedule"):
        load_config("tiny_semseg", ["optim.schedule=onecycle"])


def test_the_staircase_stays_the_default() -> None:
    config = load_config("tiny_semseg")
    assert config.optim.schedule == "step"
    assert learning_rate_factor(0, config, 0) == 1.0
