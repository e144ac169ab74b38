"""The shipped type stub `_native.pyi` matches the compiled module."""

from __future__ import annotations

import subprocess
import sys

import pytest


def test_stub_matches_the_extension_module():
    pytest.importorskip("mypy")
    result = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "contextnet3d._native"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
