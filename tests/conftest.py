"""Shared test fixtures and paths."""

from __future__ import annotations

from pathlib import Path

import pytest

from follow.app.openmp_env import apply_openmp_defaults

# The app's OpenMP waiting, before any test module loads torch: two test processes share
# the cores, and libgomp's default spinning would let one starve the other's timing.
apply_openmp_defaults()

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The read-only real data beside the repository (never edited)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    return SHARED_DATA
