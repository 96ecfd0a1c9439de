"""Other vehicles' plans as moving obstacles (fleets), free of ROS.

A peer is another vehicle of the same world; its planner publishes its plan, and this planner
keeps at least `separation_m` from where that plan says the peer will be at the same moment.
Times are in this planner's mission time (the node converts the peer's stamps).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_SEPARATION_M = 0.3   # Crazyflie 2.1: 92 mm motor to motor, plus downwash and tracking error


@dataclass(frozen=True)
class PeerPlan:
    """Where another vehicle plans to be: positions (M, dim) at increasing mission times (M,).
    Before its first time and after its last the peer is taken to hold that position."""
    name: str
    times: np.ndarray
    positions: np.ndarray

    def __post_init__(self):
        times = np.asarray(self.times, float).reshape(-1)
        positions = np.asarray(self.positions, float)
        if positions.ndim != 2 or positions.shape[0] != times.size or times.size == 0:
            raise ValueError(f"peer {self.name}: expected M times and M positions, got "
                             f"{times.shape} and {positions.shape}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ValueError(f"peer {self.name}: non-finite times or positions")
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"peer {self.name}: times must increase")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)

    def position_at(self, t) -> np.ndarray:
        """Positions at times `t` (shape (K,) -> (K, dim)), linear between samples."""
        t = np.atleast_1d(np.asarray(t, float))
        return np.stack([np.interp(t, self.times, self.positions[:, j])
                         for j in range(self.positions.shape[1])], axis=1)


def min_distance(times: np.ndarray, positions: np.ndarray, peers) -> float:
    """The smallest distance between a trajectory (positions (K, dim) at `times`) and the peers'
    plans at the same moments (inf without peers). Dimensions beyond the shorter of the two are
    ignored (a 2D plan beside a 3D one is compared in the plane)."""
    best = np.inf
    for peer in peers:
        other = peer.position_at(times)
        d = min(other.shape[1], positions.shape[1])
        best = min(best, float(np.min(np.linalg.norm(positions[:, :d] - other[:, :d], axis=1))))
    return best


class PeerGrid:
    """How the planner's NLP sees its peers: each peer's positions on one fixed grid of mission
    times over [0, horizon], a parameter of the NLP (so a new peer plan needs no rebuild), and
    linear interpolation between grid points. An empty peer slot sits FAR_M away."""
    SPACING_S = 0.2              # a Crazyflie at 1 m/s moves 0.2 m between grid points
    MAX_POINTS = 2001
    FRACTIONS = tuple(np.arange(8) / 8)   # where each segment of a plan is checked
    FAR_M = 1.0e3

    def __init__(self, horizon: float, dim: int, slots: int):
        count = int(min(self.MAX_POINTS, math.ceil(horizon / self.SPACING_S) + 1))
        self.times = np.linspace(0.0, float(horizon), max(count, 2))
        self.dim, self.slots = dim, slots
        self.size = slots * self.times.size * dim

    def slice(self, slot: int) -> slice:
        n = self.times.size * self.dim
        return slice(slot * n, (slot + 1) * n)

    def values(self, peers) -> np.ndarray:
        """The NLP parameter for `peers` (at most `slots`): positions interleaved per grid time."""
        peers = list(peers)
        if len(peers) > self.slots:
            raise ValueError(f"{len(peers)} peers, but the planner was built for at most {self.slots}")
        out = np.full((self.slots, self.times.size, self.dim), self.FAR_M)
        for j, peer in enumerate(peers):
            if peer.positions.shape[1] < self.dim:
                raise ValueError(f"peer {peer.name}: {peer.positions.shape[1]}D plan beside a {self.dim}D one")
            out[j] = peer.position_at(self.times)[:, :self.dim]
        return out.reshape(-1)
