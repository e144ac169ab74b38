"""The worker pool: set_num_threads and CONTEXTNET3D_NUM_THREADS."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

import contextnet3d as c3


def run_python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True, check=False
    )


def test_set_num_threads_resizes_the_pool():
    before = c3.num_threads()
    try:
        c3.set_num_threads(3)
        assert c3.num_threads() == 3
    finally:
        c3.set_num_threads(before)


def test_zero_threads_is_refused():
    with pytest.raises(ValueError, match="at least 1 thread"):
        c3.set_num_threads(0)


def test_environment_variable_sets_the_initial_pool():
    result = run_python("import contextnet3d as c3; print(c3.num_threads())", CONTEXTNET3D_NUM_THREADS="3")
    assert result.stdout.strip() == "3", result.stderr


def test_a_bad_environment_value_is_named_in_the_error():
    result = run_python(
        "import numpy as np, contextnet3d as c3; c3.kd_order(np.zeros((4, 3), np.float32))",
        CONTEXTNET3D_NUM_THREADS="many",
    )
    assert result.returncode != 0
    assert "CONTEXTNET3D_NUM_THREADS" in result.stderr and "positive whole number" in result.stderr


def allowed_threads() -> int:
    """The documented bound: 4 worker threads per logical core, at least 64."""
    return max(4 * os.cpu_count(), 64)  # type: ignore[operator]


@pytest.mark.parametrize("asked", ["limit+1", 10_000, 2**40, 2**64 - 1])
def test_more_threads_than_the_bound_are_refused_at_once(asked):
    limit = allowed_threads()
    asked = limit + 1 if asked == "limit+1" else asked
    before = c3.num_threads()
    with pytest.raises(ValueError, match=rf"asks for {asked} worker threads.*use at most {limit}"):
        c3.set_num_threads(asked)
    assert c3.num_threads() == before


def test_the_bound_itself_is_accepted():
    before = c3.num_threads()
    try:
        c3.set_num_threads(allowed_threads())
        assert c3.num_threads() == allowed_threads()
    finally:
        c3.set_num_threads(before)


@pytest.mark.parametrize("asked", [-2, 2**64])
def test_counts_outside_any_thread_count_are_a_value_error(asked):
    with pytest.raises(ValueError, match=r"num_threads must be a non-negative whole number"):
        c3.set_num_threads(asked)


@pytest.mark.parametrize("value", ["10000", "1099511627776", "99999999999999999999999999"])
def test_the_environment_variable_has_the_same_bound(value):
    result = run_python(
        "import numpy as np, contextnet3d as c3; c3.kd_order(np.zeros((4, 3), np.float32))",
        CONTEXTNET3D_NUM_THREADS=value,
    )
    assert result.returncode != 0
    assert f"CONTEXTNET3D_NUM_THREADS=\"{value}\" asks for" in result.stderr, result.stderr
    assert f"use at most {allowed_threads()}" in result.stderr, result.stderr
