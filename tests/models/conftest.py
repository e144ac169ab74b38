"""Fixtures of the model tests (helpers live in model_helpers.py)."""

from __future__ import annotations

from collections.abc import Iterator
from types import ModuleType

import pytest
import torch

from .model_helpers import load_baseline


@pytest.fixture(scope="session")
def baseline() -> ModuleType:
    """The straightforward Conv1d + torch.cat 3DContextNet of benchmarks/model_baseline.py."""
    return load_baseline()


@pytest.fixture(autouse=True)
def _one_torch_thread() -> Iterator[None]:
    """Tiny models are op-overhead bound: on a shared 2-core machine one intra-op thread
    is several times faster than two fighting other processes. Restored afterwards."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
