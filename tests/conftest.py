from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "datasets" / "ardon2019"


@pytest.fixture
def ardon2019() -> Path:
    """The authors' dataset in ../shared (read in place, never copied into the project)."""
    if not (SHARED / "data.txt").exists():
        pytest.skip(f"authors' dataset not found at {SHARED}")
    return SHARED
