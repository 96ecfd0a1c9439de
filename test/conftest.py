from pathlib import Path

import pytest

MISSIONS = Path(__file__).resolve().parent.parent / "config" / "missions"


@pytest.fixture
def missions_path():
    return MISSIONS


@pytest.fixture(scope="session")
def short_flight(tmp_path_factory):
    """A 24 s lockstep flight of test/data/short_mission.yaml, recorded once per test session."""
    from rosutil import domain_id
    from stl_planner.mission_runner import run_mission

    out = tmp_path_factory.mktemp("short_flight")
    bag, report = out / "bag", out / "report.json"
    result = run_mission(Path(__file__).parent / "data" / "short_mission.yaml", bag=bag, lockstep=True,
                         report=report, domain_id=domain_id(), wall_timeout=90, quiet=True)
    return bag, report, result
