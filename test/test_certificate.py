"""stl-certify: a proof that a mission has no solution (stl_planner.certificate).

Soundness is what matters: a mission that some trajectory satisfies must never be "proved"
infeasible. The tests pin known solutions (the random missions' witnesses, planned splines the
monitor accepts) on the relaxation's samples, and check that small missions that are infeasible
only by their timing, their ordering (until) or their start are proved so."""
import dataclasses
import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stl_planner.certificate import (EXIT_INTERRUPTED, EXIT_NOT_PROVED, EXIT_PROVED, EXIT_USAGE,
                                     certify, relaxation, solve)
from stl_planner.mission import load_mission, mission_from_dict, resolve_mission
from stl_planner.planner import PlannerOptions, SplinePlanner
from stl_planner.random_missions import ALL_FAMILIES, generate
from stl_planner.robustness import robustness
from stl_planner.splines import RestToRestSpline

ROOT = Path(__file__).resolve().parent.parent


def _pinned_is_feasible(mission, trajectory, dt) -> bool:
    """Is the trajectory's own sampling (held before its start and after its end) a point of the
    relaxation? Only the binaries are left for HiGHS to choose."""
    program, x, _ = relaxation(mission, dt)
    times = np.clip(np.arange(x.shape[0]) * dt, trajectory.t_start, trajectory.t_end)
    samples = trajectory(times)
    for k in range(x.shape[0]):
        for i in range(x.shape[1]):
            # the witness is within the limits up to rounding; 1e-9 m keeps HiGHS from judging that
            program.lb[x[k, i]] = samples[k, i] - 1e-9
            program.ub[x[k, i]] = samples[k, i] + 1e-9
    return solve(program, 60.0).status == 0


def _corridor(horizon, spec, door=True):
    """1-D-like corridor: the goal at x = 4 behind a door at x in [2, 3]; the key at x = -4."""
    regions = {"GOAL": {"min": [3.5, -1], "max": [4.5, 1]}, "KEY": {"min": [-4.5, -1], "max": [-3.5, 1]}}
    if door:
        regions["DOOR"] = {"min": [2, -1], "max": [3, 1]}
    return mission_from_dict({"name": "corridor", "horizon": horizon, "start": [0.0, 0.0],
                              "workspace": {"min": [-5, -1], "max": [5, 1]},
                              "limits": {"velocity": 1.0, "acceleration": 0.5},
                              "regions": regions, "spec": spec})


@pytest.mark.parametrize("family", ALL_FAMILIES)
def test_a_random_missions_witness_is_a_point_of_its_relaxation(family):
    for seed in range(3):
        rm = generate(family, seed)
        for dt in (0.5, 0.1):
            assert _pinned_is_feasible(rm.mission, rm.witness, dt), (family, seed, dt)


def test_a_plan_the_monitor_accepts_is_a_point_of_its_relaxation():
    mission = load_mission(resolve_mission("stlpy_reach_avoid"))
    plan = SplinePlanner(mission, PlannerOptions()).solve()
    spline = plan.make_spline()
    assert plan.ok and robustness(mission.formula, spline, mission.regions) > 0
    assert _pinned_is_feasible(mission, spline, 0.1)
    assert not certify(mission, 0.1).infeasible


# A known solution that crosses region edges between the samples (dt = 0.5 s): rest to rest from
# x = 0 to x = 6 in 12 s (|v| <= 0.94 m/s, |a| <= 0.24 m/s^2). Each case's regions are placed
# from its positions so that reading the formula at the samples alone would reject it; the
# relaxation's widened windows and grown boxes must keep it (each case fails with one of them
# removed).
CROSSING = RestToRestSpline(np.array([[0.0, 0.0], [6.0, 0.0]]), np.array([0.0, 12.0]))


def _x(t):
    return float(CROSSING(np.array([t]))[0, 0])


def _lane(spec, **spans):
    regions = {name: {"min": [lo, -1], "max": [hi, 1]} for name, (lo, hi) in spans.items()}
    return mission_from_dict({"name": "lane", "horizon": 12, "start": [0.0, 0.0],
                              "workspace": {"min": [-1, -1], "max": [7, 1]},
                              "limits": {"velocity": 1.0, "acceleration": 0.5},
                              "regions": regions, "spec": spec})


LANE_CASES = {
    # a thin target crossed between two samples: the box grows by v dt / 2
    "thin target": ("F[0,12] GOAL", {"GOAL": (_x(5.2), _x(5.3))}),
    # reached at 5.35 s for a deadline at 5.4 s; the first sample inside is at 5.5 s
    "deadline between samples": ("F[0,5.4] GOAL", {"GOAL": (_x(5.35), 7)}),
    # inside for [3.15, 5.25] s: G under F shrinks its window by dt / 2 at both ends
    "hold between samples": ("F[0,10] G[0,2] GOAL", {"GOAL": (_x(3.15), _x(5.25))}),
    # outside both boxes only between the samples at 5.0 s and 5.5 s: negated boxes shrink
    "gap between boxes": ("F[0,12] (!LEFT & !RIGHT)", {"LEFT": (-1, _x(5.2)), "RIGHT": (_x(5.3), 7)}),
    # the key at 4.85-4.92 s and the door from 4.95 s: the sample at 5.0 s is nearest the key
    # and already in the door, so until's left side is needed only up to t_j - dt / 2
    "door right after the key": ("(!DOOR U[0,12] KEY)", {"KEY": (_x(4.85), _x(4.92)), "DOOR": (_x(4.95), 7)}),
    # until's right side reached at 5.35 s for a deadline at 5.4 s, like the F case above
    "key just before the deadline": ("(!DOOR U[0,5.4] KEY)", {"KEY": (_x(5.35), 7), "DOOR": (-1, -0.5)}),
}


@pytest.mark.parametrize("case", sorted(LANE_CASES))
def test_a_solution_that_crosses_edges_between_samples_is_a_point_of_its_relaxation(case):
    spec, spans = LANE_CASES[case]
    mission = _lane(spec, **spans)
    assert robustness(mission.formula, CROSSING, mission.regions, dt=0.001) > 0
    assert _pinned_is_feasible(mission, CROSSING, 0.5)


class _FastestStart:
    """As fast as the limits allow along x from rest at 0: 0.5 m/s^2 for 2 s, 1 m/s for 1 s,
    -0.5 m/s^2 for 2 s, at rest at x = 3 from t = 5 s (y = 0)."""
    t_start, t_end = 0.0, 5.0

    def __call__(self, times):
        t = np.clip(np.asarray(times, float), 0.0, 5.0)
        x = np.where(t <= 2, 0.25 * t ** 2, np.where(t <= 3, t - 1.0, 3.0 - 0.25 * (5.0 - t) ** 2))
        return np.c_[x, np.zeros_like(x)]


def test_a_target_reached_as_early_as_the_limits_allow_is_a_point_of_its_relaxation():
    """Crossed during [2.1, 2.2] s at the limits, it is nearest the sample at 2.0 s, by when
    nothing from rest could have reached it (1.0 m of 1.1): the reach bound must look as far as
    t_k + delta (2.25 s: 1.25 m), or it drops the one sample that can stand for the visit."""
    fastest = _FastestStart()
    mission = _lane("F[0,5] GOAL", GOAL=(1.1, 1.2))
    assert robustness(mission.formula, fastest, mission.regions, dt=0.001) > 0
    assert _pinned_is_feasible(mission, fastest, 0.5)
    assert not certify(mission, 0.5).infeasible


def test_stepping_stones_is_proved_to_have_no_solution():
    mission = load_mission(resolve_mission("stlpy_stepping_stones"))
    verdict = certify(mission, 0.5)
    assert verdict.infeasible and verdict.status == "infeasible"
    assert "no trajectory satisfies stlpy_stepping_stones" in verdict.reason(mission)


def test_a_deadline_too_short_for_the_limits_is_proved_and_a_longer_one_is_not():
    # from rest, 4 m at 1 m/s and 0.5 m/s^2 take at least 5 s (2 s to reach 1 m/s, covering 1 m);
    # the goal box starts at 3.5 m, so 4.5 s suffice and 3.5 s do not
    assert certify(_corridor(10, "F[0,3.5] GOAL", door=False), 0.25).infeasible
    verdict = certify(_corridor(10, "F[0,4.5] GOAL", door=False), 0.25)
    assert not verdict.infeasible and verdict.status == "relaxation feasible"
    assert verdict.reason(_corridor(10, "F[0,4.5] GOAL", door=False)).startswith("not proved")


def test_until_makes_a_reachable_goal_unreachable_in_time():
    # the goal alone takes under 5 s; with the door closed until the key, 4 + 8 m take over 12 s
    spec = "(!DOOR U[0,{T}] KEY) & F[0,{T}] GOAL"
    assert not certify(_corridor(10, "F[0,10] GOAL"), 0.25).infeasible
    assert certify(_corridor(10, spec.format(T=10)), 0.25).infeasible
    assert not certify(_corridor(20, spec.format(T=20)), 0.25).infeasible


def test_always_at_the_root_reads_the_start_exactly():
    # G[0,1] GOAL from a start 3.5 m outside GOAL: the start itself breaks it
    assert certify(_corridor(5, "G[0,1] GOAL", door=False), 0.5).infeasible
    # nested: F[0,10] G[0,2] GOAL needs the vehicle inside for 2 s, which it can do
    assert not certify(_corridor(15, "F[0,10] G[0,2] GOAL", door=False), 0.5).infeasible


def test_bad_arguments_are_refused():
    mission = _corridor(5, "F[0,5] GOAL")
    with pytest.raises(ValueError, match="dt must be a positive"):
        certify(mission, 0.0)
    with pytest.raises(ValueError, match="time limit must be positive"):
        certify(mission, 0.5, 0.0)


def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "stl_planner.certificate", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.timeout(180)
def test_cli_exit_codes_and_json(tmp_path):
    out = tmp_path / "verdict.json"
    done = _cli("stlpy_stepping_stones", "--dt", "0.5", "--json", str(out))
    assert done.returncode == EXIT_PROVED, done.stderr
    assert "no trajectory satisfies stlpy_stepping_stones" in done.stdout
    record = json.loads(out.read_text())
    assert record["infeasible"] is True and record["status"] == "infeasible" and record["dt"] == 0.5
    assert set(record) == {"mission", "infeasible", "status", "dt", "samples", "binaries", "rows",
                           "solve_time_s", "reason"}
    done = _cli("stlpy_reach_avoid", "--dt", "0.5")
    assert done.returncode == EXIT_NOT_PROVED and done.stdout.startswith("not proved"), done.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nhorizon: [\n")
    done = _cli(str(bad))
    assert done.returncode == EXIT_USAGE and "stl-certify:" in done.stderr and "Traceback" not in done.stderr
    done = _cli("stlpy_reach_avoid", "--dt", "-1")
    assert done.returncode == EXIT_USAGE and "--dt must be a positive" in done.stderr


@pytest.mark.timeout(180)
def test_cli_ctrl_c_during_a_long_solve_exits_130_at_once():
    # the door puzzle at dt = 0.1 runs far longer than this test; SIGINT is sent only after the
    # program says it is solving (inside the part that takes Ctrl-C)
    proc = subprocess.Popen([sys.executable, "-m", "stl_planner.certificate", "stlpy_door_puzzle",
                             "--dt", "0.1", "--time-limit", "3000"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        assert "solving" in line, line
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == EXIT_INTERRUPTED, err
        assert "interrupted (Ctrl-C); nothing is proved" in err and "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


# ------------------------------------------------------------------ property: soundness
# Random formulas of every operator, nested, over boxes placed around a random trajectory within
# the limits; whenever the exact monitor says the trajectory satisfies the formula, its samples
# must be a point of the relaxation (the relaxation is sound for this trajectory).
from hypothesis import HealthCheck, event, given, settings   # noqa: E402
from hypothesis import strategies as st                       # noqa: E402

from stl_planner import spec as stl                           # noqa: E402

PROPERTY = settings(derandomize=True, max_examples=300, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])
LIMITS = {"velocity": 1.0, "acceleration": 0.5}


def _rest_to_rest(points):
    """Rest-to-rest segments just slow enough for the limits (peak speed 1.875 d/T, peak
    acceleration 5.77 d/T^2 per axis for a minimum-jerk segment)."""
    d = np.abs(np.diff(points, axis=0)).max(axis=1)
    durations = np.maximum(np.maximum(1.875 * d / LIMITS["velocity"],
                                      np.sqrt(5.78 * d / LIMITS["acceleration"])), 0.2) * 1.02
    return RestToRestSpline(points, np.r_[0.0, np.cumsum(durations)])


@st.composite
def formulas(draw, names, depth=0):
    kind = draw(st.sampled_from(["atom", "atom", "and", "or", "F", "G", "U"] if depth < 3 else ["atom"]))
    if kind == "atom":
        return ("!" if draw(st.booleans()) else "") + draw(st.sampled_from(names))
    if kind in ("and", "or"):
        left, right = draw(formulas(names, depth + 1)), draw(formulas(names, depth + 1))
        return f"({left} {'&' if kind == 'and' else '|'} {right})"
    a = draw(st.sampled_from([0.0, 0.3, 1.0, 2.5]))
    b = a + draw(st.sampled_from([0.4, 1.3, 3.0, 6.0]))
    if kind == "U":
        return f"({draw(formulas(names, depth + 1))} U[{a:g},{b:g}] {draw(formulas(names, depth + 1))})"
    return f"{kind}[{a:g},{b:g}] {draw(formulas(names, depth + 1))}"


@st.composite
def satisfied_missions(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    points = np.r_[[[5.0, 5.0]], rng.uniform(1, 9, size=(draw(st.integers(1, 4)), 2))]
    trajectory = _rest_to_rest(points)
    names = ["A", "B", "C"]
    regions = {}
    for name in names:        # each box around where the trajectory is at some moment
        centre = trajectory(np.array([rng.uniform(0, trajectory.t_end)]))[0] + rng.normal(0, 0.3, 2)
        half = rng.uniform(0.05, 0.6, 2)
        lo, hi = np.clip(centre - half, 0, 10), np.clip(centre + half, 0, 10)
        regions[name] = {"min": lo.tolist(), "max": np.maximum(hi, lo + 0.05).tolist()}
    formula = stl.parse(draw(formulas(names)))
    # the certificate reads any formula (the planner's fragment is narrower: mission files
    # refuse, say, three nested time operators), so the mission is loaded with a plain one
    mission = mission_from_dict({"name": "random", "horizon": max(1.0, stl.time_bound(formula), trajectory.t_end),
                                 "start": [5.0, 5.0], "workspace": {"min": [0, 0], "max": [10, 10]},
                                 "limits": LIMITS, "regions": regions, "spec": "F[0,1] A"})
    return dataclasses.replace(mission, formula=formula, spec_text=str(formula)), trajectory


@PROPERTY
@given(satisfied_missions(), st.sampled_from([1.0, 0.5]))
def test_any_trajectory_the_monitor_accepts_is_a_point_of_the_relaxation(case, dt):
    mission, trajectory = case
    vmax, amax = trajectory.max_abs_derivatives(dt=0.005)
    assert np.all(vmax <= LIMITS["velocity"]) and np.all(amax <= LIMITS["acceleration"])
    satisfied = robustness(mission.formula, trajectory, mission.regions, dt=0.001) > 0
    event("satisfied" if satisfied else "not satisfied (nothing to check)")
    if satisfied:
        assert _pinned_is_feasible(mission, trajectory, dt), mission.spec_text
