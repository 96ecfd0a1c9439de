"""Smooth robustness of the STL fragment on spline control points (chapters 3-4), in CasADi SX.

Every value is a `Smooth` (expression, lo, hi): `lo <= smooth - exact <= hi` bounds how far the
log-sum-exp expression can be from the same encoding with exact min/max (Definitions 2.1.5-2.1.6).
For m arguments, max <= smax <= max + ln(m)/k and min - ln(m)/k <= smin <= min; the thesis's (2.7)
states the min bound with the wrong sign. The bounds compose through nested operators, so
`hi` of the whole formula is the epsilon of (4.17f): smooth robustness >= hi implies the exact
encoding is >= 0.

Encodings, for control points q_i at times t_i and a sound hull of every segment (timing.py:
L/4 hypercubes (2.48) for centripetal Catmull-Rom, the Bezier control polygon for free timing,
the chord for rest-to-rest):

* F[a,b] s  (3.20)/(4.10): max_i min(mu_s(q_i), M(t_i - a), M(b - t_i)); the last point may also
  count from the moment it is reached, as the plan hovers there afterwards.
* G[a,b] s  (4.11)-(4.12), written per segment: every segment whose time span meets [a,b] has
  its hull in s: min_i max(hull_s(i), M(a - t_{i+1}), M(t_i - b)), and the final hover point is
  in s if t_{N-1} <= b. This is the same condition as the thesis's phi_1 & phi_2 & phi_3 (a
  segment spanning a, one spanning b, every point between), but it charges each segment its own
  hull width, which phi_3's per-point V_k cannot (a point belongs to two segments), and it covers
  the hover after the last point.
* F[a,b] G[0,tau] s  (4.14)-(4.15): an auxiliary start time t' in [a,b] and G[t', t'+tau] s.
* G[a,b] F[0,tau] s  (4.16), relaxed less than in the thesis: with sample times
  t_j = a + j*tau/D (j = 0..K, t_K >= b), every window [t, t+tau] with t in [t_j, t_{j+1}]
  contains W_j = [t_{j+1}, t_j + tau], so F s on every W_j is sufficient. F on W_j counts a
  segment too, max_i min(hull_s(i), M(t_{i+1} - lo_j), M(hi_j - t_i)): a segment that meets
  the window and lies in s is in s at some moment of it (sound as G's per-segment terms).
  Point terms alone asked for a control point in every 3 tau/4, so a watch of 11 s over
  G[8,19] F[0,1] P, flown by staying in P, needed 15 of them. The thesis's windows
  are tau/2 wide (D = 2, plus a shift variable tau''); with D = 4 they are 3 tau/4 wide, which
  accepts any sequence of visits at most 3 tau/4 apart instead of demanding one visit in each of
  a fixed grid of half-windows. On persistent surveillance, Catmull-Rom's fixed time scale makes
  one R1-R2-R1 round trip take ~12 s, and D = 2 then cannot certify the 20 s revisits at all.

* phi U[a,b] psi (phi, psi state formulas): max_i min(psi(q_i), M(t_i - a), M(b - t_i),
  hull_phi(segments before i)): see `Encoder.until`.

A point's robustness for a box is its depth min_j min(x_j - lo_j, hi_j - x_j); for a hull it is
min over its points (4.1), (4.13), where an L/4 hypercube's vertices give exactly the centre's
value minus h for an affine predicate with unit normal, so the 2^n vertices are never enumerated.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from . import spec as stl


def logsumexp(v):
    """log(sum(exp(v))) of an SX column, shifted by floor(max(v)) before exponentiating (k*M*T
    would overflow otherwise). The shift cancels in the value and its derivative is zero, so
    differentiation sees it as the constant it is: casadi's own logsumexp shifts by max(v), whose
    derivative terms (one per fmax, adding up to zero) made the NLP's Hessian 2.6x larger
    (patrol:1468047861: 939k -> 364k instructions) and its gradient 1.7x. The gradient is
    softmax(v) exactly."""
    shift = ca.floor(ca.mmax(v))      # max(v) - 1 < shift <= max(v): every exp(v - shift) < e
    return shift + ca.log(ca.sum1(ca.exp(v - shift)))


@dataclass(frozen=True)
class Smooth:
    expr: object
    lo: float = 0.0
    hi: float = 0.0


class Encoder:
    def __init__(self, regions: dict, k: float, M: float):
        self.regions, self.k, self.M = regions, float(k), float(M)
        self._shared = {}     # (id(formula), id(where), semantics) -> (formula, where, Smooth)
        self._bounds = {}     # region name -> its (lo, hi) as casadi columns

    # ---------------------------------------------------------------- smooth max / min
    def smax(self, terms: list) -> Smooth:
        if len(terms) == 1:
            return terms[0]
        v = ca.vertcat(*[t.expr for t in terms])
        return Smooth(logsumexp(self.k * v) / self.k, min(t.lo for t in terms),
                      max(t.hi for t in terms) + math.log(len(terms)) / self.k)

    def smin(self, terms: list) -> Smooth:
        if len(terms) == 1:
            return terms[0]
        v = ca.vertcat(*[t.expr for t in terms])
        return Smooth(-logsumexp(-self.k * v) / self.k,
                      min(t.lo for t in terms) - math.log(len(terms)) / self.k,
                      max(t.hi for t in terms))

    # the same of an SX column of exact terms (lo = hi = 0: face predicates): one expression,
    # not a term per element (each casadi operation from Python costs ~0.1 ms here)
    def smax_column(self, v) -> Smooth:
        return Smooth(logsumexp(self.k * v) / self.k, 0.0, math.log(v.numel()) / self.k)

    def smin_column(self, v) -> Smooth:
        return Smooth(-logsumexp(-self.k * v) / self.k, -math.log(v.numel()) / self.k, 0.0)

    def time(self, expr) -> Smooth:
        """A temporal predicate, scaled by M so it never caps the spatial robustness."""
        return Smooth(self.M * expr)

    # ---------------------------------------------------------------- state formulas
    def _faces(self, atom: stl.Atom, q):
        """The affine face predicates (unit normals) at q, one SX column (lower faces, then
        upper): their min (atom) or max (negation) is the depth."""
        if atom.region not in self._bounds:
            box = self.regions[atom.region]
            self._bounds[atom.region] = ca.DM(box.lo), ca.DM(box.hi)
        lo, hi = self._bounds[atom.region]
        if atom.negated:
            return ca.vertcat(lo - q, q - hi)
        return ca.vertcat(q - lo, hi - q)

    def point(self, s: stl.Formula, q) -> Smooth:
        """Smooth robustness of state formula s at position q."""
        return self._once(s, q, _AtPoint)

    def hull(self, s: stl.Formula, hull) -> Smooth:
        """Robustness that a whole segment, inside `hull` (timing.SegmentHull: the convex hull of
        its points grown by `inflate`), lies in s (Proposition 4.0.2).

        A box needs every hull point inside; a negated box (a union of half-spaces) needs every
        point inside one common half-space (3.26). '&' is exact, '|' conservative (one disjunct
        for the whole segment).
        """
        return self._once(s, hull, _OverHull)

    def _once(self, s: stl.Formula, where, semantics) -> Smooth:
        """s evaluated by `semantics` at `where` (a point or a hull), built once per pair: each
        F-window of a recurrence asks again for every point, and one shared SX expression is
        differentiated once, where copies grew the NLP's Hessian with every window."""
        key = (id(s), id(where), semantics)
        if key not in self._shared:      # (s and where are kept with it: their ids stay theirs)
            self._shared[key] = (s, where, s.evaluate(semantics(self, where)))
        return self._shared[key][2]

    # ---------------------------------------------------------------- temporal operators
    def eventually(self, s, a, b, q, t, inside=None) -> Smooth:
        """inside: the robustness that each segment lies in s (`hull`), to also count a segment
        whose time span meets [a, b] and whose hull is in s: a control point due in the window is
        then not needed (a stay in s, between points further apart than the window is wide)."""
        n = len(q)
        terms = [self.smin([self.point(s, q[i]), self.time(t[i] - a), self.time(b - t[i])])
                 for i in range(n - 1)]
        terms.append(self.smin([self.point(s, q[-1]), self.time(b - t[-1])]))   # hover counts
        for i, segment in enumerate(inside or ()):
            terms.append(self.smin([segment, self.time(t[i + 1] - a), self.time(b - t[i])]))
        return self.smax(terms)

    def always_terms(self, s, a, b, q, t, hulls, every_segment: bool = False) -> list:
        """One term per segment (and the final hover); G holds iff all are >= 0.

        every_segment drops the time excuses and asks every segment to satisfy s. That is the
        exact condition when the window opens at or before t_0 and is only conservative after b;
        for avoidance it removes an ln(3)/k of error bound from every safety constraint.
        """
        def excused(term, start, end):
            if every_segment:
                return term
            return self.smax([term, self.time(a - end), self.time(start - b)])

        terms = [excused(self.hull(s, hulls[i]), t[i], t[i + 1]) for i in range(len(q) - 1)]
        last = self.point(s, q[-1])
        terms.append(last if every_segment else self.smax([last, self.time(t[-1] - b)]))
        return terms

    def always(self, s, a, b, q, t, hulls) -> Smooth:
        return self.smin(self.always_terms(s, a, b, q, t, hulls))

    def until(self, hold, goal, a, b, q, t, hulls) -> Smooth:
        """hold U[a,b] goal: some control point q_i, due in [a, b], is in `goal`, and every
        segment before it lies in `hold` (q_0 itself for i = 0). Sound: >= 0 with exact min/max
        means hold on [t_0, t_i] (the segments' hulls include both ends) and goal at t_i. The
        last point may also count from when it is reached, as the plan hovers there."""
        n = len(q)
        holds = [self.hull(hold, h) for h in hulls]      # built once: every later term shares them
        terms = []
        for i in range(n):
            before = holds[:i] if i else [self.point(hold, q[0])]
            window = [self.time(b - t[i])] + ([self.time(t[i] - a)] if i < n - 1 else [])
            terms.append(self.smin([self.point(goal, q[i])] + window + before))
        return self.smax(terms)


class _StateSemantics(stl.Semantics):
    """Smooth robustness of a state formula (no time): '&' is a smooth min, '|' a smooth max."""

    def __init__(self, encoder: Encoder):
        self.enc = encoder

    def conjunction(self, values: list) -> Smooth:
        return self.enc.smin(values)

    def disjunction(self, values: list) -> Smooth:
        return self.enc.smax(values)


class _AtPoint(_StateSemantics):
    def __init__(self, encoder: Encoder, q):
        super().__init__(encoder)
        self.q = q

    def atom(self, atom: stl.Atom) -> Smooth:
        faces = self.enc._faces(atom, self.q)
        return self.enc.smax_column(faces) if atom.negated else self.enc.smin_column(faces)


class _OverHull(_StateSemantics):
    def __init__(self, encoder: Encoder, hull):
        super().__init__(encoder)
        self.hull = hull

    def atom(self, atom: stl.Atom) -> Smooth:
        # (faces x points: column i the faces at point i, grown by the hull's inflation)
        grown = ca.horzcat(*[self.enc._faces(atom, p) - self.hull.inflate for p in self.hull.points])
        if atom.negated:     # all points in one common half-space
            return self.enc.smax([self.enc.smin_column(grown[j, :].T) for j in range(grown.shape[0])])
        return self.enc.smin_column(ca.vec(grown))


def always_eventually_windows(a: float, b: float, tau: float, divisions: int) -> list:
    """The sufficient F-windows (lo, hi) for G[a,b] F[0,tau] (see the module docstring)."""
    step = tau / divisions
    count = max(1, int(math.ceil((b - a) / step - 1e-9)))
    return [(a + (j + 1) * step, a + j * step + tau) for j in range(count)]
