"""Smooth max/min (Definitions 2.1.5-2.1.6): error bounds, composition and overflow safety."""
import math

import casadi as ca
import numpy as np
import pytest

from stl_planner.encoding import Encoder, Smooth, always_eventually_windows


def value(smooth: Smooth) -> float:
    return float(ca.Function("f", [], [smooth.expr])()["o0"])


@pytest.mark.parametrize("k", [1, 10, 50])
def test_bounds_hold_on_random_values(k):
    enc = Encoder({}, k=k, M=10)
    rng = np.random.default_rng(k)
    for _ in range(200):
        x = rng.normal(size=rng.integers(1, 12)) * rng.choice([0.01, 1, 100])
        terms = [Smooth(ca.DM(v)) for v in x]
        smax, smin = enc.smax(terms), enc.smin(terms)
        assert smax.lo <= value(smax) - x.max() + 1e-12 <= smax.hi + 2e-12
        assert smin.lo - 2e-12 <= value(smin) - x.min() <= smin.hi + 1e-12


def test_worst_case_is_all_equal():
    enc = Encoder({}, k=50, M=10)
    terms = [Smooth(ca.DM(0.3))] * 8
    assert value(enc.smax(terms)) - 0.3 == pytest.approx(math.log(8) / 50)
    assert value(enc.smin(terms)) - 0.3 == pytest.approx(-math.log(8) / 50)


def test_nested_bounds_compose():
    enc = Encoder({}, k=20, M=10)
    a = enc.smax([Smooth(ca.DM(1.0)), Smooth(ca.DM(1.0))])
    b = enc.smin([a, Smooth(ca.DM(2.0)), Smooth(ca.DM(3.0))])
    assert b.hi == pytest.approx(math.log(2) / 20) and b.lo == pytest.approx(-math.log(3) / 20)
    assert b.lo <= value(b) - 1.0 <= b.hi


def test_no_overflow_at_k_M_T_scale():
    # temporal predicates reach M * T = 10 * 200: exp(k * 2000) overflows without the max shift
    enc = Encoder({}, k=50, M=10)
    terms = [Smooth(ca.DM(v)) for v in (2000.0, 1999.5, -2000.0)]
    assert math.isfinite(value(enc.smax(terms))) and value(enc.smax(terms)) == pytest.approx(2000.0)
    assert value(enc.smin(terms)) == pytest.approx(-2000.0)


def test_gradient_of_shifted_logsumexp_is_softmax():
    x = ca.SX.sym("x", 3)
    enc = Encoder({}, k=5, M=10)
    f = enc.smax([Smooth(x[i]) for i in range(3)]).expr
    g = ca.Function("g", [x], [ca.gradient(f, x)])
    xv = np.array([0.1, 0.4, -0.2])
    w = np.exp(5 * xv) / np.exp(5 * xv).sum()
    assert np.allclose(np.asarray(g(xv)).ravel(), w)


def test_the_overflow_shift_costs_the_hessian_nothing():
    # the shift only guards exp against overflow: differentiating it (casadi's logsumexp shifts by
    # max(v) and differentiates every fmax) tripled the Hessian of a smooth max of 12 terms
    x = ca.SX.sym("x", 12)
    enc = Encoder({}, k=5, M=10)

    def hessian_size(expr):
        return ca.Function("h", [x], [ca.hessian(expr, x)[0]]).n_instructions()

    unshifted = ca.log(ca.sum1(ca.exp(5 * x))) / 5
    for value_of in (enc.smax, enc.smin):
        shifted = value_of([Smooth(x[i]) for i in range(12)]).expr
        assert hessian_size(shifted) <= hessian_size(unshifted) + 3 * 12
    xv = np.linspace(-1.0, 1.0, 12)
    h = np.asarray(ca.Function("h", [x], [ca.hessian(enc.smax([Smooth(x[i]) for i in range(12)]).expr, x)[0]])(xv))
    w = np.exp(5 * xv) / np.exp(5 * xv).sum()
    assert np.allclose(h, 5 * (np.diag(w) - np.outer(w, w)))


def test_always_eventually_windows_cover_every_start():
    for a, b, tau, div in [(20, 40, 20, 4), (0, 10, 3, 2), (5, 6, 10, 4), (0, 7, 2, 3)]:
        wins = always_eventually_windows(a, b, tau, div)
        for t in np.linspace(a, b, 301):   # every [t, t+tau] must contain a whole window
            assert any(t - 1e-9 <= lo and hi <= t + tau + 1e-9 for lo, hi in wins), (a, b, tau, t)


def test_each_point_is_encoded_once_however_many_windows_ask(monkeypatch):
    """A recurrence G[a,b] F[0,tau] s asks for s at every point once per F-window; the encoder
    builds it once per (formula, point) and the windows share that SX expression (48 windows of
    patrol:1468047861 repeated every point's depth: its Hessian 364k -> 278k instructions)."""
    from stl_planner import encoding
    from stl_planner.mission import Box
    from stl_planner.spec import parse

    built = []
    atom = encoding._AtPoint.atom
    monkeypatch.setattr(encoding._AtPoint, "atom", lambda self, a: built.append(a) or atom(self, a))
    enc = Encoder({"A": Box(np.zeros(2), np.ones(2))}, k=50, M=10)
    s = parse("A")
    q = [ca.SX.sym(f"q{i}", 2) for i in range(6)]
    t = [ca.SX(2.0 * i) for i in range(6)]
    windows = always_eventually_windows(0.0, 8.0, 2.0, 4)
    rho = enc.smin([enc.eventually(s, lo, hi, q, t) for lo, hi in windows])
    assert len(windows) > 4 and len(built) == len(q)
    x = np.linspace(0.1, 0.9, 12)
    alone = [float(ca.Function("f", [ca.vertcat(*q)], [Encoder(enc.regions, 50, 10).point(s, qi).expr])(x))
             for qi in q]
    assert alone == [float(ca.Function("f", [ca.vertcat(*q)], [enc.point(s, qi).expr])(x)) for qi in q]
    assert np.isfinite(float(ca.Function("f", [ca.vertcat(*q)], [rho.expr])(x)))
