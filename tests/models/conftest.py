"""Fixtures of the model tests (helpers live in model_helpers.py)."""

from __future__ import annotations

from types import ModuleType

import pytest

from model_helpers import load_baseline


@pytest.fixture(scope="session")
def baseline() -> ModuleType:
    """The straightforward Conv1d + torch.cat 3DContextNet of benchmarks/model_baseline.py."""
    return load_baseline()
