from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "datasets" / "ardon2019"


@pytest.fixture
def data_dir() -> Path:
    if not (DATA / "data.txt").is_file():
        pytest.skip("shared ardon2019 dataset not available")
    return DATA
