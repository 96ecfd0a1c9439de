"""Other vehicles' plans as moving obstacles (fleets), free of ROS.

A peer is another vehicle of the same world; its planner publishes its plan, and this planner
keeps at least `separation_m` from where that plan says the peer will be at the same moment.
Times are in this planner's mission time (the node converts the peer's stamps).
"""
from __future__ import annotations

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

    def velocity_at(self, t) -> np.ndarray:
        """Velocities at times `t` (K, dim): the slope of the segment each time falls in, zero
        before the first time and after the last."""
        t = np.atleast_1d(np.asarray(t, float))
        out = np.zeros((t.size, self.positions.shape[1]))
        if self.times.size < 2:
            return out
        seg = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.size - 2)
        slope = np.diff(self.positions, axis=0) / np.diff(self.times)[:, None]
        inside = (t >= self.times[0]) & (t < self.times[-1])
        out[inside] = slope[seg[inside]]
        return out

    def position_at(self, t) -> np.ndarray:
        """Positions at times `t` (shape (K,) -> (K, dim)), linear between samples."""
        t = np.atleast_1d(np.asarray(t, float))
        return np.stack([np.interp(t, self.times, self.positions[:, j])
                         for j in range(self.positions.shape[1])], axis=1)

    def peak_speed(self, t, half_width, dim: int | None = None) -> np.ndarray:
        """The fastest the plan moves (in its first `dim` dimensions; None: all) within
        half_width[k] of each time t[k] (K,): the steepest of the segments that window meets."""
        t = np.atleast_1d(np.asarray(t, float))
        half_width = np.broadcast_to(np.asarray(half_width, float), t.shape)
        if self.times.size < 2:
            return np.zeros(t.size)
        speeds = np.linalg.norm(np.diff(self.positions[:, :dim], axis=0), axis=1) / np.diff(self.times)
        first = np.searchsorted(self.times, t - half_width, side="right") - 1    # (K,)
        last = np.searchsorted(self.times, t + half_width, side="left")
        segment = np.arange(speeds.size)
        # (one mask over every window and segment: a loop over the windows was 0.2 ms a peer,
        # at each relinearisation of every replan)
        meets = (segment >= first[:, None]) & (segment < last[:, None])
        return np.where(meets, speeds, 0.0).max(axis=1)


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


CHECK_DT = 0.02          # s: the exact separation check's sampling (the MPC's period)
SEPARATION_TOLERANCE_M = 1e-3


def spline_distance(spline, t_from: float, horizon: float, peers) -> float:
    """The smallest distance between a plan's spline, from t_from to the horizon (it hovers at
    its last point after its last time), and the peers' plans, every CHECK_DT."""
    end = spline.t_end
    times = np.arange(t_from, max(horizon, end) + CHECK_DT, CHECK_DT)
    return min_distance(times, spline(np.minimum(times, end)), peers)


SAMPLE_FRACTIONS = tuple(np.arange(8) / 8)   # where the planner checks each segment of a plan
FAR_M = 1.0e3                                # an empty peer slot sits this far away, at rest


def peer_columns(dim: int) -> int:
    """Parameters per peer and sample in the planner's NLP (linearised_peers)."""
    return 2 * dim + 2


def linearised_peers(peers, times, dim: int, slots: int, half_widths=0.0) -> np.ndarray:
    """The planner's peer parameters: for each of `slots` peers and each sample time t^ in
    `times`, (t^, position, velocity, peak speed) of the peer's plan there (columns of
    2 dim + 2): the planner takes the peer at p + v (t - t^), moving at most at the peak speed
    (PeerPlan.peak_speed within half_widths of t^) between samples. Empty slots FAR_M away,
    at rest."""
    peers = list(peers)
    if len(peers) > slots:
        raise ValueError(f"{len(peers)} peers, but the planner was built for at most {slots}")
    out = np.zeros((slots, len(times), peer_columns(dim)))
    out[:, :, 0] = times
    out[:, :, 1:1 + dim] = FAR_M
    for j, peer in enumerate(peers):
        if peer.positions.shape[1] < dim:
            raise ValueError(f"peer {peer.name}: {peer.positions.shape[1]}D plan beside a {dim}D one")
        out[j, :, 1:1 + dim] = peer.position_at(times)[:, :dim]
        out[j, :, 1 + dim:1 + 2 * dim] = peer.velocity_at(times)[:, :dim]
        out[j, :, 1 + 2 * dim] = peer.peak_speed(times, half_widths, dim)
    return out.reshape(-1)
