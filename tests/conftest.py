"""Shared fixtures: where the sample datasets live, and skipping without them."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
# The real-data samples sit beside the project (../shared/data), never in it.
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The ../shared/data folder; tests that need it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"sample datasets not found at {SHARED_DATA} (a fresh clone has no ../shared/data)")
    return SHARED_DATA
