"""Optional, seeded disturbances for the simulator (pure Python + numpy, no ROS).

All off by default; then the simulator takes exactly its undisturbed code path (bit-identical).

* Wind: a constant world-frame vector plus gusts, each axis a first-order Gauss-Markov process
  (the Dryden longitudinal spectrum is exactly first order, tau = L/V) with RMS `gust_rms` and
  correlation time `gust_time_constant`, discretised exactly: g <- a g + rms sqrt(1 - a^2) n,
  a = exp(-dt/tau), started from its stationary distribution. It acts as rotor drag on the body,
  F = c_d (v_wind - v) in the world frame (c_d: params.WIND_DRAG_COEFFICIENT, Förster 2015,
  linearised at hover). With wind on, the vehicle's own airspeed is damped by the same term.
* Motor thrust mismatch: each motor's thrust times a factor, given explicitly or drawn once from
  N(1, motor_thrust_std) (clipped at 0).
* Payload: extra mass (kg) as a point mass `payload_offset` metres below the centre of mass on the
  body z axis: adds m_p M / (M + m_p) d^2 to Jxx and Jyy (parallel axis about the combined centre);
  the thrust still acts through it, so no torque. The onboard controller is not told (that is the
  point: the nominal hover command now sags).
* Pose noise and latency (PoseSensor): Gaussian noise on position, velocity and yaw of what the
  node publishes, and a fixed delay buffer over the true state history.

Randomness: one numpy SeedSequence(seed), spawned into three independent streams (motor factors,
gusts, pose noise), each a numpy.random.default_rng; so the publish rate of the node cannot
change the wind, and the same seed gives bit-identical flights. seed=None is refused whenever any
disturbance is on.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from . import params as P

_GUST_BLOCK = 1024          # gust normals drawn per numpy call (one call per ~1 s at 1 kHz)


def _finite(*xs) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


@dataclass(frozen=True)
class DisturbanceConfig:
    seed: int | None = None            # required (an int) as soon as anything below is on
    # wind, world frame (z up)
    wind: tuple = (0.0, 0.0, 0.0)      # m/s, constant wind velocity
    gust_rms: float = 0.0              # m/s, RMS of the gust on each axis (0: no gusts)
    gust_time_constant: float = 1.0    # s, gust correlation time (Dryden L/V)
    drag_coefficient: float = P.WIND_DRAG_COEFFICIENT   # N per m/s of relative air speed
    # motors
    motor_thrust_std: float = 0.0      # std of the per-motor thrust factor drawn from N(1, std)
    motor_thrust_factors: tuple | None = None   # explicit (M1..M4) factors; overrides the std
    # payload
    payload_mass: float = 0.0          # kg added to the vehicle
    payload_offset: float = 0.0        # m below the centre of mass (0: inertia unchanged)
    # what the node publishes (PoseSensor)
    pose_position_std: float = 0.0     # m, per axis
    pose_velocity_std: float = 0.0     # m/s, per axis
    pose_yaw_std: float = 0.0          # rad (rotation about world z; roll/pitch exact)
    pose_latency: float = 0.0          # s, fixed delay of pose and odometry

    def active(self) -> dict:
        """The settings that differ from their defaults (what a report should say was on)."""
        from dataclasses import fields

        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "seed" and value != f.default:
                out[f.name] = list(value) if isinstance(value, tuple) else value
        if out:
            out["seed"] = self.seed
        return out

    def __post_init__(self):
        wind = tuple(float(w) for w in self.wind)
        object.__setattr__(self, "wind", wind)
        if len(wind) != 3 or not _finite(*wind):
            raise ValueError("wind must be three finite numbers (m/s)")
        nonneg = ("gust_rms", "drag_coefficient", "motor_thrust_std", "payload_mass",
                  "payload_offset", "pose_position_std", "pose_velocity_std", "pose_yaw_std",
                  "pose_latency")
        for name in nonneg:
            val = getattr(self, name)
            if not _finite(val) or val < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {val!r}")
        if not _finite(self.gust_time_constant) or self.gust_time_constant <= 0:
            raise ValueError("gust_time_constant must be > 0")
        if self.motor_thrust_factors is not None:
            f = tuple(float(x) for x in self.motor_thrust_factors)
            if len(f) != 4 or not _finite(*f) or min(f) < 0:
                raise ValueError("motor_thrust_factors must be four finite numbers >= 0")
            object.__setattr__(self, "motor_thrust_factors", f)
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)
                                      or self.seed < 0):
            raise ValueError("seed must be a non-negative int")
        if self.seed is None and self.any_on:
            raise ValueError("disturbances are on but seed is None: give an explicit int seed "
                             "so the flight can be repeated")

    @property
    def wind_on(self) -> bool:
        return any(w != 0.0 for w in self.wind) or self.gust_rms > 0

    @property
    def motors_on(self) -> bool:
        if self.motor_thrust_factors is not None:
            return any(f != 1.0 for f in self.motor_thrust_factors)
        return self.motor_thrust_std > 0

    @property
    def payload_on(self) -> bool:
        return self.payload_mass > 0

    @property
    def pose_on(self) -> bool:
        return (self.pose_position_std > 0 or self.pose_velocity_std > 0 or self.pose_yaw_std > 0
                or self.pose_latency > 0)

    @property
    def any_on(self) -> bool:
        return self.wind_on or self.motors_on or self.payload_on or self.pose_on


def loaded_vehicle(vehicle: P.VehicleParams, payload_mass: float, payload_offset: float = 0.0):
    """The vehicle with a point-mass payload payload_offset below its centre of mass."""
    if payload_mass <= 0:
        return vehicle
    m = vehicle.mass
    extra = payload_mass * m / (m + payload_mass) * payload_offset ** 2
    jx, jy, jz = vehicle.inertia
    return replace(vehicle, mass=m + payload_mass, inertia=(jx + extra, jy + extra, jz))


class Disturbances:
    """The physical disturbances for one flight; the simulator steps it once per physics step.

    vehicle: the true vehicle (with payload); thrust_factors: per-motor factors or None;
    force(v): the wind drag force (world frame, N) for this step, then advances the gusts by dt
    (None when there is no wind)."""

    def __init__(self, config: DisturbanceConfig, vehicle: P.VehicleParams, dt: float):
        self.config, self.dt = config, dt
        seq = np.random.SeedSequence(config.seed if config.seed is not None else 0)
        motor_seq, gust_seq, pose_seq = seq.spawn(3)
        self._pose_seq = pose_seq
        self.vehicle = loaded_vehicle(vehicle, config.payload_mass, config.payload_offset)
        self.thrust_factors = None
        if config.motor_thrust_factors is not None:
            if config.motors_on:
                self.thrust_factors = config.motor_thrust_factors
        elif config.motor_thrust_std > 0:
            draw = np.random.default_rng(motor_seq).normal(1.0, config.motor_thrust_std, 4)
            self.thrust_factors = tuple(max(float(x), 0.0) for x in draw)
        self.wind_on = config.wind_on
        self._rms = config.gust_rms
        self._a = math.exp(-dt / config.gust_time_constant)
        self._b = config.gust_rms * math.sqrt(1.0 - self._a * self._a)
        self._gust_rng = np.random.default_rng(gust_seq)
        self._block, self._k = None, _GUST_BLOCK
        self.gust = [0.0, 0.0, 0.0]
        if self._rms > 0:
            self.gust = [float(x) for x in self._rms * self._gust_rng.standard_normal(3)]

    def wind_velocity(self) -> tuple:
        w = self.config.wind
        return (w[0] + self.gust[0], w[1] + self.gust[1], w[2] + self.gust[2])

    def force(self, v) -> list | None:
        if not self.wind_on:
            return None
        cd = self.config.drag_coefficient
        wx, wy, wz = self.wind_velocity()
        f = [cd * (wx - v[0]), cd * (wy - v[1]), cd * (wz - v[2])]
        if self._rms > 0:
            if self._k >= _GUST_BLOCK:
                self._block = self._gust_rng.standard_normal((_GUST_BLOCK, 3)).tolist()
                self._k = 0
            n = self._block[self._k]
            self._k += 1
            a, b, g = self._a, self._b, self.gust
            g[0], g[1], g[2] = a * g[0] + b * n[0], a * g[1] + b * n[1], a * g[2] + b * n[2]
        return f

    def pose_sensor(self) -> "PoseSensor":
        c = self.config
        return PoseSensor(c.pose_position_std, c.pose_velocity_std, c.pose_yaw_std,
                          c.pose_latency, np.random.default_rng(self._pose_seq))


class PoseSensor:
    """Measured pose/odometry: the true state `latency` seconds ago plus Gaussian noise.

    record(t, state) stores the true state (call it at least every physics step while latency > 0;
    times non-decreasing); measure(t) returns a simulator.Measurement stamped t holding the latest
    recorded state at or before t - latency (zero-order hold; before the history starts, the
    oldest one), with N(0, std) added to each position and velocity axis and a rotation by
    N(0, yaw_std) about world z (adds exactly that to the yaw, keeps roll and pitch). Body rates
    are delayed, not noised. Queries must be non-decreasing in t (older samples are dropped).
    Every measure() draws seven normals, whatever the stds, so the stream does not depend on
    which noises are on. `sample_time` is the true time of the last returned sample."""

    def __init__(self, position_std=0.0, velocity_std=0.0, yaw_std=0.0, latency=0.0, rng=None):
        if rng is None:
            raise ValueError("PoseSensor needs an explicit numpy Generator (seeded)")
        for name, val in (("position_std", position_std), ("velocity_std", velocity_std),
                          ("yaw_std", yaw_std), ("latency", latency)):
            if not _finite(val) or val < 0:
                raise ValueError(f"{name} must be finite and >= 0")
        self.position_std, self.velocity_std = float(position_std), float(velocity_std)
        self.yaw_std, self.latency = float(yaw_std), float(latency)
        self.rng = rng
        self._buf = deque()
        self.sample_time = None

    def record(self, t: float, state) -> None:
        self._buf.append((t, tuple(state.p), tuple(state.v), tuple(state.q), tuple(state.omega)))

    def clear(self) -> None:
        """Forget the history (after the simulator resets a non-finite state)."""
        self._buf.clear()

    def measure(self, t: float):
        from .simulator import Measurement      # (simulator imports this module)
        buf = self._buf
        if not buf:
            raise ValueError("PoseSensor.measure before any record")
        target = t - self.latency + 1e-9        # tolerance for t = steps * dt rounding
        while len(buf) >= 2 and buf[1][0] <= target:
            buf.popleft()
        ts, p, v, q, omega = buf[0]
        self.sample_time = ts
        n = self.rng.standard_normal(7).tolist()
        sp, sv = self.position_std, self.velocity_std
        pos = (p[0] + sp * n[0], p[1] + sp * n[1], p[2] + sp * n[2])
        vel = (v[0] + sv * n[3], v[1] + sv * n[4], v[2] + sv * n[5])
        dyaw = self.yaw_std * n[6]
        if dyaw != 0.0:
            c, s = math.cos(dyaw / 2), math.sin(dyaw / 2)
            w, x, y, z = q
            q = (c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w)
        return Measurement(t, pos, vel, tuple(q), omega)
