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


# ---------------------------------------------------------------------------- planner hints
def _hints(hints: str) -> str:
    return GOOD + f"planner: {hints}\n"


@pytest.mark.parametrize("hints, field, words", [
    ("{N: abc}", "planner.N", "expected an integer in [2, 40]"),
    ("{N: -3}", "planner.N", "expected an integer in [2, 40]"),
    ("{N: 100000}", "planner.N", "expected an integer in [2, 40]"),
    ("{N: true}", "planner.N", "expected an integer in [2, 40]"),
    ("{N: 7.5}", "planner.N", "expected an integer in [2, 40]"),
    ("{N: '7'}", "planner.N", "expected an integer in [2, 40]"),
    ("{k: nan}", "planner.k", "expected a finite number >= 1"),
    ("{k: .nan}", "planner.k", "expected a finite number >= 1"),
    ("{k: 0}", "planner.k", "expected a finite number >= 1"),
    ("{k: null}", "planner.k", "expected a finite number >= 1"),
    ("{k: false}", "planner.k", "expected a finite number >= 1"),
    ("{gamma: x}", "planner.gamma", "expected a finite number > 0"),
    ("{gamma: -1}", "planner.gamma", "expected a finite number > 0"),
    ("{gamma: .inf}", "planner.gamma", "expected a finite number > 0"),
    ("{timing: fast}", "planner.timing", "expected one of free, centripetal"),
    ("{timing: 1}", "planner.timing", "expected one of free, centripetal"),
    ("{colour: red}", "planner", "unknown hint 'colour' (allowed: N, gamma, k, timing)"),
    ("[N, 7]", "planner", "a mapping"),
    ("0", "planner", "a mapping"),
])
def test_planner_hints_are_checked_for_type_and_range(hints, field, words):
    with pytest.raises(MissionError) as err:
        mission_from_yaml(_hints(hints), "bad.yaml")
    msg = str(err.value)
    assert msg.startswith(f"bad.yaml: {field}:") and "\n" not in msg, msg
    assert words in msg, msg


def test_good_planner_hints_are_kept_typed():
    m = mission_from_yaml(_hints("{N: 7, k: 50, gamma: 2.5, timing: centripetal}"))
    assert m.planner == {"N": 7, "k": 50.0, "gamma": 2.5, "timing": "centripetal"}
    assert isinstance(m.planner["k"], float) and type(m.planner["N"]) is int
    assert mission_from_yaml(_hints("{N: null, gamma: null}")).planner == {"N": None, "gamma": None}
    assert mission_from_yaml(_hints("{N: 2}")).planner == {"N": 2}
    assert mission_from_yaml(_hints("{N: 40}")).planner == {"N": 40}
    assert mission_from_yaml(GOOD + "planner:\n").planner == {}


def test_the_hint_limits_are_the_planners():
    from stl_planner import mission, planner, timing

    assert (mission.HINT_N_MIN, mission.HINT_N_MAX) == (planner.N_MIN_USER, planner.N_MAX)
    assert mission.HINT_TIMINGS == timing.TIMINGS


def test_planner_node_options_take_every_hint():
    """The hints reach PlannerOptions: the timing one through planner_node's options()."""
    from types import SimpleNamespace

    from stl_planner.planner_node import PARAMETERS, PlannerNode

    m = mission_from_yaml(_hints("{N: 7, k: 40, gamma: 2.5, timing: centripetal}"))
    node = SimpleNamespace(p={k: s.default for k, s in PARAMETERS.items()}, peers=())
    opt = PlannerNode.options(node, m)
    assert (opt.N, opt.k, opt.gamma, opt.timing) == (7, 40.0, 2.5, "centripetal")
    assert opt.max_wall_time_s == PARAMETERS["solve_deadline_s"].default
    assert PlannerNode.options(node, mission_from_yaml(GOOD)).timing == "free"


# ---------------------------------------------------------------------------- big and degenerate input
@pytest.mark.parametrize("text, field, words", [
    (_bad("horizon: 40.0", "horizon: 1e6"), "horizon", "longer than the 3600 s limit"),
    (_bad("horizon: 40.0", "horizon: 3600.5"), "horizon", "longer than the 3600 s limit"),
    (_bad("horizon: 40.0", "horizon: true"), "horizon", "expected a positive number, got True"),
    (_bad("velocity: 0.5", "velocity: true"), "limits.velocity", "expected a positive number"),
    (_bad("start: [0.1, 0.1]", "start: [true, 0.1]"), "start", "expected a list of numbers"),
    (_bad("horizon: 40.0", "horizon: " + "9" * 400), "horizon", "expected a positive number"),
    (_bad("start: [0.1, 0.1]", "start: [0.1, " + "9" * 400 + "]"), "start", "list of numbers"),
    (_bad("  B:  {min: [0.2, 0.2], max: [0.8, 0.8]}\n",
          "  B:  {min: [0.2, 0.2], max: [0.8, 0.8]}\n  B:  {min: [0.2, 0.2], max: [0.7, 0.7]}\n"),
     "(yaml)", "duplicate key 'B' at line 11 (first at line 10)"),
    (GOOD + "horizon: 50\n", "(yaml)", "duplicate key 'horizon' at line 12 (first at line 2)"),
    (_bad("workspace: {min: [0, 0], max: [3, 3]}", "workspace: {min: [0, 0], max: [3, 3], min: [1, 1]}"),
     "(yaml)", "duplicate key 'min' at line 4 (first at line 4)"),
    (_bad("  O:  {", "  Ziel\u00df: {min: [0.1, 0.1], max: [0.2, 0.2]}\n  O:  {"),
     "regions.Ziel\u00df", "region names must match [A-Za-z_][A-Za-z0-9_]*"),
    (_bad("  O:  {", "  1st: {min: [0.1, 0.1], max: [0.2, 0.2]}\n  O:  {"),
     "regions.1st", "region names must match"),
    (_bad('"F[0,20] D1', '"' + "(" * 5000 + "F[0,20] D1" + ")" * 5000), "spec",
     "nesting deeper than 100 (parentheses, '!' and F/G operators) (at character 100)"),
    (_bad('"F[0,20] D1', '"' + " & ".join(["F[0,20] D2"] * 5000) + " & F[0,20] D1"), "spec",
     "more than 1000 atoms"),
    (_bad('"F[0,20] D1', '"' + " & ".join(["F[0,20] D2"] * 100) + " & F[0,20] D1"), "spec",
     "104 atoms; a mission's formula may have at most 100"),
    ({**__import__("yaml").safe_load(GOOD), 1: 2, "a": 3}, "1", "unknown field"),
])
def test_big_and_degenerate_missions_get_one_clear_error(text, field, words):
    from stl_planner.mission import mission_from_dict

    with pytest.raises(MissionError) as err:
        if isinstance(text, dict):
            mission_from_dict(text, "bad.yaml")
        else:
            mission_from_yaml(text, "bad.yaml")
    msg = str(err.value)
    assert msg.startswith(f"bad.yaml: {field}:"), msg
    assert words in msg, msg


def test_stated_limits_are_accepted_up_to_the_limit():
    m = mission_from_yaml(_bad("horizon: 40.0", "horizon: 3600"))
    assert m.horizon == 3600.0
    hundred = " & ".join(["F[0,20] D2"] * 96) + " & F[0,20] D1"       # and the 3 atoms after it
    assert len(list(__import__("stl_planner.spec").spec.atoms(mission_from_yaml(_bad('"F[0,20] D1', '"' + hundred))
                                                               .formula))) == 100


def test_merge_keys_are_not_duplicates():
    text = _bad("workspace: {min: [0, 0], max: [3, 3]}",
                "base: &ws {min: [0, 0], max: [3, 3]}\nworkspace: {<<: *ws, max: [3, 3]}")
    data = __import__("yaml").load(text, Loader=__import__("stl_planner.mission").mission.UniqueKeyLoader)
    assert data["workspace"] == {"min": [0, 0], "max": [3, 3]}


def test_load_mission_refuses_files_that_are_not_utf8(tmp_path):
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(GOOD.replace("timed_delivery", "k\u00e4se").encode("latin-1"))
    with pytest.raises(MissionError) as err:
        load_mission(latin)
    assert str(err.value).startswith(f"{latin}: (file): not UTF-8 text (byte 0xe4 at offset 7)")
    utf8 = tmp_path / "utf8.yaml"
    utf8.write_bytes(b"\xef\xbb\xbf" + GOOD.replace("timed_delivery", "k\u00e4se").encode())
    assert load_mission(utf8).name == "k\u00e4se"            # with a byte-order mark
