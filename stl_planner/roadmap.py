"""Shortest obstacle-free paths among axis-aligned boxes: a visibility graph (numpy + scipy).

The planner's first stage (initial_guess.py) routes its candidate tours on this graph, so the
NLP starts on the right side of every obstacle instead of on the straight line. Nodes are the
corners of the obstacle boxes grown by a clearance (any dimension: 2^d corners a box), clipped
to the workspace and kept if outside every other grown box; two nodes see each other when
the segment between them misses the interior of every grown box. A corner path keeps the
clearance from every obstacle, so it is a route the spline can follow with its hull.

Several clearances are tried, widest first (0.3, 0.15, 0.05 m by default): a narrow passage is
only open at the smaller ones. End points that lie inside a grown box (a start next to an
obstacle) connect to what they can see of the ungrown boxes.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import dijkstra

DEFAULT_CLEARANCES = (0.3, 0.15, 0.05)


def segments_hit_boxes(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For segments p[k] -> q[k] ((n, d) each) and open boxes (lo, hi) ((m, d) each): (n, m)
    booleans, True where the segment passes through a box's interior (slab test)."""
    p, q = np.atleast_2d(p)[:, None, :], np.atleast_2d(q)[:, None, :]
    d = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = (lo[None] - p) / d, (hi[None] - p) / d
    parallel = np.abs(d) < 1e-12
    inside_slab = (p > lo[None]) & (p < hi[None])
    t_in = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(u, v))
    t_out = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(u, v))
    enter = np.maximum(t_in.max(axis=2), 0.0)
    leave = np.minimum(t_out.min(axis=2), 1.0)
    return leave - enter > 1e-9


class Roadmap:
    """Visibility graph of the boxes `obstacles` ((lo, hi) pairs) grown by `clearance`."""

    def __init__(self, obstacles: list, workspace, clearance: float):
        self.clearance = clearance
        dim = len(workspace.lo)
        self.lo = np.array([b.lo for b in obstacles], float).reshape(len(obstacles), dim)
        self.hi = np.array([b.hi for b in obstacles], float).reshape(len(obstacles), dim)
        self.grown_lo, self.grown_hi = self.lo - clearance, self.hi + clearance
        corners = []
        for k in range(len(obstacles)):
            for bits in range(2 ** dim):
                pick = [(bits >> j) & 1 for j in range(dim)]
                corners.append(np.where(pick, self.grown_hi[k], self.grown_lo[k]))
        # a corner beyond the workspace is pulled back onto its boundary (a box as tall as the
        # room is passed beside, not above)
        nodes = np.clip(np.array(corners, float).reshape(-1, dim), workspace.lo, workspace.hi)
        free = ~self.inside(nodes, self.grown_lo, self.grown_hi)
        self.nodes = np.unique(nodes[free], axis=0)
        n = len(self.nodes)
        self.graph = np.zeros((n, n))
        if n:
            i, j = np.triu_indices(n, 1)
            ok = ~self._blocked(self.nodes[i], self.nodes[j], grown=True)
            dist = np.linalg.norm(self.nodes[i] - self.nodes[j], axis=1)
            self.graph[i[ok], j[ok]] = self.graph[j[ok], i[ok]] = np.maximum(dist[ok], 1e-9)

    @staticmethod
    def inside(points, lo, hi) -> np.ndarray:
        points = np.atleast_2d(points)
        return np.any(np.all((points[:, None] > lo[None] + 1e-9) & (points[:, None] < hi[None] - 1e-9), axis=2), axis=1)

    def _blocked(self, p, q, grown: bool) -> np.ndarray:
        if not len(self.lo):
            return np.zeros(len(np.atleast_2d(p)), bool)
        lo, hi = (self.grown_lo, self.grown_hi) if grown else (self.lo, self.hi)
        return segments_hit_boxes(p, q, lo + 1e-7, hi - 1e-7).any(axis=1)

    def _sees(self, point) -> np.ndarray:
        """Which nodes the point sees: through grown boxes if it is outside all of them, else
        through the obstacles themselves."""
        grown = not self.inside(point, self.grown_lo, self.grown_hi)[0] if len(self.lo) else True
        pts = np.repeat(np.atleast_2d(point), len(self.nodes), axis=0)
        return ~self._blocked(pts, self.nodes, grown) if len(self.nodes) else np.zeros(0, bool)

    def path(self, p, q) -> tuple[list, float] | None:
        """(waypoints after p up to and including q, length), or None if q cannot be reached."""
        p, q = np.asarray(p, float), np.asarray(q, float)
        if not self._blocked(p, q, grown=False)[0]:
            end_grown = (len(self.lo) == 0 or not (self.inside(p, self.grown_lo, self.grown_hi)[0]
                                                  or self.inside(q, self.grown_lo, self.grown_hi)[0]))
            if not end_grown or not self._blocked(p, q, grown=True)[0]:
                return [q], float(np.linalg.norm(q - p))
        n = len(self.nodes)
        if not n:
            return None
        graph = np.zeros((n + 2, n + 2))
        graph[:n, :n] = self.graph
        for k, point in ((n, p), (n + 1, q)):
            seen = self._sees(point)
            dist = np.maximum(np.linalg.norm(self.nodes - point, axis=1), 1e-9)
            graph[k, :n][seen] = dist[seen]
            graph[:n, k][seen] = dist[seen]
        dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
        if not np.isfinite(dist[n + 1]):
            return None
        chain, k = [], n + 1
        while k != n:
            chain.append(k)
            k = pred[k]
        chain.reverse()
        waypoints = [self.nodes[k] if k < n else q for k in chain]
        return waypoints, float(dist[n + 1])


class Roadmaps:
    """Roadmaps at several clearances; a path uses the widest clearance that reaches."""

    def __init__(self, obstacles: list, workspace, clearances=DEFAULT_CLEARANCES):
        self.maps = [Roadmap(obstacles, workspace, c) for c in clearances]
        self._cache: dict = {}

    def path(self, p, q) -> tuple[list, float] | None:
        key = (tuple(np.round(p, 6)), tuple(np.round(q, 6)))
        if key not in self._cache:
            found = None
            for roadmap in self.maps:
                found = roadmap.path(p, q)
                if found is not None:
                    break
            self._cache[key] = found
        return self._cache[key]
