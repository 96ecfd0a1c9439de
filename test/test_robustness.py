"""Exact robustness against hand-computed values, including interval edges."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from stl_planner import spec as stl
from stl_planner.mission import Box
from stl_planner.robustness import SampledTrajectory, _window, box_robustness, robustness

REGIONS = {"A": Box(np.array([1.0, 0.0]), np.array([2.0, 1.0])),
           "O": Box(np.array([0.0, 2.0]), np.array([1.0, 3.0]))}


def line(speed=0.1):
    """x = speed * t, y = 0.5: enters A (x in [1, 2]) at t = 10 and leaves at t = 20."""
    return lambda t: np.stack([speed * np.asarray(t), np.full(len(t), 0.5)], axis=1)


def rho(text, traj, t0=0.0):
    return robustness(stl.parse(text), traj, REGIONS, t0=t0)


def test_box_robustness_is_depth():
    pts = np.array([[1.5, 0.5], [1.0, 0.5], [0.0, 0.5], [1.9, 0.05]])
    assert np.allclose(box_robustness(pts, REGIONS["A"].lo, REGIONS["A"].hi), [0.5, 0.0, -1.0, 0.05])


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 3), st.integers(1, 30), st.integers(0, 2 ** 32 - 1))
def test_box_robustness_is_the_least_face_distance(dim, count, seed):
    """The per-axis loop against the definition: the min over every face of the face distance,
    the same numbers to the last bit."""
    rng = np.random.default_rng(seed)
    pts, lo = rng.normal(size=(count, dim)), rng.normal(size=dim)
    hi = lo + rng.uniform(0.0, 2.0, size=dim)
    faces = [pts[:, j] - lo[j] for j in range(dim)] + [hi[j] - pts[:, j] for j in range(dim)]
    assert np.array_equal(box_robustness(pts, lo, hi), np.min(faces, axis=0))


def test_atom_negation_and_junctions_at_time_zero():
    still = lambda t: np.tile([1.5, 0.2], (len(t), 1))
    assert rho("A", still) == pytest.approx(0.2)
    assert rho("!A", still) == pytest.approx(-0.2)
    assert rho("A & !O", still) == pytest.approx(0.2)      # distance to O is 1.8
    assert rho("!A | O", still) == pytest.approx(-0.2)


def test_eventually_peaks_in_the_middle_of_the_visit():
    # depth along the line is min(x-1, 2-x, y, 1-y) = min(0.1t - 1, 2 - 0.1t, 0.5): 0.5 at t = 15
    assert rho("F[0,30] A", line()) == pytest.approx(0.5)
    assert rho("F[0,12] A", line()) == pytest.approx(0.2)   # window edge: x = 1.2 at t = 12
    assert rho("F[0,10] A", line()) == pytest.approx(0.0, abs=1e-12)   # touches at exactly t = 10
    assert rho("F[0,9] A", line()) == pytest.approx(-0.1)


def test_always_takes_the_worst_moment():
    assert rho("G[12,18] A", line()) == pytest.approx(0.2)    # x in [1.2, 1.8]
    assert rho("G[10,20] A", line()) == pytest.approx(0.0, abs=1e-12)
    assert rho("G[0,20] A", line()) == pytest.approx(-1.0)    # at t = 0, x = 0


def test_nested_operators():
    # F[0,30] G[0,4] A: best 4 s window inside A is [13, 17]: min depth 0.3
    assert rho("F[0,30] G[0,4] A", line()) == pytest.approx(0.3)
    # G[0,10] F[0,10] A: for t in [0, 10], the best point in [t, t+10]; worst at t = 0: 0.0
    assert rho("G[0,10] F[0,10] A", line()) == pytest.approx(0.0, abs=1e-12)
    assert rho("G[5,10] F[0,10] A", line()) == pytest.approx(0.5)


def test_start_time_shifts_windows():
    assert rho("F[0,3] A", line(), t0=10.0) == pytest.approx(0.3)   # x reaches 1.3 at t = 13


def test_trajectory_holds_after_its_end():
    traj = SampledTrajectory([0.0, 10.0], [[0.0, 0.5], [1.5, 0.5]])
    assert rho("G[10,50] A", traj) == pytest.approx(0.5)
    assert rho("F[0,5] A", traj) == pytest.approx(-0.25)   # x = 0.75 at t = 5


def test_window_not_on_the_grid_is_never_optimistic():
    # with dt = 1, F[0,12.5] only sees up to t = 12 and G[12.5, 18] from t = 12
    f = robustness(stl.parse("F[0,12.5] A"), line(), REGIONS, dt=1.0)
    g = robustness(stl.parse("G[12.5,18] A"), line(), REGIONS, dt=1.0)
    assert f == pytest.approx(0.2) and g == pytest.approx(0.2)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-5, 5) | st.just(-np.inf), min_size=1, max_size=40),
       st.integers(0, 45), st.integers(0, 45))
def test_window_is_the_extreme_over_every_window(values, lo, hi):
    """The O(n) running filter against the plain definition: out[j] = max (min) of x[j+lo ..
    j+hi], the signal held at its last value past the end."""
    x = np.array(values)
    held = lambda k: x[min(k, len(x) - 1)]
    for op, reduce in ((np.maximum, max), (np.minimum, min)):
        expected = [reduce(held(k) for k in range(j + lo, j + max(hi, lo) + 1)) for j in range(len(x))]
        assert list(_window(x, lo, hi, op)) == expected
        rows = np.stack([x, -x])            # several signals at once: one per row, the same each
        assert np.array_equal(_window(rows, lo, hi, op), np.stack([_window(x, lo, hi, op), _window(-x, lo, hi, op)]))


CEILING_FORMULAS = ["A", "!O", "A & !O", "A | !O", "F[0,5] A & G[0,5] !O", "!O U[0,4] A",
                    "G[0,3] (A | O) & F[1,2] !A"]


@pytest.mark.parametrize("text", CEILING_FORMULAS)
def test_no_trajectory_in_the_workspace_beats_the_ceiling(text):
    """robustness_ceiling bounds the exact robustness of every trajectory inside the workspace
    (here: random piecewise-linear ones, and points parked at every box's centre and corner)."""
    from stl_planner.robustness import robustness_ceiling

    workspace = Box(np.array([0.0, 0.0]), np.array([3.0, 3.0]))
    phi = stl.parse(text)
    ceiling = robustness_ceiling(phi, REGIONS, workspace)
    rng = np.random.default_rng(0)
    parked = [0.5 * (b.lo + b.hi) for b in REGIONS.values()] + [workspace.lo, workspace.hi]
    trajectories = [SampledTrajectory([0.0], [p]) for p in parked]
    trajectories += [SampledTrajectory(np.linspace(0, 8, 9), rng.uniform(workspace.lo, workspace.hi, (9, 2)))
                     for _ in range(200)]
    best = max(robustness(phi, traj, REGIONS) for traj in trajectories)
    assert best <= ceiling + 1e-9


def test_the_ceiling_of_an_atom_is_its_centre_and_of_its_negation_the_farthest_corner():
    from stl_planner.robustness import robustness_ceiling

    workspace = Box(np.array([0.0, 0.0]), np.array([3.0, 3.0]))
    assert robustness_ceiling(stl.parse("A"), REGIONS, workspace) == pytest.approx(0.5)
    assert robustness_ceiling(stl.parse("!O"), REGIONS, workspace) == pytest.approx(2.0)    # x = 3
    assert robustness_ceiling(stl.parse("F[0,1] A & G[0,1] !O"), REGIONS, workspace) == pytest.approx(0.5)
