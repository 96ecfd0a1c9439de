import textwrap

import numpy as np
import pytest

from stl_planner.mission import MissionError, load_mission, mission_from_yaml, missions_dir

GOOD = textwrap.dedent("""\
    name: timed_delivery
    horizon: 40.0
    start: [0.1, 0.1]
    workspace: {min: [0, 0], max: [3, 3]}
    limits: {velocity: 0.5, acceleration: 0.25}
    regions:
      O:  {min: [1.1, 1.1], max: [1.9, 1.9]}
      D1: {min: [2.2, 0.4], max: [2.8, 1.0]}
      D2: {min: [0.4, 2.2], max: [1.0, 2.8]}
      B:  {min: [0.2, 0.2], max: [0.8, 0.8]}
    spec: "F[0,20] D1 & F[0,20] D2 & F[20,40] B & G[0,40] !O"
    """)


def test_good_mission():
    m = mission_from_yaml(GOOD, "good.yaml")
    assert m.dim == 2 and m.horizon == 40 and m.limits.velocity == 0.5
    assert np.allclose(m.region("D1").center, [2.5, 0.7])


def test_every_shipped_mission_loads():
    files = sorted(missions_dir().glob("*.yaml"))
    assert len(files) >= 8
    for f in files:
        load_mission(f)


def _bad(old, new):
    assert old in GOOD
    return GOOD.replace(old, new)


@pytest.mark.parametrize("text, field, words", [
    (_bad("F[20,40] B", "F[20,40] Q"), "spec", "unknown region 'Q' (regions: O, D1, D2, B) (at character 35)"),
    (_bad("F[20,40] B", "F[40,20] B"), "spec", "reversed interval [40,20]"),
    (_bad("max: [1.9, 1.9]", "max: [3.9, 1.9]"), "regions.O", "outside the workspace"),
    (_bad("D1: {min: [2.2, 0.4], max: [2.8, 1.0]}", "D1: {min: [2.2, 0.4, 0], max: [2.8, 1.0, 1]}"),
     "regions.D1.min", "wrong dimension"),
    (_bad("F[20,40] B", "F[20,40] G[0,1] F[0,1] B"), "spec", "unsupported nesting"),
    (_bad('"F[0,20] D1', '"(F[0,20] D1'), "spec", "unbalanced parenthesis"),
    (_bad("horizon: 40.0", "horizon: 30"), "spec", "needs 40 s"),
    (_bad("start: [0.1, 0.1]", "start: [5, 0.1]"), "start", "outside the workspace"),
    (_bad("horizon: 40.0", "horizon: -1"), "horizon", "positive"),
    (_bad("velocity: 0.5", "velocity: fast"), "limits.velocity", "positive"),
    (_bad("name: timed_delivery\n", ""), "name", "missing"),
    (GOOD + "colour: red\n", "colour", "unknown field"),
    ("name: [unclosed", "(yaml)", "not valid YAML"),
])
def test_bad_missions_name_file_field_and_reason(text, field, words):
    with pytest.raises(MissionError) as err:
        mission_from_yaml(text, "bad.yaml")
    msg = str(err.value)
    assert msg.startswith(f"bad.yaml: {field}:"), msg
    assert words in msg, msg


def test_missing_file(tmp_path):
    with pytest.raises(MissionError) as err:
        load_mission(tmp_path / "nope.yaml")
    assert "nope.yaml" in str(err.value) and "cannot read" in str(err.value)
