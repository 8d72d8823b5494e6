"""Shared fixtures: where the real data live, and skipping cleanly when they do not."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Real recordings by others (../shared/data): on developer machines and in CI, not in a user's clone.
SHARED_DATA = ROOT.parent / "shared" / "data"
#: Redistributable samples that ship with the project.
PROJECT_DATA = ROOT / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The ../shared/data folder, or skip: a user's fresh clone does not have it."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent (only developer machines and CI have it)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def project_data() -> Path:
    return PROJECT_DATA
