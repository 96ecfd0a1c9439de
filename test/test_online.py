"""Online replanning without ROS: settling conjuncts, shifting, dropping bad replans."""
from pathlib import Path

import numpy as np
import pytest

from stl_planner.mission import load_mission, mission_from_dict, missions_dir
from stl_planner.online import OnlineReplanner
from stl_planner.planner import options_for
from stl_planner.robustness import SampledTrajectory, robustness_bounds
from stl_planner import spec as stl

SHORT = Path(__file__).parent / "data" / "short_mission.yaml"


def test_robustness_bounds_decide_only_what_the_past_decides():
    m = load_mission(SHORT)
    visit = SampledTrajectory([0, 2, 4], [[-1, -1], [0, -1], [0, -1]])      # in A at t = 2..4
    A = stl.parse("F[0,10] A")
    worst, best = robustness_bounds(A, visit, m.regions, t_now=4.0)
    assert worst == pytest.approx(0.3) and best == np.inf                   # visited; could stay
    worst, best = robustness_bounds(A, visit, m.regions, t_now=1.0)
    assert worst < 0 and best == np.inf                                      # not decided yet
    away = SampledTrajectory([0, 11], [[-1, -1], [-1, -1]])
    assert robustness_bounds(A, away, m.regions, t_now=11.0)[1] < 0          # deadline passed
    worst, best = robustness_bounds(stl.parse("G[0,24] !O"), visit, m.regions, t_now=4.0)
    assert worst == -np.inf and best > 0                                     # open until 24 s


def test_replanning_follows_a_vehicle_along_its_plan():
    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=1.0)
    first = online.replan(0.0, m.start)
    assert first.accepted and first.reason == "first plan" and first.predicted_robustness > 0
    spline = first.plan.make_spline()
    for t in np.arange(0.1, 6.0, 0.1):            # fly the plan perfectly
        online.observe(t, spline(t)[0])
    r = online.replan(6.0, spline(6.0)[0])
    assert r.accepted and r.predicted_robustness > 0
    assert r.plan.times[0] == pytest.approx(6.0) and np.allclose(r.plan.control_points[0], spline(6.0)[0])
    assert "F[0,10] A" in r.settled and r.settled["F[0,10] A"] == "satisfied"
    assert "F[0,10] A" not in r.remaining and "F[0,24] B" in r.remaining
    assert online.done.tolist() == [1.0, 0.0]


def test_a_replan_that_fails_or_is_late_keeps_the_old_plan(monkeypatch):
    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=1.0)
    current = online.replan(0.0, m.start).plan
    real = online.planner.solve

    def failing(*args, **kwargs):
        plan = real(*args, **kwargs)
        plan.status = "Infeasible_Problem_Detected"
        return plan

    monkeypatch.setattr(online.planner, "solve", failing)
    r = online.replan(0.2, m.start)
    assert not r.accepted and "Infeasible" in r.reason and online.current is current
    monkeypatch.setattr(online.planner, "solve", real)
    online.deadline = 0.0
    r = online.replan(0.4, m.start)
    assert not r.accepted and "deadline" in r.reason and online.current is current


def test_a_satisfying_replan_far_less_robust_than_the_current_plan_is_dropped(monkeypatch):
    """Every satisfying replan was taken, however much less robust than the current plan flown
    on: stlpy_either_or's predicted robustness sank 0.186 -> 0.009 from replan to replan (flown
    0.015 m; 0.304 m now). A replan within ACCEPT_TOLERANCE_M of the current plan is taken."""
    from stl_planner.online import ACCEPT_TOLERANCE_M

    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=10.0)
    current = online.replan(0.0, m.start).plan
    predicted = {"current": 0.25, "new": 0.20}
    monkeypatch.setattr(online, "predicted_robustness",
                        lambda plan, now: predicted["current" if plan is current else "new"])
    r = online.replan(0.2, m.start)
    assert not r.accepted and "worse than the current plan (0.200 < 0.250)" in r.reason
    assert online.current is current
    predicted["new"] = 0.25 - 0.5 * ACCEPT_TOLERANCE_M
    r = online.replan(0.4, m.start)
    assert r.accepted and online.current is r.plan and online.current_robustness == predicted["new"]


def test_the_accept_tolerance_is_spent_once_not_at_every_replan(monkeypatch):
    """Each replan of many_target_25 came out up to 5 mm below the one before, within the tolerance
    of the current plan, and was taken: 0.294 -> 0.276 over eight replans. What the replans taken
    below the current plan gave up adds up, until one is taken at least as robust."""
    from stl_planner.online import ACCEPT_TOLERANCE_M

    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=10.0)
    first = online.replan(0.0, m.start)
    assert first.accepted
    predicted, plans = {id(first.plan): 0.25}, [first.plan]     # (plans: kept, so ids stay theirs)
    step = 0.8 * ACCEPT_TOLERANCE_M

    def robustness_of(plan, now):         # the current plan keeps its value; a new one: 4 mm less
        if id(plan) not in predicted:
            predicted[id(plan)] = online.current_robustness - step
            plans.append(plan)
        return predicted[id(plan)]

    monkeypatch.setattr(online, "predicted_robustness", robustness_of)
    online.current_robustness = 0.25
    taken = [online.replan(0.2 * k, m.start).accepted for k in range(1, 6)]
    assert taken == [True, False, False, False, False]
    assert online.current_robustness == pytest.approx(0.25 - step)
    # a replan at least as robust as the current plan is taken, and the budget is whole again
    monkeypatch.setattr(online, "predicted_robustness",
                        lambda plan, now: 0.25 if plan is not online.current else online.current_robustness)
    assert online.replan(1.2, m.start).accepted and online.tolerance_spent == 0.0


def test_passed_control_points_are_dropped_from_the_warm_start():
    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=1.0)
    plan = online.replan(0.0, m.start).plan
    x = online.planner.shifted(plan, 2)
    Q = x[:(online.planner.N - 1) * 2].reshape(-1, 2)
    assert np.allclose(Q[:-2], plan.control_points[3:]) and np.allclose(Q[-2:], plan.control_points[-1])


def test_a_warm_plan_that_stops_satisfying_falls_back_to_the_first_stage(monkeypatch):
    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=10.0)
    assert online.replan(0.0, m.start).accepted
    calls = []
    solve = online.planner.solve

    def recording(**kwargs):
        plan = solve(**kwargs)
        plan.fresh = kwargs.get("warm") is None and kwargs.get("x0") is None
        calls.append(plan.fresh)
        return plan

    monkeypatch.setattr(online.planner, "solve", recording)
    # pretend the warm plan (and the current one) no longer satisfy; a fresh one does
    monkeypatch.setattr(online, "predicted_robustness",
                        lambda plan, now: 0.2 if getattr(plan, "fresh", False) else -0.5)
    r = online.replan(0.2, m.start)
    assert calls == [False, True]
    assert r.accepted and r.plan.fresh and r.predicted_robustness == pytest.approx(0.2)


def test_a_late_first_plan_is_taken_a_late_replan_is_not():
    """With no plan yet the vehicle holds its start, and a plan that missed the deadline is
    still the only one there is (three vehicles' first plans all missed 100 ms on a loaded
    machine and none of them ever flew); once there is a plan, a late one is dropped."""
    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=0.0)
    first = online.replan(0.0, m.start)
    assert first.accepted and "late" in first.reason and online.current is first.plan
    second = online.replan(0.2, m.start)
    assert not second.accepted and "deadline" in second.reason and online.current is first.plan


def test_the_solve_deadline_is_measured_on_the_clock_the_replanner_is_given():
    """planner_node's solve_deadline_clock: a replan is judged late by the clock given (its ROS
    clock, which stands still during a lockstep replan), while the solve time it reports is
    always wall time."""
    m = load_mission(Path(__file__).parent.parent / "config" / "missions" / "many_target_2d.yaml")
    start = np.asarray(m.start, float)
    seconds = iter(range(0, 1000, 10))             # 10 s pass on this clock at every reading
    rushed = OnlineReplanner(m, options_for(m), solve_deadline_s=1.0, clock=lambda: float(next(seconds)))
    rushed.observe(0.0, start)
    assert rushed.replan(0.0, start).accepted                 # a first plan is taken late
    rushed.observe(0.2, start)
    late = rushed.replan(0.2, start)
    assert not late.accepted and "missed the 1000 ms deadline" in late.reason

    still = OnlineReplanner(m, options_for(m), solve_deadline_s=1e-9, clock=lambda: 0.0)
    still.observe(0.0, start)
    assert still.replan(0.0, start).accepted
    still.observe(0.2, start)
    second = still.replan(0.2, start)
    assert second.accepted and second.solve_time > 1e-9       # wall time, reported as such


def test_hermite_timing_replans_follow_a_vehicle_along_its_plan():
    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m, timing="hermite"), solve_deadline_s=1.0)
    first = online.replan(0.0, m.start)
    assert first.accepted and first.plan.spline == "hermite"
    spline = first.plan.make_spline()
    for t in np.arange(0.1, 6.0, 0.1):
        online.observe(t, spline(t)[0])
    p, v, _ = spline.evaluate([6.0])
    r = online.replan(6.0, p[0])
    assert r.accepted and r.predicted_robustness > 0
    assert np.allclose(r.plan.control_points[0], p[0]) and np.allclose(r.plan.tangents[0], v[0], atol=1e-6)


def test_a_replan_past_flown_points_is_solved_warm_from_the_shifted_plan():
    """Past a control point the shifted plan starts the warm solver (small barrier parameter,
    no multipliers): here 15 IPOPT iterations, where a cold start from it took 43 (and 3
    against 13-33 on many_target_3d in lockstep)."""
    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=10.0)
    first = online.replan(0.0, m.start).plan
    spline = first.make_spline()
    t = 6.5                                  # two control points flown, A visited
    assert first.times[2] < t < first.times[3]
    for s in np.arange(0.1, t, 0.1):
        online.observe(s, spline(s)[0])
    r = online.replan(t, spline(t)[0])
    assert r.accepted and r.predicted_robustness > 0 and r.settled == {"F[0,10] A": "satisfied"}
    assert r.plan.warm_started and r.plan.iterations < 30, r.plan.iterations


def _either_or():
    from stl_planner.mission import resolve_mission
    return load_mission(resolve_mission("stlpy_either_or"))


def test_the_first_online_plan_is_a_verified_cold_solve():
    """Unverified, the first online solve polished only the first-stage candidate that comes
    first, and took its first feasible iterate: stlpy_either_or flew from a plan at -0.79
    with planner_node's default deadline margin of 2 s. The first plan is now stl-bench's cold
    solve: every candidate and fallback until one satisfies the formula. It is this planner's
    own NLP's (no refinement online), so the next replan can start from it."""
    m = _either_or()
    online = OnlineReplanner(m, options_for(m, deadline_margin_s=2.0), solve_deadline_s=10.0)
    first = online.replan(0.0, m.start)
    assert first.accepted and first.predicted_robustness > 0, first.predicted_robustness
    assert online.planner.owns(first.plan) and not first.plan.refined


def test_replans_along_a_plan_that_starts_from_rest_keep_its_arrival_time():
    """The first duration of a replan had a floor, 1.5x the distance to the next control point
    over the speed limit: meant for a segment between cruising neighbours, it stretched
    stlpy_either_or's first segment, which starts from rest (4.1 -> 4.5 s), every later visit
    came late, and each replan from there failed the formula (worse than the current plan).
    Free timing's NLP holds the limits itself; the floor is for fixed durations only."""
    m = _either_or()
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=10.0)
    spline = online.replan(0.0, m.start).plan.make_spline()
    accepted = 0
    for t in np.arange(0.2, 2.01, 0.2):
        for s in np.arange(t - 0.15, t + 1e-9, 0.05):
            online.observe(float(s), spline(float(s))[0])
        r = online.replan(float(t), spline(float(t))[0])
        assert r.plan.ok, r.reason
        if r.accepted:
            accepted += 1
            spline = r.plan.make_spline()
    assert accepted == 10 and r.predicted_robustness > 0


def test_a_current_plan_of_another_nlp_is_not_shifted_into_this_one():
    """Now that the first plan may come from a fallback (more points, or free tangents), its
    iterate belongs to another NLP: shifted as if it were this planner's, it was the wrong
    length (free tangents add variables). A replan then starts from the planner's own guess."""
    m = load_mission(SHORT)
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=10.0)
    key, options = online.planner._free_tangents()
    foreign = online.planner._fallback(key, options).solve()
    assert foreign.ok and not online.planner.owns(foreign)
    online.current, online.current_robustness = foreign, online.predicted_robustness(foreign, 0.0)
    spline = foreign.make_spline()
    now = float(foreign.times[1]) + 0.5          # a control point passed: the shifted path
    for s in np.arange(0.05, now + 1e-9, 0.05):
        online.observe(float(s), spline(float(s))[0])
    r = online.replan(now, spline(now)[0])
    assert r.plan.ok and not r.plan.warm_started, r.reason


def test_replans_go_on_with_the_fallback_whose_plan_came_first():
    """stlpy_door_puzzle_30: only the free-tangent fallback satisfies it, so the first plan is
    that planner's; the replans after it are that planner's too, warm-started from the plan
    (from the root planner's own guess, each one failed and was dropped)."""
    from stl_planner.mission import resolve_mission

    m = load_mission(resolve_mission("stlpy_door_puzzle_30"))
    online = OnlineReplanner(m, options_for(m), solve_deadline_s=30.0)
    first = online.replan(0.0, m.start)
    assert first.accepted and first.predicted_robustness > 0
    assert online.planner is not online.root and online.planner.owns(first.plan)
    spline = first.plan.make_spline()
    for s in np.arange(0.05, 0.41, 0.05):
        online.observe(float(s), spline(float(s))[0])
    r = online.replan(0.4, spline(0.4)[0])
    assert r.accepted and r.plan.warm_started and r.predicted_robustness > 0, r.reason


def _record_verify(planner) -> list:
    """The `verify` argument of each of the planner's solves from now on, in a list."""
    calls, real = [], planner.solve

    def solve(*args, **kwargs):
        calls.append(kwargs.get("verify"))
        return real(*args, **kwargs)

    planner.solve = solve
    return calls


def test_a_first_plan_that_the_deadline_margin_makes_unsatisfiable_is_planned_without_it():
    """stlpy_door_puzzle_30 with planner_node's default 2 s deadline margin: no candidate nor
    fallback satisfies it (the puzzle needs more than 28 s). The first plan missed the formula
    and was flown (-0.31 flown, lockstep). Now the first plan is solved again without the
    margin, satisfies the formula, and the replans go on with that planner, unverified.
    (Before that, every replan ran the whole verified solve again: it still runs once per
    planner.)"""
    from stl_planner.mission import resolve_mission

    m = load_mission(resolve_mission("stlpy_door_puzzle_30"))
    online = OnlineReplanner(m, options_for(m, deadline_margin_s=2.0), solve_deadline_s=60.0)
    first = online.replan(0.0, m.start)
    assert first.accepted and first.plan.ok and first.predicted_robustness > 0, first.reason
    assert "without the 2 s deadline margin" in first.reason
    assert online.root.opt.deadline_margin_s == 0.0 and online.planner.planner_of(first.plan) is not None
    calls = _record_verify(online.planner)
    assert online.replan(0.2, m.start).plan.ok
    assert calls and not any(calls)


def test_a_mission_proved_infeasible_is_not_planned_again_without_the_margin(monkeypatch):
    """The proof (a refusal, or stl-certify's relaxation) is about the mission's own deadlines:
    solving it again without the margin cannot help, and cost a second verified solve."""
    from stl_planner import online as online_module
    from stl_planner.mission import resolve_mission

    m = load_mission(resolve_mission("stlpy_stepping_stones"))
    online = OnlineReplanner(m, options_for(m, deadline_margin_s=2.0), solve_deadline_s=60.0)
    monkeypatch.setattr(online_module, "SplinePlanner", lambda *a, **k: pytest.fail("planned again"))
    first = online.replan(0.0, m.start)
    assert not first.accepted and "infeasible" in first.reason
    assert online.root.opt.deadline_margin_s == 2.0


def test_a_first_plan_that_misses_the_formula_without_a_margin_is_flown():
    """A feasible first plan that misses the formula (the margin is not the reason: there is
    none) is taken, as an unverified one always was, and the verified solve runs once."""
    m = mission_from_dict({
        "name": "far", "horizon": 6, "start": [0, 0], "workspace": {"min": [-1, -1], "max": [9, 1]},
        "limits": {"velocity": 1.0, "acceleration": 0.5},
        "regions": {"A": {"min": [7, -0.5], "max": [8, 0.5]}}, "spec": "F[0,6] A"})
    online = OnlineReplanner(m, options_for(m, certify_failures=False), solve_deadline_s=60.0)
    calls = _record_verify(online.root)
    first = online.replan(0.0, m.start)
    assert first.accepted and first.reason == "first plan" and first.plan.status == "not_satisfying"
    online.replan(0.2, m.start)
    assert calls[0] is True and calls.count(True) == 1


def test_the_flown_path_keeps_every_later_observation_past_its_first_arrays():
    """OnlineReplanner.observe keeps positions in arrays that grow as the flight does (more
    than their first 256 rows here); a time not after the last one is ignored, and a
    trajectory taken earlier does not change when more is observed."""
    m = load_mission(missions_dir() / "many_target_50.yaml")
    online = OnlineReplanner(m, options_for(m))
    assert online.flown() is None
    times = np.arange(600) * 0.01
    for t in times:
        online.observe(float(t), [t, -t, 7.0][:m.dim])
        online.observe(float(t) - 0.005, [99.0, 99.0, 99.0][:m.dim])      # out of order: ignored
    early = online.flown()
    online.observe(6.5, np.full(m.dim, 3.0))
    assert np.array_equal(early.times, times) and np.array_equal(early.positions[:, 0], times)
    late = online.flown()
    assert late.times[-1] == 6.5 and np.allclose(late(np.array([6.5])), 3.0)
    assert np.allclose(late(times[::50])[:, :2], np.stack([times[::50], -times[::50]], axis=1))
