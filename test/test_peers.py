"""The stlpy peer adapter (stl_planner.peers) and the stlpy benchmark missions.

The mission files need nothing extra; the conversion needs stlpy (its formulas import no
drake); the solve needs stlpy and drake (`pip install '.[peers]'`) and is skipped without them.
"""
import math
import textwrap

import numpy as np
import pytest

from stl_planner import spec as stl
from stl_planner.mission import load_mission, mission_from_yaml, missions_dir
from stl_planner.robustness import SampledTrajectory, robustness

STLPY_MISSIONS = sorted(missions_dir().glob("stlpy_*.yaml"))

SMALL = textwrap.dedent("""\
    name: small
    horizon: 6
    start: [0.5, 0.5]
    workspace: {min: [0, 0], max: [4, 4]}
    limits: {velocity: 1.0, acceleration: 0.5}
    regions:
      O: {min: [1.5, 1.5], max: [2.5, 2.5]}
      A: {min: [3, 0], max: [4, 1]}
      B: {min: [0, 3], max: [1, 4]}
    spec: "G[0,6] !O & F[1,4] (A | B) & (F[0,2] G[0,3] !A | G[2,5] B)"
    """)


def test_stlpy_missions_without_until_load():
    assert len(STLPY_MISSIONS) >= 7
    loadable = [f for f in STLPY_MISSIONS if "U[" not in f.read_text()]
    assert loadable
    for f in loadable:
        m = load_mission(f)
        assert m.name == f.stem and m.dim == 2
        assert (m.limits.velocity, m.limits.acceleration) == (1.0, 0.5)
        assert float(m.horizon).is_integer() and stl.time_bound(m.formula) <= m.horizon


def test_conversion_keeps_the_discrete_semantics():
    """stlpy's monitor on the converted formula == our monitor on the same 1 s samples."""
    pytest.importorskip("stlpy")
    from stl_planner.peers import to_stlpy

    m = mission_from_yaml(SMALL, "small.yaml")
    phi = to_stlpy(m)
    rng = np.random.default_rng(0)
    times = np.arange(7.0)
    for _ in range(50):
        pos = rng.uniform(0, 4, size=(7, 2))
        y = np.vstack([pos.T, np.zeros((4, 7))])   # DoubleIntegrator(2)'s output (p, v, u)
        theirs = float(np.ravel(phi.robustness(y, 0))[0])
        ours = robustness(m.formula, SampledTrajectory(times, pos), m.regions, dt=1.0)
        assert theirs == pytest.approx(ours, abs=1e-12)


def test_reach_avoid_converts_like_stlpys_own_benchmark():
    pytest.importorskip("stlpy")
    from stlpy.benchmarks import ReachAvoid
    from stl_planner.peers import to_stlpy

    m = load_mission(missions_dir() / "stlpy_reach_avoid.yaml")
    ours, theirs = to_stlpy(m), ReachAvoid((7, 8, 8, 9), (3, 5, 4, 6), 10).GetSpecification()
    rng = np.random.default_rng(1)
    for _ in range(20):
        y = np.zeros((6, 11))
        y[:2] = rng.uniform(0, 10, size=(2, 11))
        assert np.ravel(ours.robustness(y, 0))[0] == np.ravel(theirs.robustness(y, 0))[0]


@pytest.mark.skipif(not hasattr(stl, "Until"), reason="the parser has no until (U) yet")
def test_door_puzzle_converts_like_stlpys_own_benchmark():
    pytest.importorskip("stlpy")
    from stlpy.benchmarks import DoorPuzzle
    from stl_planner.peers import to_stlpy

    m = load_mission(missions_dir() / "stlpy_door_puzzle.yaml")
    ours, theirs = to_stlpy(m), DoorPuzzle(25, 2).GetSpecification()
    rng = np.random.default_rng(2)
    for _ in range(20):
        y = np.zeros((6, 26))
        y[:2] = rng.uniform(0, 15, size=(2, 26))
        assert np.ravel(ours.robustness(y, 0))[0] == np.ravel(theirs.robustness(y, 0))[0]


def test_conversion_rejects_what_stlpy_cannot_express():
    from stl_planner.peers import to_stlpy

    three_d = mission_from_yaml(textwrap.dedent("""\
        name: cube
        horizon: 5
        start: [0.5, 0.5, 0.5]
        workspace: {min: [0, 0, 0], max: [2, 2, 2]}
        limits: {velocity: 1.0, acceleration: 0.5}
        regions: {A: {min: [1, 1, 1], max: [2, 2, 2]}}
        spec: "F[0,5] A"
        """))
    with pytest.raises(ValueError, match="3 dimensions"):
        to_stlpy(three_d)
    pytest.importorskip("stlpy")
    half_second = mission_from_yaml(SMALL.replace("F[1,4] (A | B)", "F[1,4.5] (A | B)"))
    with pytest.raises(ValueError, match="whole number of steps"):
        to_stlpy(half_second)


def test_peer_available_names_what_is_missing():
    from stl_planner.peers import peer_available

    assert "unknown peer" in peer_available("nosuchpeer")
    reason = peer_available("stlpy")
    assert reason is None or "pip install" in reason or "cannot be imported" in reason


@pytest.fixture
def stlpy_peer():
    from stl_planner import peers

    reason = peers.peer_available("stlpy")
    if reason is not None:
        pytest.skip(reason)
    return peers


def test_stlpy_solves_reach_avoid(stlpy_peer):
    m = load_mission(missions_dir() / "stlpy_reach_avoid.yaml")
    state = np.random.get_state()
    res = stlpy_peer.solve_with_stlpy(m)
    assert np.all(np.random.get_state()[1] == state[1])   # stlpy's reseeding is undone
    assert res.peer == "stlpy" and res.status == "ok", res.status
    assert res.positions.shape == (11, 2) and np.array_equal(res.times, np.arange(11.0))
    assert np.allclose(res.positions[0], m.start)
    assert isinstance(res.robustness_ours, float) and math.isfinite(res.robustness_ours)
    assert res.robustness_own > 0   # stlpy's smooth solver satisfies reach-avoid (issue 9)
    # the limits went in as stlpy's bounds: |v| <= 1 per axis, so 1 s steps of at most 1 m
    assert np.all(np.abs(np.diff(res.positions, axis=0)) <= m.limits.velocity + 1e-6)
    assert res.solve_time_s > 0


def test_the_peer_step_divides_every_time_bound():
    """The random families' deadlines (7.5 s) are not whole seconds: the peer then works in the
    longest step that divides every bound, never a rounded formula; too fine a step is refused."""
    from stl_planner.peers import MIN_STEP, peer_step

    assert peer_step(mission_from_yaml(SMALL)) == 1.0
    assert peer_step(mission_from_yaml(SMALL.replace("F[1,4]", "F[1,4.5]"))) == 0.5
    assert peer_step(mission_from_yaml(SMALL.replace("F[1,4]", "F[1.5,4.75]"))) == 0.25
    assert peer_step(mission_from_yaml(SMALL.replace("horizon: 6", "horizon: 6.5"))) == 0.5
    with pytest.raises(ValueError, match=f"under {MIN_STEP:g} s"):
        peer_step(mission_from_yaml(SMALL.replace("F[1,4]", "F[1,4.05]")))


def test_conversion_at_half_second_steps_keeps_the_discrete_semantics():
    pytest.importorskip("stlpy")
    from stl_planner.peers import to_stlpy

    m = mission_from_yaml(SMALL.replace("F[1,4]", "F[1,4.5]"))
    phi = to_stlpy(m, 0.5)
    rng = np.random.default_rng(3)
    times = np.arange(13) * 0.5
    for _ in range(30):
        pos = rng.uniform(0, 4, size=(13, 2))
        y = np.vstack([pos.T, np.zeros((4, 13))])
        theirs = float(np.ravel(phi.robustness(y, 0))[0])
        ours = robustness(m.formula, SampledTrajectory(times, pos), m.regions, dt=0.5)
        assert theirs == pytest.approx(ours, abs=1e-12)


def test_side_by_side_runs_missions_off_whole_seconds_and_says_why_it_skips_one(stlpy_peer):
    """stl-bench --random --peer stlpy stopped with a traceback at the first deadline of 7.5 s."""
    import io

    from stl_planner.bench import peer_study

    half = mission_from_yaml(SMALL.replace("F[1,4]", "F[1,4.5]"))
    fine = mission_from_yaml(SMALL.replace("F[1,4]", "F[1,4.05]"))
    out = io.StringIO()
    rows = peer_study([("half", half), ("fine", fine)], "catmull_rom", None, None, "stlpy", out=out)
    assert [r["scenario"] for r in rows] == ["half", "fine"]
    assert rows[0]["peer_status"] == "ok" and math.isfinite(rows[0]["peer_robustness"])
    assert rows[0]["peer_solve_time_s"] > 0
    assert rows[1]["peer_status"].startswith("not run:") and "0.05 s" in rows[1]["peer_status"]
    assert not rows[1]["peer_satisfied"] and math.isnan(rows[1]["peer_solve_time_s"])
    assert "stlpy not run:" in out.getvalue()
    assert "ours satisfied " in out.getvalue().splitlines()[-1]     # the summary, over both rows
    res = stlpy_peer.solve_with_stlpy(half)
    assert np.array_equal(res.times, 0.5 * np.arange(13))
    # the limits went in per step: |v| <= 1 per axis, so at most 0.5 m per half-second step
    assert np.all(np.abs(np.diff(res.positions, axis=0)) <= 0.5 * half.limits.velocity + 1e-6)
