import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from stl_planner.splines import (CatmullRomSpline, HermiteSpline, RestToRestSpline, centripetal_times,
                                 hull_halfwidths, make_spline)


def barry_goldman(P, t, x):
    """(2.41)-(2.46), with (2.41)'s second weight (t - t1)/(t2 - t1)."""
    P0, P1, P2, P3 = P
    t0, t1, t2, t3 = t
    A1 = ((t1 - x) * P0 + (x - t0) * P1) / (t1 - t0)
    A2 = ((t2 - x) * P1 + (x - t1) * P2) / (t2 - t1)
    A3 = ((t3 - x) * P2 + (x - t2) * P3) / (t3 - t2)
    B1 = ((t2 - x) * A1 + (x - t0) * A2) / (t2 - t0)
    B2 = ((t3 - x) * A2 + (x - t1) * A3) / (t3 - t1)
    return ((t2 - x) * B1 + (x - t1) * B2) / (t2 - t1)


def random_polygon(rng, n, d):
    return np.cumsum(rng.normal(size=(n, d)) * 10 ** rng.uniform(-2, 0.3, size=(n, 1)), axis=0)


def test_centripetal_times_use_exponent_half():
    P = np.array([[0, 0], [4, 0], [4, 1]], float)
    t = centripetal_times(P, 2.0, gamma=3.0, delta=0.0)
    assert np.allclose(t, [2.0, 2.0 + 3 * 2.0, 2.0 + 3 * 2.0 + 3 * 1.0])


def test_matches_the_barry_goldman_pyramid():
    rng = np.random.default_rng(3)
    for _ in range(50):
        P = random_polygon(rng, 6, 3)
        t = centripetal_times(P, 0.0, 2.0)
        S = CatmullRomSpline(P, t)
        for i in range(1, 4):
            x = np.linspace(t[i], t[i + 1], 9)
            expect = np.array([barry_goldman(P[i - 1:i + 3], t[i - 1:i + 3], xi) for xi in x])
            assert np.allclose(S(x), expect, atol=1e-9)


def test_interpolates_and_is_c1_and_holds_outside():
    rng = np.random.default_rng(4)
    P = random_polygon(rng, 7, 2)
    t = centripetal_times(P, 1.0, 3.0)
    S = CatmullRomSpline(P, t)
    assert np.allclose(S(t), P)
    eps = 1e-7
    _, v_left, _ = S.evaluate(t[1:-1] - eps)
    _, v_right, _ = S.evaluate(t[1:-1] + eps)
    assert np.allclose(v_left, v_right, atol=1e-5)
    p, v, a = S.evaluate([0.0, t[-1] + 5])
    assert np.allclose(p, [P[0], P[-1]]) and np.allclose(v, 0) and np.allclose(a, 0)


def test_mirrored_end_points_give_chord_tangents():
    P = np.array([[0, 0], [1, 0], [1, 2]], float)
    t = centripetal_times(P, 0.0, 1.0)
    S = CatmullRomSpline(P, t)
    assert np.allclose(S.tangents[0], (P[1] - P[0]) / (t[1] - t[0]))
    assert np.allclose(S.tangents[-1], (P[2] - P[1]) / (t[2] - t[1]))


def test_derivatives_match_finite_differences():
    rng = np.random.default_rng(5)
    P = random_polygon(rng, 5, 3)
    for S in (CatmullRomSpline(P, centripetal_times(P, 0, 2.0)),
              RestToRestSpline(P, np.arange(5) * 2.0)):
        x = np.linspace(S.t_start + 0.01, S.t_end - 0.01, 40)
        p, v, a = S.evaluate(x)
        h = 1e-5
        assert np.allclose(v, (S(x + h) - S(x - h)) / (2 * h), atol=1e-4)
        assert np.allclose(a, (S.evaluate(x + h)[1] - S.evaluate(x - h)[1]) / (2 * h), atol=1e-3)


def test_every_sampled_point_lies_in_its_segment_hull():
    """(2.48) + (4.1): within h_i (Chebyshev) of the chord, i.e. in conv of both hypercubes."""
    rng = np.random.default_rng(6)
    for _ in range(300):
        d = int(rng.integers(2, 4))
        P = random_polygon(rng, int(rng.integers(2, 9)), d)
        t = centripetal_times(P, 0.0, float(rng.uniform(0.5, 5)))
        S, h = CatmullRomSpline(P, t), hull_halfwidths(P)
        s = np.linspace(0, 1, 1001)[:, None]
        for i in range(len(P) - 1):
            pts = S(np.linspace(t[i], t[i + 1], 100))
            chord = P[i] + s * (P[i + 1] - P[i])
            dist = np.abs(pts[:, None, :] - chord[None]).max(axis=2).min(axis=1)
            assert dist.max() <= h[i] + 1e-9


def test_rest_to_rest_feasibility_formulas():
    """(2.34) peak speed 15/8 dp/T at T/2, (2.35) peak acceleration 10 sqrt(3) dp / (3 T^2)."""
    P = np.array([[0.0, 0.0], [1.2, -0.6]])
    S = RestToRestSpline(P, [0.0, 4.0])
    v, a = S.max_abs_derivatives(dt=1e-4)
    assert np.allclose(v, 15 / 8 * np.abs(P[1]) / 4.0, rtol=1e-4)
    assert np.allclose(a, 10 * np.sqrt(3) * np.abs(P[1]) / (3 * 16.0), rtol=1e-4)
    p, v0, a0 = S.evaluate([0.0, 4.0])
    assert np.allclose(v0, 0) and np.allclose(a0, 0)
    mid = S(np.linspace(0, 4, 50))     # a straight line (Proposition 2.3.1)
    rel, chord = mid - P[0], P[1] - P[0]
    assert np.allclose(rel[:, 0] * chord[1] - rel[:, 1] * chord[0], 0)


def test_bad_input():
    with pytest.raises(ValueError):
        CatmullRomSpline([[0, 0]], [0])
    with pytest.raises(ValueError):
        CatmullRomSpline([[0, 0], [1, 1]], [1, 1])


def test_hermite_spline_has_its_tangents_and_catmull_rom_is_the_special_case():
    rng = np.random.default_rng(8)
    P = random_polygon(rng, 6, 2)
    t = np.cumsum(rng.uniform(0.5, 2.0, 6))
    M = rng.normal(size=(6, 2))
    H = HermiteSpline(P, t, M)
    p, v, _ = H.evaluate(t)
    assert np.allclose(p, P) and np.allclose(v, M)
    x = np.linspace(t[0] + 0.01, t[-1] - 0.01, 50)
    assert np.allclose(H.evaluate(x)[1], (H(x + 1e-5) - H(x - 1e-5)) / 2e-5, atol=1e-4)
    hulls = H.segment_hulls()
    for i in range(5):
        pts = H(np.linspace(t[i], t[i + 1], 101))
        assert np.all(pts >= hulls[i].min(axis=0) - 1e-9) and np.all(pts <= hulls[i].max(axis=0) + 1e-9)
    C = CatmullRomSpline(P, t, start_velocity=M[0], end_velocity=np.zeros(2))
    same = make_spline("hermite", P, t, tangents=C.tangents)
    assert np.allclose(same(x), C(x)) and np.allclose(same.evaluate(x)[2], C.evaluate(x)[2])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), d=st.sampled_from([2, 3]), n=st.integers(3, 8))
def test_contained_tangents_pull_every_hermite_segment_into_the_box(seed, d, n):
    """HermiteTiming.contained_tangents (the contained twin's start, planner.pulled_in): with
    the control points in the box, the moved tangents put every segment inside it (its Bezier
    polygon contains it), and a tangent that already fits is not moved."""
    from stl_planner.timing import HermiteTiming
    from stl_planner.mission import Limits

    rng = np.random.default_rng(seed)
    lo, hi = np.zeros(d), rng.uniform(1.0, 5.0, d)
    P = rng.uniform(lo, hi, size=(n, d))
    durations = rng.uniform(0.2, 3.0, n - 1)
    start_v = rng.normal(size=d) * 0.1
    M = rng.normal(size=(n - 2, d)) * 3.0          # often far out of the box between the points
    timing = HermiteTiming(Limits(velocity=1.0, acceleration=1.0), delta=0.01)
    moved = timing.contained_tangents(P, durations, M.ravel(), lo, hi).reshape(n - 2, d)
    times = np.concatenate([[0.0], np.cumsum(durations)])
    spline = HermiteSpline(P, times, np.vstack([start_v, moved, np.zeros(d)]))
    inner = spline.segment_hulls()[:, 1:3].reshape(-1, d)[1:]    # not the start velocity's point
    assert np.all(inner >= lo - 1e-9) and np.all(inner <= hi + 1e-9)
    samples = spline(np.linspace(times[1], times[-1], 400))
    assert np.all(samples >= lo - 1e-9) and np.all(samples <= hi + 1e-9)
    kept = timing.contained_tangents(P, durations, moved.ravel(), lo, hi).reshape(n - 2, d)
    assert np.array_equal(kept, moved)
