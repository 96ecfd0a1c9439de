"""Random formulas of every supported shape (the missions nobody wrote for us): each one the
parser accepts builds an NLP of bounded size and is planned without an exception. This found
a zero-width inner operator's ZeroDivisionError, a dense recurrence's 8,000 windows and a
one-region recurrence that filled N up to 40."""
import numpy as np
from hypothesis import HealthCheck, example, given, settings, strategies as st

from stl_planner import spec as stl
from stl_planner.mission import MissionError
from stl_planner.planner import N_MAX, SplinePlanner, options_for
from stl_planner.robustness import SampledSignals, SampledTrajectory, grid, robustness_bounds_along
from test_feasibility import mission

TIMES = st.sampled_from([0, 0.5, 1, 2, 3.3, 5, 10])
WIDTHS = st.sampled_from([0, 0.001, 0.5, 1, 2, 5])
ATOMS = st.sampled_from(["A", "B", "O", "!A", "!B", "!O"])
STATES = st.recursive(ATOMS, lambda inner: st.tuples(inner, st.sampled_from(["&", "|"]), inner).map(
    lambda t: f"({t[0]} {t[1]} {t[2]})"), max_leaves=3)


@st.composite
def tasks(draw):
    a, w = draw(TIMES), draw(WIDTHS)
    window = f"[{a:g},{a + w:g}]"
    c, v = draw(TIMES), draw(WIDTHS)
    inner = f"[{c:g},{c + v:g}]"
    shape = draw(st.sampled_from(["F", "G", "FG", "GF", "U"]))
    s = draw(STATES)
    if shape in ("F", "G"):
        return f"{shape}{window} {s}"
    if shape == "U":
        return f"({draw(STATES)} U{window} {s})"
    return f"{shape[0]}{window} {shape[1]}{inner} {s}"


FORMULAS = st.lists(tasks(), min_size=1, max_size=3).flatmap(
    lambda parts: st.sampled_from([" & ", " | "]).map(lambda op: op.join(parts)))


REGIONS = """
  A: {min: [1, 1], max: [2, 2]}
  B: {min: [3, 0], max: [4, 1]}
  O: {min: [1.5, 3], max: [2.5, 4]}
"""


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(FORMULAS)
@example("G[0,10] F[0,0] !A & F[5,10] B")          # the ones it found, always tried
@example("G[3,8] F[0,2] A")
def test_every_accepted_formula_builds_a_bounded_nlp_and_is_planned(spec):
    try:
        m = mission(spec, horizon=25, regions=REGIONS)
    except (MissionError, stl.SpecError):
        return                      # refused with its reason: what the parser tests check
    planner = SplinePlanner(m, options_for(m, max_iter=30))
    assert planner.N <= N_MAX and planner.n_g < 1000, (spec, planner.N, planner.n_g)
    plan = planner.solve()
    assert isinstance(plan.status, str) and not np.isnan(plan.robustness), (spec, plan.status)


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(FORMULAS)
@example("(A U[0,3] B) | G[1,2] F[0,0.5] !O")
def test_the_bounds_along_a_flight_are_the_bounds_at_each_moment(spec):
    """robustness_bounds_along evaluates every (moment, fill) at once, one row each: the same
    numbers as the formula evaluated for each of them alone."""
    try:
        m = mission(spec, horizon=25, regions=REGIONS)
    except (MissionError, stl.SpecError):
        return
    stops = np.array([[0.5, 0.5], [1.5, 1.5], [3.5, 0.5], [2.0, 3.5], [1.5, 1.5]])
    flown = SampledTrajectory(np.array([0.0, 2.0, 5.0, 8.0, 12.0]), stops)
    t_nows, dt = [0.0, 0.3, 4.0, 11.9, 30.0], 0.1
    along = robustness_bounds_along(m.formula, flown, m.regions, t_nows, dt=dt)
    times = grid(0.0, stl.time_bound(m.formula), dt)
    for k, t_now in enumerate(t_nows):
        unknown = int(np.searchsorted(times, t_now + 1e-9))
        alone = [m.formula.evaluate(SampledSignals(flown(times), dt, m.regions, unknown, fill))[0]
                 for fill in (-np.inf, np.inf)]
        assert along[k].tolist() == alone, (spec, t_now)
