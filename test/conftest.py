from pathlib import Path

import pytest

MISSIONS = Path(__file__).resolve().parent.parent / "config" / "missions"


@pytest.fixture
def missions_path():
    return MISSIONS
