"""A reference trajectory indexed by time, as the planner publishes it (MultiDOFJointTrajectory).

The plan's points carry time_from_start relative to header.stamp (the time the plan starts), so
a plan that arrives late is still tracked from where the vehicle should be *now*. Before its
first point the reference is its first point; after its last point it holds the last position
with zero velocity and acceleration.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Reference:
    stamp: float                 # s, mission/ROS time of time_from_start = 0
    offsets: np.ndarray          # (M,) time_from_start, strictly increasing
    positions: np.ndarray        # (M, 3)
    velocities: np.ndarray       # (M, 3)
    accelerations: np.ndarray    # (M, 3)

    def __post_init__(self):
        M = len(self.offsets)
        if M == 0 or any(a.shape != (M, 3) for a in (self.positions, self.velocities, self.accelerations)):
            raise ValueError("a reference needs M >= 1 points with 3D position, velocity, acceleration")
        if M > 1 and np.any(np.diff(self.offsets) <= 0):
            raise ValueError("time_from_start must be strictly increasing")
        if not all(np.all(np.isfinite(a)) for a in (self.offsets, self.positions, self.velocities,
                                                     self.accelerations)):
            raise ValueError("reference contains non-finite values")

    @classmethod
    def hold(cls, position, stamp: float = 0.0) -> "Reference":
        p = np.asarray(position, float).reshape(1, 3)
        z = np.zeros((1, 3))
        return cls(stamp, np.zeros(1), p, z, z)

    @property
    def end_time(self) -> float:
        return self.stamp + float(self.offsets[-1])

    def sample(self, times: np.ndarray):
        """Positions, velocities, accelerations at absolute times (each (len(times), 3))."""
        tau = np.asarray(times, float) - self.stamp
        after = tau > self.offsets[-1]

        def interp(data):
            return np.stack([np.interp(tau, self.offsets, data[:, j]) for j in range(3)], axis=1)

        p = interp(self.positions)
        v = np.where(after[:, None], 0.0, interp(self.velocities))
        a = np.where(after[:, None], 0.0, interp(self.accelerations))
        return p, v, a
