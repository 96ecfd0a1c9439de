"""One fast solve per scenario, judged by exact robustness of the dense spline (not the solver)."""
import time

import numpy as np
import pytest

from stl_planner.bench import THESIS
from stl_planner.mission import load_mission, mission_from_dict, missions_dir
from stl_planner.planner import PlannerOptions, SplinePlanner, options_for
from stl_planner.robustness import robustness
from stl_planner.splines import CatmullRomSpline, HermiteSpline, RestToRestSpline

SCENARIOS = ["two_target_25", "two_target_50", "many_target_50", "timed_delivery",
             "persistent_surveillance"]


def mission(name):
    return load_mission(missions_dir() / f"{name}.yaml")


def check_plan(m, plan, spline_cls):
    assert plan.ok, plan.status
    assert plan.control_points.shape == (len(plan.times), m.dim)
    assert np.allclose(plan.control_points[0], m.start)
    # rebuild the spline from the arrays alone (and its end velocities) and re-check it independently
    boundary = {} if plan.start_velocity is None else dict(start_velocity=plan.start_velocity,
                                                           end_velocity=plan.end_velocity)
    spline = spline_cls(plan.control_points, plan.times, **boundary)
    rho = robustness(m.formula, spline, m.regions, dt=0.005)
    assert rho > 0
    assert rho == pytest.approx(plan.robustness, abs=0.01)
    assert np.all(plan.control_points >= m.workspace.lo - 1e-9)
    assert np.all(plan.control_points <= m.workspace.hi + 1e-9)


# centripetal timing's exact robustness at the thesis's N (README "Benchmarks", the thesis's tables; issue 9 keeps them)
CENTRIPETAL_RHO = {"two_target_25": 0.230, "two_target_50": 0.300, "many_target_50": 0.299,
                   "timed_delivery": 0.299, "persistent_surveillance": 0.300}


@pytest.mark.parametrize("name", SCENARIOS)
def test_catmull_rom_robust_centripetal_as_in_the_thesis(name):
    """Also at its robustness of before: two_target T=50's first oracle used up its 60
    iterations at 0.232 once the Hessian's last bits moved, and that plan was kept."""
    m = mission(name)
    plan = SplinePlanner(m, PlannerOptions(N=THESIS[(name, "catmull_rom")].N, timing="centripetal")).solve()
    check_plan(m, plan, CatmullRomSpline)
    assert plan.smooth_robustness > 0
    assert plan.robustness >= CENTRIPETAL_RHO[name] - 0.001


@pytest.mark.parametrize("name", SCENARIOS)
def test_catmull_rom_robust_free_timing_automatic_N(name):
    m = mission(name)
    plan = SplinePlanner(m, PlannerOptions()).solve()
    check_plan(m, plan, CatmullRomSpline)
    assert _limits_hold(m, plan)[0]


@pytest.mark.parametrize("name", ["two_target_25", "many_target_50", "persistent_surveillance"])
def test_rest_to_rest_robust_respects_dynamic_limits(name):
    m = mission(name)
    plan = SplinePlanner(m, PlannerOptions(spline="rest_to_rest",
                                           N=THESIS[(name, "rest_to_rest")].N)).solve()
    check_plan(m, plan, RestToRestSpline)
    v, a = plan.make_spline().max_abs_derivatives(dt=0.002)
    assert np.all(v <= m.limits.velocity * 1.001) and np.all(a <= m.limits.acceleration * 1.001)


@pytest.mark.parametrize("spline", ["catmull_rom", "rest_to_rest"])
def test_boolean_mode_reaches_epsilon(spline):
    m = mission("timed_delivery")
    planner = SplinePlanner(m, PlannerOptions(spline=spline, mode="boolean",
                                              N=THESIS[("timed_delivery", spline)].N))
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0
    assert planner.epsilon > 0


def test_safety_hulls_clear_the_obstacle():
    m = mission("two_target_25")
    plan = SplinePlanner(m, PlannerOptions(N=7)).solve()
    t = np.linspace(0, 25, 5001)
    pts = plan.make_spline()(t)
    O = m.region("O")
    inside = np.all((pts > O.lo) & (pts < O.hi), axis=1)
    assert not inside.any()


def test_warm_start_after_moving_the_start():
    m = mission("many_target_50")
    # (not refined: with refinement the first plan is the first stage's own start, unpolished)
    planner = SplinePlanner(m, PlannerOptions(N=9, refine=False))
    first = planner.solve()
    assert first.iterations > 0
    again = planner.solve(start=m.start + [0.05, 0.0], warm=first)
    assert again.warm_started and again.ok and again.robustness > 0
    assert np.allclose(again.control_points[0], m.start + [0.05, 0.0])
    assert again.iterations <= first.iterations


def test_replan_at_a_later_time_shifts_the_time_stamps():
    m = mission("many_target_50")
    planner = SplinePlanner(m, PlannerOptions(N=9))
    plan = planner.solve(t0=3.0)
    assert plan.times[0] == pytest.approx(3.0)


def test_3d_mission():
    data = {"name": "cube", "horizon": 30, "start": [0.2, 0.2, 0.5],
            "workspace": {"min": [0, 0, 0.3], "max": [2, 2, 1.2]},
            "limits": {"velocity": 0.5, "acceleration": 0.25},
            "regions": {"A": {"min": [1.4, 1.4, 0.8], "max": [1.8, 1.8, 1.1]},
                        "B": {"min": [0.2, 1.4, 0.4], "max": [0.6, 1.8, 0.7]},
                        "O": {"min": [0.8, 0.8, 0.3], "max": [1.2, 1.2, 1.2]}},
            "spec": "F[0,30] A & F[0,30] B & G[0,30] !O"}
    m = mission_from_dict(data)
    plan = SplinePlanner(m, PlannerOptions(N=7)).solve()
    check_plan(m, plan, CatmullRomSpline)


def test_impossible_mission_reports_instead_of_raising():
    # the goal is 2.8 m away but must be reached within 1 s
    data = {"name": "rush", "horizon": 10, "start": [0.1, 0.1],
            "workspace": {"min": [0, 0], "max": [3, 3]},
            "limits": {"velocity": 0.5, "acceleration": 0.25},
            "regions": {"G": {"min": [2.5, 2.5], "max": [2.9, 2.9]}},
            "spec": "F[0,1] G"}
    m = mission_from_dict(data)
    for spline in ("catmull_rom", "rest_to_rest"):
        for mode in ("robust", "boolean"):
            plan = SplinePlanner(m, PlannerOptions(N=4, spline=spline, mode=mode)).solve()
            assert not plan.ok and not plan.satisfied
            # (the failed solve's relaxation proves it: stl_planner.certificate)
            assert plan.status.startswith("infeasible: no trajectory satisfies rush"), plan.status


def test_relaxed_robustness_drops_only_the_avoidance():
    m = mission("timed_delivery")
    planner = SplinePlanner(m, PlannerOptions(N=8))
    assert [t.kind for t in planner.avoid] == ["G"]
    assert "!O" not in str(planner.rest_formula)
    plan = planner.solve()
    assert plan.relaxed_robustness >= plan.robustness - 1e-12


def _limits_hold(m, plan, tolerance=1e-3):
    v, a = plan.make_spline().max_abs_derivatives(dt=0.002)
    return (np.all(v <= m.limits.velocity * (1 + tolerance)) and
            np.all(a <= m.limits.acceleration * (1 + tolerance))), (v, a)


@pytest.mark.parametrize("name", ["two_target_50", "many_target_50", "timed_delivery"])
def test_free_timing_keeps_every_plan_within_the_limits(name):
    m = mission(name)
    plan = SplinePlanner(m, PlannerOptions(N=THESIS[(name, "catmull_rom")].N, timing="free")).solve()
    assert plan.timing == "free"
    ok, (v, a) = _limits_hold(m, plan)
    assert ok, (v, a)
    assert plan.robustness > 0


def test_free_timing_hulls_contain_their_segments():
    m = mission("timed_delivery")
    plan = SplinePlanner(m, PlannerOptions(N=8, timing="free")).solve()
    _assert_segments_inside_their_hulls(plan.make_spline())


@pytest.mark.parametrize("name, by_the_twin", [("stlpy_narrow_passage", False), ("obstacle_field:3347202264", True),
                                               ("obstacle_field:1761164874", True)])
def test_a_plan_stays_near_the_workspace_between_its_control_points(name, by_the_twin, monkeypatch):
    """The control points are bounded by the workspace, the spline between them was not: the
    cold plans of stlpy_narrow_passage and the random sequenced:954163146 swung 0.265 and 0.553 m
    out of it (the door puzzle T=30 0.54 m, and mpc_node refused that reference, 0.5 m beyond
    its workspace). Such a plan is solved again by the planner's contained twin, whose Bezier
    polygons are held in the workspace, starting from the plan with its multipliers (without
    them IPOPT wandered off: sequenced:2111157612, 300 iterations and a cold solve after).
    Since first-stage starts are refined with the probing oracle, stlpy_narrow_passage's plan
    stays within WORKSPACE_TOLERANCE_M of it without the twin; the others need it (by_the_twin;
    sequenced:954163146 no longer does since a start that breaks the limits is refined first,
    obstacle_field:3347202264 does instead)."""
    from stl_planner.planner import WORKSPACE_TOLERANCE_M
    from stl_planner.random_missions import generate

    if ":" in name:
        family, seed = name.split(":")
        m = generate(family, int(seed)).mission
    else:
        m = mission(name)
    planner = SplinePlanner(m, options_for(m))
    contained_starts = []
    real_run = SplinePlanner._run

    def run(self, solver, p, args, *rest, **kwargs):
        if self.opt.contained:
            contained_starts.append(args.get("lam_g0"))
        return real_run(self, solver, p, args, *rest, **kwargs)

    monkeypatch.setattr(SplinePlanner, "_run", run)
    plan = planner.solve()
    if by_the_twin:
        assert contained_starts and contained_starts[0] is not None and np.any(contained_starts[0])
    assert plan.ok and planner.workspace_excess(plan) <= WORKSPACE_TOLERANCE_M
    spline = plan.make_spline()
    samples = spline(np.linspace(plan.times[0], plan.times[-1], 20001))
    owner = planner.planner_of(plan)
    assert owner is not None
    out = 0.01 if owner.opt.contained else WORKSPACE_TOLERANCE_M     # (its Bezier polygons are inside)
    assert np.all(samples >= m.workspace.lo - out) and np.all(samples <= m.workspace.hi + out)
    assert owner.opt.contained or not by_the_twin
    _assert_segments_inside_their_hulls(spline)


def _assert_segments_inside_their_hulls(spline):
    """Every segment, sampled densely, within the bounding box of its segment hull."""
    hulls = spline.segment_hulls()
    for i in range(len(spline.times) - 1):
        pts = spline(np.linspace(spline.times[i], spline.times[i + 1], 101))
        assert np.all(pts >= hulls[i].min(axis=0) - 1e-9) and np.all(pts <= hulls[i].max(axis=0) + 1e-9)


def test_first_stage_routes_out_of_a_trap():
    """The goal lies behind a U-shaped wall that opens towards the start: the straight line and
    its corner detours lead into the U; the visibility graph goes around it."""
    m = mission_from_dict({
        "name": "trap", "horizon": 40, "start": [3.5, 5], "workspace": {"min": [0, 0], "max": [10, 10]},
        "limits": {"velocity": 1.0, "acceleration": 0.5},
        "regions": {"W": {"min": [5, 2], "max": [6, 8]}, "N": {"min": [2, 7.5], "max": [6, 8]},
                    "S": {"min": [2, 2], "max": [6, 2.5]}, "G": {"min": [8, 4.5], "max": [9, 5.5]}},
        "spec": "F[0,40] G & G[0,40] (!W & !N & !S)"})
    plan = SplinePlanner(m, PlannerOptions()).solve()
    assert plan.ok and plan.robustness > 0, plan.status


def test_automatic_N_grows_with_the_tour():
    small = SplinePlanner(mission("two_target_25"), PlannerOptions())
    large = SplinePlanner(mission("many_target_50"), PlannerOptions())
    assert 4 <= small.N <= large.N


def test_the_missions_timing_hint_is_used_unless_overridden():
    from stl_planner.planner import options_for

    m = mission_from_dict({**mission("timed_delivery").to_dict(), "planner": {"N": 8, "timing": "centripetal"}})
    assert options_for(m).timing == "centripetal"
    assert options_for(m, timing="free").timing == "free"
    assert options_for(m, timing=None).timing == "centripetal"


def test_an_interrupted_solve_is_never_ok_even_with_a_feasible_iterate():
    m = mission("many_target_50")
    planner = SplinePlanner(m, PlannerOptions(N=9))
    good = planner.solve()
    assert good.ok
    p = planner._params(m.start, 0.0)
    x = good._warm["x"]
    interrupted = planner._plan_from(x, p, "User_Requested_Stop", 3, 0.01, False)
    assert not interrupted.ok and interrupted.status == "User_Requested_Stop"
    assert planner._plan_from(x, p, "Maximum_Iterations_Exceeded", 300, 0.01, False).ok


def test_no_cold_fallback_once_the_warm_solve_used_half_the_wall_time(monkeypatch):
    m = mission("many_target_50")
    # (not refined: a satisfying first-stage start would be refined, not polished by a cold solve)
    planner = SplinePlanner(m, PlannerOptions(N=9, max_wall_time_s=0.1, refine=False))
    first = planner.solve()
    calls = []
    real = planner._run

    def slow_failing_warm(solver, *args, **kwargs):
        calls.append("warm" if solver is planner._warm else "cold")
        plan = real(solver, *args, **kwargs)
        if solver is planner._warm:          # a warm solve that failed after 80 ms of 100
            plan.status, plan.solve_time = "Maximum_WallTime_Exceeded", 0.08
        return plan

    monkeypatch.setattr(planner, "_run", slow_failing_warm)
    plan = planner.solve(start=m.start + 0.05, warm=first, verify=False)     # (a replan's)
    assert calls == ["warm"] and not plan.ok
    # a verified solve has no wall-time budget (the first plan's, or the solve that keeps a plan
    # inside the workspace: stopped here, the door puzzle T=30's first reference went out by
    # 0.53 m in real time and mpc_node refused it)
    calls.clear()
    plan = planner.solve(start=m.start + 0.05, warm=first, verify=True)
    assert calls[:2] == ["warm", "cold"] and plan.ok


def test_a_verified_solve_has_no_wall_time_limit_and_a_replan_keeps_it():
    """planner_node's IPOPT max_wall_time (its replan deadline: 0.1 s in real time) bounded the
    first plan's verified cold solves too: every candidate of the door puzzle T=30 stopped at
    it. A verified solve's cold solvers have none; a replan's keep it."""
    m = mission("many_target_50")
    planner = SplinePlanner(m, PlannerOptions(N=9, max_wall_time_s=1e-6))
    first = planner.solve()
    assert first.ok and first.solver_status != "Maximum_WallTime_Exceeded", first.status
    replan = planner.solve(start=m.start + 0.05, x0=first._warm["x"], verify=False)
    assert replan.solver_status == "Maximum_WallTime_Exceeded"


def test_a_plan_from_a_later_time_is_judged_in_absolute_mission_time():
    """solve(t0 > 0, verify=True) judged the formula from t0 while the NLP encodes absolute
    mission time: every deadline was shifted by t0."""
    m = mission("timed_delivery")
    plan = SplinePlanner(m, PlannerOptions(N=8, timing="centripetal")).solve(t0=15.0)
    expected = robustness(m.formula, plan.make_spline(), m.regions, 0.0)
    shifted = robustness(m.formula, plan.make_spline(), m.regions, 15.0)
    assert plan.robustness == pytest.approx(expected) and expected != pytest.approx(shifted)


def test_cold_solve_goes_on_to_the_next_barrier_oracle_when_the_first_fails(monkeypatch):
    """Either-or (T = 20) ran into the 300-iteration limit with IPOPT's default barrier oracle;
    a cold solve now tries COLD_ORACLES in turn until the plan is ok. (Either-or's first start
    is now one the first oracle solves; obstacle_field:1155119200's, N = 5, the first oracle
    ends at its cap at rho -1.43, and probing solves in 20 iterations.)"""
    from stl_planner.random_missions import generate

    m = generate("obstacle_field", 1155119200).mission
    planner = SplinePlanner(m, options_for(m, refine=False))      # (its start is polished then)
    runs = _recorded_runs(monkeypatch, planner)
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0
    used = [(planner._colds.index(solver), ok) for solver, ok in runs]
    assert used[0] == (0, False) and (1, True) in used


def _recorded_runs(monkeypatch, planner=None) -> list:
    """(solver, plan ok) of every NLP solve the planner runs from now on, in order; without a
    planner, of every planner (the refiner, fallbacks and twins too)."""
    runs = []
    if planner is None:
        real_method = SplinePlanner._run

        def record_any(self, solver, *args, **kwargs):
            plan = real_method(self, solver, *args, **kwargs)
            runs.append((solver, plan.ok))
            return plan

        monkeypatch.setattr(SplinePlanner, "_run", record_any)
        return runs
    real = planner._run

    def record(solver, *args, **kwargs):
        plan = real(solver, *args, **kwargs)
        runs.append((solver, plan.ok))
        return plan

    monkeypatch.setattr(planner, "_run", record)
    return runs


def test_a_cold_solve_with_many_control_points_tries_probing_first(monkeypatch):
    """sequenced:1338172841 (N = 14): the first oracle used up its 60 iterations (2-3 ms each
    at this N) before probing solved the same start; from PROBING_FIRST_FROM_N on probing goes
    first, and its first solve is the plan."""
    from stl_planner.planner import PROBING_FIRST_FROM_N, cold_oracles
    from stl_planner.random_missions import generate

    assert [o for o, _ in cold_oracles(PROBING_FIRST_FROM_N - 1)] == ["quality-function", "probing"]
    assert [o for o, _ in cold_oracles(PROBING_FIRST_FROM_N)] == ["probing", "quality-function"]
    m = generate("sequenced", 1338172841).mission
    planner = SplinePlanner(m, options_for(m, refine=False))      # (its start is polished then)
    assert planner.N >= PROBING_FIRST_FROM_N
    runs = _recorded_runs(monkeypatch, planner)
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0
    solver, ok = runs[0]
    assert (solver.name(), ok) == ("stl_cold_probing", True)


def test_extra_ipopt_options_may_ask_for_a_quasi_newton_hessian():
    """PlannerOptions.ipopt is passed to IPOPT; hessian_approximation limited-memory makes no
    exact Hessian function, and building the planner failed when the solvers shared it."""
    m = mission("stlpy_reach_avoid")
    plan = SplinePlanner(m, options_for(m, ipopt={"hessian_approximation": "limited-memory"})).solve()
    assert plan.ok and plan.robustness > 0


@pytest.mark.parametrize("name", ["two_target_50", "timed_delivery", "stlpy_either_or", "stlpy_reach_avoid"])
def test_hermite_timing_plans_are_within_the_limits_and_rebuild_from_their_arrays(name):
    m = mission(name)
    plan = SplinePlanner(m, PlannerOptions(timing="hermite")).solve()
    assert plan.ok and plan.timing == "hermite" and plan.spline == "hermite", plan.status
    ok, (v, a) = _limits_hold(m, plan)
    assert ok, (v, a)
    record = plan.to_dict()
    spline = HermiteSpline(record["control_points"], record["times"], record["tangents"])
    assert np.allclose(spline.tangents[0], 0.0) and np.allclose(spline.tangents[-1], 0.0)   # rest to rest
    assert robustness(m.formula, spline, m.regions, dt=0.005) == pytest.approx(plan.robustness, abs=0.01)
    _assert_segments_inside_their_hulls(spline)


def test_hermite_tangents_are_decision_variables():
    """The solved tangents are not the Catmull-Rom tangents of the solved points (they would be
    if the tangents were not free), and a warm start after passing points shifts them along."""
    m = mission("stlpy_reach_avoid")
    planner = SplinePlanner(m, PlannerOptions(timing="hermite"))
    plan = planner.solve()
    assert plan.ok
    catmull_rom = CatmullRomSpline(plan.control_points, plan.times, start_velocity=plan.tangents[0],
                                   end_velocity=plan.tangents[-1])
    assert not np.allclose(catmull_rom.tangents, plan.tangents, atol=1e-3)
    x = planner.shifted(plan, 1)
    M = x[planner._tangent_slice()].reshape(-1, m.dim)
    assert np.allclose(M[:-1], plan.tangents[2:-1]) and np.allclose(M[-1], 0.0)


@pytest.mark.parametrize("timing", ["free", "hermite"])
def test_an_iterate_just_outside_the_limits_is_slowed_down_into_them(timing):
    """IPOPT may stop (at its iteration cap) with an iterate a little outside the velocity or
    acceleration limits: it is slowed down uniformly into them and judged by the monitor, not
    thrown away (obstacle_field:23806544 failed that way with exact rho 0.31)."""
    m = mission("timed_delivery")
    planner = SplinePlanner(m, PlannerOptions(N=8, timing=timing))
    plan = planner.solve()
    assert plan.ok
    x = plan._warm["x"].copy()
    p, _ = planner._with_reference(planner._params(m.start, 0.0), x)
    tangents, durations = planner._tangent_slice(), planner._duration_slice()
    x[durations] /= 1.03                         # the same path, 3 % too fast
    x[tangents] *= 1.03
    assert planner._violation(x, p) > 1e-3

    class CappedSolver:
        def __call__(self, **args):
            return {"x": x, "lam_x": np.zeros_like(x), "lam_g": np.zeros(planner.n_g)}

        def stats(self):
            return {"return_status": "Maximum_Iterations_Exceeded", "iter_count": 60, "success": False}

    repaired = planner._run(CappedSolver(), p, {})
    assert repaired.ok, repaired.status
    assert repaired.solver_status == "Maximum_Iterations_Exceeded"
    assert _limits_hold(m, repaired)[0]
    assert np.allclose(repaired.control_points, plan.control_points)
    assert repaired.robustness == pytest.approx(plan.robustness, abs=0.02)


def test_a_mission_free_timing_fails_falls_back_to_free_tangents():
    """stlpy_door_puzzle_30 without refinement: free timing fails it at automatic N and at
    N + 3; free tangents at the same N satisfy it. The fallback planners are built once. (Until
    15 December the test's mission was sequenced:4225537697, which the first stage's second
    search now solves without a fallback; with refinement on, the door puzzle's first start is
    refined before any fallback: the next test.)"""
    m = mission("stlpy_door_puzzle_30")
    planner = SplinePlanner(m, options_for(m, refine=False))
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0, plan.status
    assert plan.timing == "hermite" and len(plan.times) == planner.N
    assert set(planner._fallbacks) == {"more points", "free tangents"}
    assert not any(fallback._fallback_options() for fallback in planner._fallbacks.values())
    ok, (v, a) = _limits_hold(m, plan)
    assert ok, (v, a)


def test_a_start_that_satisfies_the_formula_but_breaks_the_limits_is_refined_before_any_polish(monkeypatch):
    """stlpy_door_puzzle_30: the first stage's first tour satisfies the formula (exact rho 0.2)
    but a corner of its Catmull-Rom spline is over the acceleration limit, so it is no plan.
    That start is refined with free tangents, which can slow the corner, and the refinement is
    the plan, within the limits: no fallback (3 more points, then free tangents: 3-10 s here),
    and no cold polish either (both cold polishes of every start fail: refined only after them,
    the plan took 672 ms instead of 135 here)."""
    m = mission("stlpy_door_puzzle_30")
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    first = planner._guesses(p)[0]
    assert planner._satisfying_start(first, p, None, 0.0) is None
    broken = planner._satisfying_start(first, p, None, 0.0, broken_limits=True)
    assert broken is not None and not broken.ok and broken.robustness > 0
    polishes = _recorded_runs(monkeypatch, planner)
    plan = planner.solve()
    assert plan.ok and plan.refined and plan.timing == "hermite", plan.status
    assert set(planner._fallbacks) == {"free tangents"}        # (the refiner), no fallback
    assert polishes == [], _named(polishes)
    ok, (v, a) = _limits_hold(m, plan)
    assert ok, (v, a)


def test_a_refinement_that_loses_most_of_its_starts_margin_gives_way_to_the_next_starts(monkeypatch):
    """stlpy's RandomMultitarget seed 45 (stl_planner.stlpy_missions): the start (5, 2) stands
    0.01 m inside T5_2, and every first-stage tour satisfies the formula (0.498-0.499) but breaks
    the limits. The first tour's dip into T5_2 cannot be flown in time within them: its
    refinement kept 0.012 and was the plan. Now a refinement that keeps less than
    KEPT_OF_BROKEN_START of its start's robustness is set aside and the next start's is tried
    (0.497), no cold polish needed."""
    from stl_planner import stlpy_missions

    m = stlpy_missions.random_multitarget(45)
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    starts = [planner._satisfying_start(g, p, None, 0.0, broken_limits=True) for g in planner._guesses(p)[:2]]
    assert all(s is not None and not s.ok and s.robustness > 0.4 for s in starts)
    polishes = _recorded_runs(monkeypatch, planner)
    plan = planner.solve()
    assert plan.ok and plan.refined and plan.robustness > 0.4, (plan.status, plan.robustness)
    assert polishes == [], _named(polishes)
    ok, (v, a) = _limits_hold(m, plan)
    assert ok, (v, a)


def _named(runs) -> list:
    return [(solver.name(), ok) for solver, ok in runs]


def test_a_start_that_misses_the_formula_is_polished_with_free_tangents_first(monkeypatch):
    """stlpy_reach_avoid: the first stage's tour arrives late (exact rho -2.1); its Catmull-Rom
    polish met the goal's edge at the deadline (39 iterations, 0.006) and the refinement with
    free tangents took 29 more to 0.322, slower than stlpy's smooth solver. Polished on the
    free-tangent NLP from the start, one solve gives the same plan."""
    m = mission("stlpy_reach_avoid")
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    assert planner._satisfying_start(planner._guesses(p)[0], p, None, 0.0, broken_limits=True) is None
    runs = _recorded_runs(monkeypatch)
    plan = planner.solve()
    assert plan.ok and plan.refined and plan.robustness > 0.3, (plan.status, plan.robustness)
    assert _named(runs) == [("stl_cold_quality_function", True)], _named(runs)
    assert plan.timing == "hermite"
    assert _limits_hold(m, plan)[0]


def test_a_satisfying_first_stage_start_is_refined_with_the_probing_oracle(monkeypatch):
    """stlpy_either_or_25: the first stage's start satisfies the formula (0.301) below its
    ceiling; refined warm with IPOPT's default quality-function oracle it took 64 iterations,
    with probing 16, to the same 0.500. That refinement is the plan: no cold solve runs."""
    m = mission("stlpy_either_or_25")
    runs = _recorded_runs(monkeypatch)
    plan = SplinePlanner(m, options_for(m)).solve()
    assert plan.ok and plan.refined and plan.robustness > 0.45, (plan.status, plan.robustness)
    assert _named(runs) == [("stl_warm_probing", True)]


def test_a_start_refinement_that_probing_ends_not_ok_is_tried_with_the_quality_function(monkeypatch):
    """stopover:528999188 (`stl-bench --random 120 --seed 6`): from its satisfying start (0.288)
    the probing refinement ends at -0.496; the cold polishes after it found 0.313 in 0.8 s.
    The quality-function oracle from the same start refines it to 0.325."""
    from stl_planner.random_missions import generate

    m = generate("stopover", 528999188).mission
    runs = _recorded_runs(monkeypatch)
    plan = SplinePlanner(m, options_for(m)).solve()
    assert _named(runs)[:2] == [("stl_warm_probing", False), ("stl_warm", True)]
    assert plan.ok and plan.refined and plan.robustness > 0.32, (plan.status, plan.robustness)


def test_a_twin_solves_its_adopted_plan_with_the_quality_function_first(monkeypatch):
    """stlpy_door_puzzle_30 without refinement: the free-tangent fallback's plan leaves the
    workspace, and its contained twin solves it again from the adopted plan. Solved first with
    the probing oracle, that twin plan was another, whose online replans failed in flight
    (`stl-mission stlpy_door_puzzle_30`: 0.009 m flown, 143 of 150 replans dropped, against
    0.221 m and none): the quality function goes first, probing only if its plan is not ok
    (obstacle_field:2628596262: -0.076, then 0.485 with probing,
    test_a_guess_keeps_its_dwell_start_on_the_clock_its_durations_were_fitted_to)."""
    m = mission("stlpy_door_puzzle_30")
    runs = _recorded_runs(monkeypatch)
    planner = SplinePlanner(m, options_for(m, refine=False))
    plan = planner.solve()
    owner = planner.planner_of(plan)
    assert plan.ok and owner is not None and owner.opt.contained
    named = _named(runs)
    assert named[-1] == ("stl_warm", True) and ("stl_warm_probing", True) not in named


def _corridor(spec):
    """From rest at x = 0: GOAL at x in [3.5, 4.5], a DOOR across the way at [2, 3], the KEY
    behind the start at [-4.5, -3.5]; 1 m/s, 0.5 m/s^2."""
    return mission_from_dict({"name": "corridor", "horizon": 10, "start": [0.0, 0.0],
                              "workspace": {"min": [-5, -1], "max": [5, 1]},
                              "limits": {"velocity": 1.0, "acceleration": 0.5},
                              "regions": {"GOAL": {"min": [3.5, -1], "max": [4.5, 1]},
                                          "DOOR": {"min": [2, -1], "max": [3, 1]},
                                          "KEY": {"min": [-4.5, -1], "max": [-3.5, 1]}},
                              "spec": spec})


@pytest.mark.parametrize("spec", ["F[0,3.5] GOAL", "(!DOOR U[0,10] KEY) & F[0,10] GOAL"])
def test_a_failed_cold_solve_of_a_mission_without_solution_says_infeasible_and_why(spec):
    """3.5 m from rest take more than 3.5 s; the key first makes it 12 m in 10 s. Every
    candidate and fallback fails; the relaxation proves that nothing could do better. Before
    stl-certify the status was "not_satisfying"."""
    m = _corridor(spec)
    plan = SplinePlanner(m, options_for(m)).solve()
    assert not plan.ok
    assert plan.status.startswith("infeasible: no trajectory satisfies corridor: from rest at [0.0, 0.0]")
    assert SplinePlanner(m, options_for(m, certify_failures=False)).solve().status == "not_satisfying"


def test_a_failed_plan_of_a_mission_with_a_solution_keeps_its_status():
    m = _corridor("F[0,10] GOAL")
    planner = SplinePlanner(m, options_for(m))
    failed = planner._failed(m.start, 0.0, "not_satisfying")
    planner._certify_failure(failed, m.start, 0.0, None, None)
    assert failed.status == "not_satisfying"
    # not certified: a solve that starts moving, or later than t = 0 (online replans are not
    # verified, so they never get here)
    infeasible = _corridor("F[0,3.5] GOAL")
    planner = SplinePlanner(infeasible, options_for(infeasible))
    for t0, velocity in ((0.0, np.array([0.5, 0.0])), (1.0, None)):
        failed = planner._failed(infeasible.start, t0, "not_satisfying")
        planner._certify_failure(failed, infeasible.start, t0, None, velocity)
        assert failed.status == "not_satisfying"
    # nor from a start outside the workspace (the relaxation keeps every sample inside it)
    outside = np.array([-5.5, 0.0])
    failed = planner._failed(outside, 0.0, "not_satisfying")
    planner._certify_failure(failed, outside, 0.0, None, None)
    assert failed.status == "not_satisfying"
    failed = planner._failed(infeasible.start, 0.0, "not_satisfying")
    planner._certify_failure(failed, infeasible.start, 0.0, None, None)
    assert failed.status.startswith("infeasible: ")


def test_fallbacks_are_only_for_verified_cold_solves_of_their_own_options():
    m = mission("timed_delivery")
    assert [key for key, _ in SplinePlanner(m, PlannerOptions(N=8))._fallback_options()] == ["free tangents"]
    assert [key for key, _ in SplinePlanner(m, PlannerOptions(timing="hermite"))._fallback_options()] == ["more points"]
    assert SplinePlanner(m, PlannerOptions(N=8, timing="centripetal"))._fallback_options() == []


def test_a_rest_to_rest_iterate_outside_the_limits_is_reported_not_repaired():
    """Only the timings whose limit rows are Bezier bounds can say how far out an iterate is;
    a rest-to-rest one (its limits are (2.34)/(2.35)) stays infeasible, without an error."""
    m = mission("timed_delivery")
    planner = SplinePlanner(m, PlannerOptions(spline="rest_to_rest", N=8))
    plan = planner.solve()
    x = plan._warm["x"].copy()
    p, _ = planner._with_reference(planner._params(m.start, 0.0), x)
    x[planner._duration_slice()] /= 1.03
    assert planner._violation(x, p) > 1e-3
    assert planner._stretched(x, p) is None
    assert planner._plan_from(x, p, "Maximum_Iterations_Exceeded", 60, 0.01, False).status == "Maximum_Iterations_Exceeded"


def test_the_first_stage_meets_a_state_disjunction_in_either_of_its_boxes():
    """F (A | B): the first stage took A, the disjunction's first box, always; stlpy's random
    multitarget missions are written so (F (T1_1 | T1_2) & ...). Here only B, the nearer
    one, can be reached by the deadline."""
    from stl_planner.initial_guess import requirements

    m = mission_from_dict({
        "name": "near_or_far", "horizon": 8, "start": [1, 1], "workspace": {"min": [0, 0], "max": [10, 10]},
        "limits": {"velocity": 1.0, "acceleration": 0.5},
        "regions": {"A": {"min": [8, 8], "max": [9, 9]}, "B": {"min": [3, 1], "max": [4, 2]}},
        "spec": "F[0,8] (A | B)"})
    planner = SplinePlanner(m, options_for(m))
    (group,) = requirements(planner.rest, planner.tasks, m.regions)
    assert [alt[0].box for alt in group] == [m.regions["A"], m.regions["B"]]
    assert planner.guess.tours(np.asarray(m.start, float), 0.0)[0] == [(0, 1)]
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0, plan.status


def test_a_guess_that_meets_the_deadlines_only_faster_than_the_limits_starts_squeezed():
    """stlpy_random_multitarget: the Catmull-Rom guess through 5 targets, stretched into the
    limits, takes ~30 s of the 25 and misses the last target (smooth robustness -3.4), and
    IPOPT stopped at a local optimum missing it. Squeezed into the horizon it meets them all
    outside the limits, and IPOPT repairs the limits."""
    m = mission("stlpy_random_multitarget")
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    first = planner._guesses(p)[0]
    assert float(planner._rho(first, p)) > 0 and planner._violation(first, p) > 0     # squeezed
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0, plan.status
    ok, (v, a) = _limits_hold(m, plan)
    assert ok, (v, a)


def test_random_stopover_missions_are_satisfied_within_the_limits():
    """The stopover family (a dwell in one of two regions in the middle of the mission, as in
    stlpy's either-or): the first three of `stl-bench --random 3 --seed 0 --family stopover`,
    cold, judged by the exact monitor."""
    from stl_planner.random_missions import generate_batch

    for rm in generate_batch(3, 0, families=("stopover",)):
        m = rm.mission
        plan = SplinePlanner(m, options_for(m)).solve()
        assert plan.ok and plan.robustness > 0, (rm.seed, plan.status, plan.robustness)
        ok, (v, a) = _limits_hold(m, plan)
        assert ok, (rm.seed, v, a)


@pytest.mark.parametrize("seed", [None, 1155119200])
def test_random_patrol_missions_are_satisfied_within_the_limits(seed):
    """The patrol family (a hold or a recurrence between other goals, conjuncts in a random
    order): the first three of `stl-bench --random 3 --seed 0 --family patrol`, and
    patrol:1155119200 (`G[11,19] F[0,3] P & F[0,43] G & G[0,43] !O1`), which failed until 23
    December (-0.428: every recurrence was toured after every other goal)."""
    from stl_planner.random_missions import generate, generate_batch

    batch = generate_batch(3, 0, families=("patrol",)) if seed is None else [generate("patrol", seed)]
    for rm in batch:
        m = rm.mission
        plan = SplinePlanner(m, options_for(m)).solve()
        assert plan.ok and plan.robustness > 0, (rm.seed, plan.status, plan.robustness)
        ok, (v, a) = _limits_hold(m, plan)
        assert ok, (rm.seed, v, a)


def test_a_late_guess_starts_squeezed_only_where_a_squeeze_meets_or_nearly_meets_the_formula(monkeypatch):
    """SplinePlanner._squeezed on stlpy_either_or's first tour timed at 25 s of the 20 left, with
    a stand-in smooth robustness c - (its duration): the first squeeze that meets the formula
    (0.9 x 25 s, then 0.8, none below SQUEEZE_FLOOR of the time left); else the nearest, if
    within SQUEEZE_NEAR of it; else the guess as it was. (Until 23 December either-or's own
    guesses were late and its tour through T2 started at 0.8 of its time, 0.012 short of the
    formula; since the braking counts as part of its dwell its first guess meets the formula
    unsqueezed: the next test.)"""
    from stl_planner.planner import SQUEEZE_FLOOR, SQUEEZE_NEAR

    m = mission("stlpy_either_or")
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    start = np.asarray(m.start, float)
    pts, durs, aux = planner.guess.build(start, 0.0, planner.N, order=planner.guess.tours(start, 0.0)[0])
    durs = durs * 25.0 / np.sum(durs)
    assert 0.8 * 25.0 >= SQUEEZE_FLOOR * m.horizon > 0.7 * 25.0
    x = planner._pack(pts, durs, aux, p)
    total = lambda x: float(np.sum(x[planner._duration_slice()]))
    for c, factor in ((20.05, 0.8), (22.6, 0.9), (20.0 - 0.5 * SQUEEZE_NEAR, 0.8), (20.0 - 2 * SQUEEZE_NEAR, None)):
        monkeypatch.setattr(planner, "_rho", lambda x, p, c=c: c - total(x))
        squeezed, rho = planner._squeezed(pts, durs, aux, p, x, c - 25.0)
        if factor is None:
            assert squeezed is x and rho == c - 25.0
        else:
            assert total(squeezed) == pytest.approx(factor * 25.0) and rho == pytest.approx(c - factor * 25.0)


def test_either_or_is_planned_from_its_first_guess(monkeypatch):
    """stlpy_either_or (T = 20): the first guess meets the formula (squeezed, by the first
    factor of GUESS_SQUEEZES that does; before 23 December no squeeze of a guess met it, and the
    best came within 0.012 of it), over the limits at a corner: refined with free tangents, it
    is the plan, and no cold polish runs (before 24 December the first oracle's polish of it
    was, at 0.492 against 0.500 now)."""
    m = mission("stlpy_either_or")
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    assert float(planner._rho(planner._guesses(p)[0], p)) > 0
    runs = _recorded_runs(monkeypatch, planner)
    plan = planner.solve()
    assert plan.ok and plan.refined and plan.robustness > 0.49, (plan.status, plan.robustness)
    assert runs == [], [(solver.name(), ok) for solver, ok in runs]


def test_a_repaired_iterate_does_not_end_the_cold_solve_before_the_next_oracle():
    """many_target_25 at the thesis's N = 9: the first barrier oracle ends at its iteration
    cap just outside the limits; repaired, that plan is ok at rho 0.250, and the cold solve
    stopped there. The next oracle gives 0.299 (as before the repair existed); the more
    robust plan wins."""
    m = mission("many_target_25")
    planner = SplinePlanner(m, options_for(m, N=9))
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.29, (plan.robustness, plan.solver_status)


def test_a_free_timing_plan_below_the_ceiling_is_refined_with_free_tangents():
    """stlpy reach-avoid (T = 10): the free-timing plan's cubic segments cannot accelerate,
    cruise and brake, and it reached the goal's edge at the deadline (rho 0.006 of the
    formula's ceiling 0.5). Refined with its tangents free too (hermite timing, the same N,
    started at that plan with its multipliers) it goes deep into the goal."""
    m = mission("stlpy_reach_avoid")
    unrefined = SplinePlanner(m, options_for(m, refine=False)).solve()
    assert unrefined.ok and unrefined.robustness < 0.05 and not unrefined.refined
    planner = SplinePlanner(m, options_for(m))
    plan = planner.solve()
    assert plan.ok and plan.refined and plan.timing == "hermite", plan.status
    assert plan.robustness > 0.2 and len(plan.times) == planner.N
    assert plan.robustness == pytest.approx(robustness(m.formula, plan.make_spline(), m.regions, dt=0.005), abs=0.01)
    ok, (v, a) = _limits_hold(m, plan)
    assert ok, (v, a)
    _assert_segments_inside_their_hulls(plan.make_spline())
    # a refined plan belongs to the refiner's NLP: it cannot warm-start the free one
    again = planner.solve(warm=plan)
    assert again.ok and not again.warm_started


def test_a_plan_at_its_formulas_ceiling_is_not_refined():
    """many_target_50's free-timing plan is at 0.299 of the ceiling 0.3 (its targets' half
    width): nothing to gain, and no refiner is built."""
    m = mission("many_target_50")
    planner = SplinePlanner(m, options_for(m))
    plan = planner.solve()
    assert plan.ok and not plan.refined and plan.timing == "free"
    assert planner.ceiling == pytest.approx(0.3) and not planner._fallbacks


def test_a_guess_keeps_its_dwell_start_on_the_clock_its_durations_were_fitted_to():
    """obstacle_field:2628596262 (random family, seed 1 batch): F[0,41] G[0,3] G. The first
    stage set the dwell's start variable t' on its own clock (0.25 s after arriving at G), then
    the guess's durations were stretched into the limits, and t' was left 4 s before the
    stretched arrival: the guess missed the formula (smooth rho -1.47) and IPOPT never found it
    (rho -0.19 after every fallback). On the fitted clock the guess satisfies it."""
    from stl_planner.random_missions import generate

    m = generate("obstacle_field", 2628596262).mission
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    (x,) = planner._guesses(p)
    guess = planner._plan_from(x, p, "guess", 0, 0.0, True)
    (task,) = planner._aux_tasks
    t_start = x[(planner.N - 1) * m.dim]
    arrival = guess.times[int(np.argmin(np.linalg.norm(guess.control_points - m.regions["G"].center, axis=1)))]
    assert arrival < t_start <= arrival + 0.5
    assert float(planner._rho(x, p)) > 0 and guess.robustness > 0
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.3, plan.status


def test_a_cold_solve_polishes_the_first_stages_fourth_candidate_too(monkeypatch):
    """Up to four candidates are polished, stopping at the first ok plan (3 until 15 December:
    sequenced:3082055100 missed two windows from its first three, at automatic N and N + 3, and
    was solved from the fourth at N + 3; since 23 December it is solved at once). Here every
    solve from the first three starts is made to fail."""
    m = mission("many_target_25")
    planner = SplinePlanner(m, options_for(m))
    assert planner.opt.first_stage_polish == 4
    starts = planner._guesses(planner._params(np.asarray(m.start, float), 0.0))
    assert len(starts) >= 4
    polished = []
    real = planner._run

    def run(solver, p, args, verify=True, **kwargs):
        index = next(i for i, x in enumerate(starts) if np.array_equal(x, args["x0"]))
        polished.append(index)
        if index < 3:
            return planner._failed(p[:planner.d], 0.0, "solver_error: made to fail")
        return real(solver, p, args, verify, **kwargs)

    monkeypatch.setattr(planner, "_run", run)
    monkeypatch.setattr(planner, "_satisfying_start", lambda *args, **kwargs: None)
    # (and the free-tangent polish of the first start that misses the formula fails too)
    monkeypatch.setattr(planner, "_polished_with_free_tangents",
                        lambda guess, p, first_duration: planner._failed(p[:planner.d], 0.0, "solver_error: made to fail"))
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0
    assert sorted(set(polished)) == [0, 1, 2, 3] and not planner._fallbacks


def test_the_first_stage_keeps_tours_that_take_an_early_deadline_first():
    """sequenced:872833332 (`stl-bench --random 800 --seed 0 --family sequenced`): T1 is due at
    13 s, the other four at 25.5-38 s. The beam ranked partial tours by the slack of the goals
    they had visited only, so the ones that put T1 off looked best until its deadline had passed,
    and T1 came last in every tour: every plan missed it (rho -2.93, after every fallback). Now,
    as the best tour misses a deadline, a second search also ranks partial tours by the goals
    they can no longer reach in time, and its tours, better, are taken."""
    from stl_planner.random_missions import generate

    m = generate("sequenced", 872833332).mission
    planner = SplinePlanner(m, options_for(m))
    t1 = next(g for g, alts in enumerate(planner.guess.groups) if alts[0][0].b == 13.0)
    tours = planner.guess.tours(np.asarray(m.start, float), 0.0, set(), 4, 2000)
    assert tours and all(tour[0][0] == t1 for tour in tours), tours
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.1, (plan.status, plan.robustness)


def test_a_mission_every_cruise_timed_tour_fails_is_solved_from_rest_to_rest_legs():
    """sequenced:1687142940 (`stl-bench --random 400 --seed 2 --family sequenced`): free timing's
    cruise clock ranks a tour that turns back between short legs in time, and every tour of the
    first stage fails in every planner (rho -0.448); the last try, the first stage again with
    every leg timed from rest to rest, solves it. The guess builder is left on its own clock."""
    from stl_planner.random_missions import generate

    m = generate("sequenced", 1687142940).mission
    planner = SplinePlanner(m, options_for(m))
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.1, (plan.status, plan.robustness)
    assert not planner.guess.rest_legs


def test_a_failed_plan_counts_the_guess_time_of_every_fallback(monkeypatch):
    """The plan of a solve whose every candidate, fallback and retry failed reports all the
    time spent building guesses (the report's guess time), not only its own planner's: a
    fallback that did no better gave the kept plan its solve time but not its guess time."""
    spent = []
    build_guesses = SplinePlanner._guesses

    def timed(self, p):
        start = time.perf_counter()
        try:
            return build_guesses(self, p)
        finally:
            spent.append(time.perf_counter() - start)

    monkeypatch.setattr(SplinePlanner, "_guesses", timed)
    m = _corridor("F[0,3.5] GOAL")
    planner = SplinePlanner(m, options_for(m, certify_failures=False))
    plan = planner.solve()
    assert not plan.ok and planner._fallbacks
    assert len(spent) >= 1 + len(planner._fallbacks)
    # each planner's guess time is timed around its own call, so the sum is a lower bound
    assert plan.guess_time >= sum(spent) - 1e-6 * len(spent)


def test_a_cold_solve_ends_between_its_nlp_solves_when_asked(monkeypatch):
    """stlpy_door_puzzle (T = 25, no plan satisfies it): the verified cold solve tries every
    candidate, the fallbacks, a retry and stl-certify's proof, seconds in all; online that is
    the first plan, and a Ctrl-C held by the executables waited for all of it (6.8 s from
    SIGINT to exit in `stl-mission stlpy_door_puzzle_30`, when its cold solve still went that
    way). Asked to stop, the solve returns its best plan after the NLP solve it is in."""
    m = mission("stlpy_door_puzzle")
    planner = SplinePlanner(m, options_for(m))
    runs = _recorded_runs(monkeypatch)
    planner.should_stop = lambda: len(runs) >= 1
    plan = planner.solve()
    assert len(runs) == 1 and set(planner._fallbacks) <= {"free tangents"}, _named(runs)
    assert plan.status != "ok" or plan.robustness > 0


def test_a_dense_recurrence_builds_the_nlp_of_its_implied_hold():
    """G[0,20] F[0,0.01] A: the NLP of G[0.01,20] A (before, 8,000 windows of the relaxation),
    and a vehicle that starts in A plans to stay there."""
    from test_feasibility import mission as box_mission

    dense, hold = (box_mission(spec, start=(1.5, 1.5), horizon=25) for spec in ("G[0,20] F[0,0.01] A", "G[0.01,20] A"))
    planner = SplinePlanner(dense, options_for(dense))
    assert planner.n_g == SplinePlanner(hold, options_for(hold)).n_g
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.4


def test_a_recurrence_of_one_region_needs_one_visit_then_a_hover():
    """G[3,8] F[0,2] A: the first stage's round-robin of revisits went from A's centre to A's
    centre in no time, adding points until N = 40 (3.2 s to a plan); one visit, then hovering
    there, is the plan (N = 4)."""
    from test_feasibility import mission as box_mission

    m = box_mission("G[3,8] F[0,2] A", horizon=25)
    planner = SplinePlanner(m, options_for(m))
    assert planner.N <= 6
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.4


@pytest.mark.parametrize("spec, horizon", [
    # the first stage held A for 16.5 s after braking 2 s, left at 23 s and missed B (-0.076)
    ("G[4,20] A & F[0,25] B", 26),
    # every recurrence was planned after every other goal: B first, then A after its first
    # window had closed (-0.487)
    ("F[0,14] B & G[4,8] F[0,1] A", 15),
    # the fitted legs from rest ran 2.4 s late and the hold kept its length: B after its
    # deadline (-0.126); now the hold gives that time back, and the start, 0.17 by the exact
    # monitor, is the plan when polishing fails
    ("F[0,23] B & G[3,16] A", 24),
])
def test_a_hold_or_recurrence_then_a_reach_is_planned_in_that_order(spec, horizon):
    from test_feasibility import mission as box_mission

    m = box_mission(spec, horizon=horizon)
    plan = SplinePlanner(m, options_for(m)).solve()
    assert plan.ok and plan.robustness > 0, (plan.status, plan.robustness)


def test_the_first_stage_tour_visits_a_recurrence_before_a_later_deadline():
    """F[0,14] B & G[4,8] F[0,1] A: the best tour stays at A through its windows (leaving tau/2
    after the last opens, 8.5 s), then goes to B."""
    from test_feasibility import mission as box_mission

    m = box_mission("F[0,14] B & G[4,8] F[0,1] A", horizon=15)
    planner = SplinePlanner(m, options_for(m))
    guess = planner.guess
    start = np.asarray(m.start, float)
    best = guess.tours(start, 0.0)[0]
    assert [g for g, _ in best] == [1, 0]
    points, durations, _ = guess.build(start, 0.0, planner.N, order=best)
    times = np.concatenate([[0.0], np.cumsum(durations)])
    A, B = m.regions["A"], m.regions["B"]
    inside = lambda q, box: bool(np.all(q >= box.lo) and np.all(q <= box.hi))
    in_A = [i for i, q in enumerate(points) if inside(q, A)]
    at_B = next(i for i, q in enumerate(points) if inside(q, B))
    assert in_A and max(in_A) < at_B and times[max(in_A)] >= 8.5


def test_the_first_stage_guess_of_a_long_hold_stays_in_its_region():
    """F[0,5] G[0,14] A & F[0,25] B: the 12.5 s hold segment took the leg to B's speed as its
    end tangent and bulged 0.66 m back out of A (the guess's exact rho -0.16); a short segment to
    pull away keeps it inside (0.45)."""
    from test_feasibility import mission as box_mission

    m = box_mission("F[0,5] G[0,14] A & F[0,25] B", horizon=26)
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    x = planner._guesses(p)[0]
    assert robustness(m.formula, planner._spline_of(x, p), m.regions, 0.0, 0.01) > 0.3


def test_a_satisfying_start_is_kept_when_every_polish_misses_the_formula(monkeypatch):
    """IPOPT can leave a satisfying start for a KKT point that misses the formula (from the
    guess above, both oracles stopped at -0.73, Solve_Succeeded): then the start itself is the
    plan, and no fallback planner is built for it."""
    from test_feasibility import mission as box_mission
    from stl_planner.planner import FIRST_STAGE

    m = box_mission("F[0,5] G[0,14] A & F[0,25] B", horizon=26)
    planner = SplinePlanner(m, options_for(m, refine=False))
    polished = []

    def fail(solver, p, args, verify=True, **kw):
        polished.append(args["x0"])
        return planner._failed(p[:planner.d], 0.0, "solver_error: made to fail")

    monkeypatch.setattr(planner, "_run", fail)
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.3 and plan.solver_status == FIRST_STAGE
    assert not planner._fallbacks
    # the first start satisfies: the later ones are not polished (they were, all failing, for
    # 3/4 of the time of stopover:3964924996 and patrol:121999420)
    starts = planner._guesses(planner._params(np.asarray(m.start, float), 0.0))
    assert len(starts) > 1
    assert len(polished) == len(planner._verified_colds)
    assert all(np.array_equal(x, starts[0]) for x in polished)
    # and a replan starts warm from it (its multipliers had one per constraint expression, not
    # per row: every warm replan of a first flight failed with a solver error)
    monkeypatch.undo()
    replan = planner.solve(warm=plan, verify=False)
    assert replan.warm_started and not replan.status.startswith("solver_error"), replan.status


def test_a_watch_held_by_staying_in_its_region_is_smooth_positive():
    """G[8,19] F[0,1] P, flown by staying in P from 6 s to 19.5 s with control points 9.4 s
    apart (patrol:1155119200's family; patrol:121999420): the first stage's tour satisfied the
    formula (exact 0.32), but each 0.75 s window of the recurrence asked for a control point of
    its own, so its smooth robustness was -42.5 and IPOPT took it elsewhere (2.6 s, then the
    start itself was the plan). A segment that meets a window and lies in P counts now."""
    from stl_planner.random_missions import generate

    m = generate("patrol", 121999420).mission
    assert m.spec_text.startswith("G[8,19] F[0,1] P")
    planner = SplinePlanner(m, options_for(m))
    p = planner._params(np.asarray(m.start, float), 0.0)
    x = planner._guesses(p)[0]
    p, x = planner._with_reference(p, x, None)
    assert robustness(m.formula, planner._spline_of(x, p), m.regions, 0.0, 0.01) > 0.3
    assert float(planner._rho(x, p)) > 0.3
    # polished (with free timing a satisfying start is refined instead: the next test), IPOPT
    # keeps it satisfying
    polished = SplinePlanner(m, options_for(m, refine=False)).solve()
    assert polished.ok and polished.robustness > 0.3 and polished.solver_status != "first_stage"


def test_a_satisfying_start_is_refined_and_not_polished(monkeypatch):
    """stlpy_either_or_25: the first stage's first tour satisfies the formula (exact rho > 0).
    Polished cold, both oracles left it (60 + 83 iterations to -0.97 and -0.16) before the start
    itself was refined to 0.500; now it is refined at once, and no cold solver runs."""
    m = mission("stlpy_either_or_25")
    planner = SplinePlanner(m, options_for(m))
    runs = _recorded_runs(monkeypatch, planner)
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.45, plan.status
    assert plan.refined
    ran = [solver.name() for solver, _ in runs]
    assert not any(name.startswith("stl_cold") for name in ran), ran


@pytest.mark.parametrize("timing", ["free", "centripetal"])
def test_recurrence_segment_terms_are_sound(timing):
    """Smooth robustness >= epsilon still implies the spline satisfies G[a,b] F[0,tau] by the
    exact monitor, with the segment terms of narrow windows (Encoder.eventually's `inside`):
    splines whose points stay near A, at random, some of them in it throughout."""
    from test_feasibility import mission as box_mission

    m = box_mission("G[4,12] F[0,1] A", start=(1.5, 1.5), horizon=20)
    planner = SplinePlanner(m, options_for(m, N=6, timing=timing))
    assert 0.75 < m.horizon / (planner.N - 1)      # narrow windows: the segment terms are in
    p = planner._params(np.asarray(m.start, float), 0.0)
    base = planner._guesses(p)[0]
    nq = (planner.N - 1) * planner.d
    rng = np.random.default_rng(7)
    certified = 0
    for _ in range(300):
        x = base.copy()
        spread = rng.choice([0.25, 0.6])        # within A ([1, 2]^2) or straying from it
        x[:nq] = rng.uniform(1.5 - spread, 1.5 + spread, nq)
        if planner._n_T:
            durations = planner._duration_slice()
            x[durations] = rng.uniform(planner._lbx[durations], np.minimum(planner._ubx[durations], 8.0))
        p_x, x = planner._with_reference(p, x, None)
        if float(planner._rho(x, p_x)) >= planner.epsilon:
            certified += 1
            assert robustness(m.formula, planner._spline_of(x, p_x), m.regions, 0.0, 0.005) >= 0
    assert certified >= 20


def test_a_polished_plan_less_robust_than_its_satisfying_start_gives_way_to_it():
    """patrol:3478692713: the first stage's first start satisfies the formula at 0.393, and
    IPOPT's probing oracle polished it into a plan at 0.095 (Solve_Succeeded). A verified
    plan below its ceiling is compared with its start, and the better one kept."""
    from stl_planner.random_missions import generate

    m = generate("patrol", 3478692713).mission
    planner = SplinePlanner(m, options_for(m))
    plan = planner.solve()
    assert plan.ok and plan.robustness > 0.35
