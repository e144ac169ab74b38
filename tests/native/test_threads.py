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
