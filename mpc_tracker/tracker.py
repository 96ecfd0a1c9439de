"""One MPC tick with every fallback the node needs, free of ROS.

Modes, in order of precedence:
  no_odometry       no state yet: zero thrust (motors stay off; it also releases the lock)
  unlock            first state, on the ground: one zero-thrust setpoint releases the firmware's
                    thrust lock (a vehicle already in the air was unlocked before it took off,
                    and a zero-thrust setpoint would cut its motors)
  stale_odometry    no (finite) state newer than `odom_timeout_s`: level attitude, hover thrust
  no_reference      nothing to track yet: hold the position where the vehicle is
  stale_reference   the reference ended more than `reference_timeout_s` ago: hold position
  reference_ended   past the last point: track its last point (the reference holds it)
  tracking          following the reference
and when the QP fails: `fallback_previous` replays the previous solution shifted by the ticks
since it was computed (up to `max_replay_ticks`), then `fallback_hold` commands level hover.
Whatever happens, the command is finite.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from .conversion import ConversionParams, LegacyCommand, acceleration_to_command, hover_command
from .mpc import WEIGHTS, DoubleIntegratorMPC, Limits, MPCConfig
from .reference import Reference


@dataclass(frozen=True)
class TrackerConfig:
    mpc: MPCConfig = field(default_factory=MPCConfig)
    limits: Limits = field(default_factory=Limits)
    conversion: ConversionParams = field(default_factory=ConversionParams)
    odom_timeout_s: float = 0.25
    reference_timeout_s: float = 1.0
    command_lookahead_s: float = 0.0   # send the input planned this far ahead (actuation delay)
    yaw_gain: float = 2.0              # yaw-rate command [deg/s] per deg of yaw error (yaw ref 0)
    max_replay_ticks: int = 10
    ground_height: float = 0.05        # below this the vehicle is on the ground (unlock first)


@dataclass(frozen=True)
class VehicleState:
    time: float
    position: np.ndarray     # world
    velocity: np.ndarray     # world
    yaw: float               # rad


def vehicle_state(stamp: float, position, quaternion, body_velocity) -> VehicleState:
    """The state in an odometry message (pose in the world, twist in the body frame, REP-105);
    ValueError with the reason if a number is not finite (the message is then refused)."""
    from crazyflie_sim.dynamics import euler_from_quaternion, rotation_matrix

    for what, values in (("position", position), ("orientation", quaternion),
                         ("velocity", body_velocity), ("stamp", (stamp,))):
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"odometry {what} is not finite: {tuple(values)}")
    norm = math.sqrt(sum(v * v for v in quaternion))
    quat = tuple(v / norm for v in quaternion) if norm > 1e-9 else (1.0, 0.0, 0.0, 0.0)
    R = rotation_matrix(quat)
    world_v = np.array([sum(R[i][j] * body_velocity[j] for j in range(3)) for i in range(3)])
    return VehicleState(float(stamp), np.asarray(position, float), world_v, euler_from_quaternion(quat)[2])


@dataclass
class TickResult:
    command: LegacyCommand
    mode: str
    solver_status: str = ""
    solve_time: float = 0.0
    iterations: int = -1
    tracking_error: float = float("nan")
    predicted: np.ndarray | None = None     # (N+1, 3) predicted positions from now
    widened: bool = False


class Tracker:
    def __init__(self, config: TrackerConfig = TrackerConfig()):
        self.cfg = config
        self.mpc = DoubleIntegratorMPC(config.mpc)
        self.limits = config.limits
        self.reference: Reference | None = None
        self.hold: Reference | None = None       # the hold point of the current hold episode
        self.unlocked = False
        self.u_prev = np.zeros(3)
        self._last_solution: tuple[float, np.ndarray] | None = None   # (time, inputs (N, 3))
        self._lookahead = int(round(config.command_lookahead_s / config.mpc.dt))

    def set_reference(self, ref: Reference):
        self.reference = ref
        self.hold = None

    def set_limits(self, limits: Limits):
        self.limits = limits

    def update(self, **changes):
        """Change settings while flying, from the next tick on: the MPC's cost weights (WEIGHTS;
        the QP is not rebuilt), a ConversionParams field (mass, max_angle_deg, thrust_trim,
        tilt_compensation) or a TrackerConfig field other than `mpc`, `limits` (set_limits) and
        `conversion`. ValueError naming what cannot change (the QP's size and solver, dt,
        horizon: a new Tracker) or a weight out of range; nothing changes then."""
        weights = {k: v for k, v in changes.items() if k in WEIGHTS}
        conversion = {k: v for k, v in changes.items() if k in {f.name for f in fields(ConversionParams)}}
        own = {f.name for f in fields(TrackerConfig)} - {"mpc", "limits", "conversion"}
        rest = {k: v for k, v in changes.items() if k in own}
        unknown = set(changes) - set(weights) - set(conversion) - set(rest)
        if unknown:
            raise ValueError(f"cannot change while flying: {', '.join(sorted(unknown))}")
        cfg = replace(self.cfg, conversion=replace(self.cfg.conversion, **conversion), **rest)
        if weights:
            self.mpc.set_weights(**weights)          # checks them; raises before anything changed
        self.cfg = replace(cfg, mpc=self.mpc.cfg)
        self._lookahead = int(round(self.cfg.command_lookahead_s / self.cfg.mpc.dt))

    def tick(self, now: float, state: VehicleState | None) -> TickResult:
        if state is None and not self.unlocked:
            return TickResult(LegacyCommand(0.0, 0.0, 0.0, 0.0), "no_odometry")
        if not self.unlocked:
            self.unlocked = True
            if state.position[2] < self.cfg.ground_height:
                return TickResult(LegacyCommand(0.0, 0.0, 0.0, 0.0), "unlock")
        if (state is None or now - state.time > self.cfg.odom_timeout_s
                or not (np.all(np.isfinite(state.position)) and np.all(np.isfinite(state.velocity))
                        and math.isfinite(state.yaw))):
            self._last_solution = None
            return TickResult(hover_command(self.cfg.conversion), "stale_odometry")
        ref, mode = self._active_reference(now, state)
        N, dt = self.cfg.mpc.horizon, self.cfg.mpc.dt
        times = now + dt * np.arange(N + 1)
        p_ref, v_ref, a_ref = ref.sample(times)
        x0 = np.concatenate([state.position, state.velocity])
        sol = self.mpc.solve(x0, p_ref, v_ref, a_ref[:N], self.u_prev, self.limits)
        err = float(np.linalg.norm(state.position - p_ref[0]))
        if sol.success:
            self._last_solution = (now, sol.u)
            u = sol.u[min(self._lookahead, N - 1)]
            result = TickResult(self._command(u, state), mode, sol.status, sol.solve_time,
                                sol.iterations, err, sol.x[:, :3], sol.widened)
        else:
            result = self._fallback(now, state, sol.status, sol.solve_time, err)
            u = None
        if not result.command.is_finite():
            result = TickResult(hover_command(self.cfg.conversion), "fallback_hold", sol.status,
                                sol.solve_time, -1, err)
        if u is not None and result.mode != "fallback_hold":
            self.u_prev = np.asarray(u, float)
        return result

    def _active_reference(self, now: float, state: VehicleState) -> tuple[Reference, str]:
        ref = self.reference
        if ref is not None and now <= ref.end_time + self.cfg.reference_timeout_s:
            self.hold = None
            return ref, ("tracking" if now <= ref.end_time else "reference_ended")
        if self.hold is None:
            self.hold = Reference.hold(state.position, now)
        return self.hold, ("no_reference" if ref is None else "stale_reference")

    def _command(self, u, state: VehicleState) -> LegacyCommand:
        yaw_rate = -self.cfg.yaw_gain * math.degrees(state.yaw)
        return acceleration_to_command(u, state.yaw, yaw_rate, self.cfg.conversion)

    def _fallback(self, now, state, status, solve_time, err) -> TickResult:
        if self._last_solution is not None:
            t_sol, inputs = self._last_solution
            k = int(round((now - t_sol) / self.cfg.mpc.dt)) + self._lookahead
            if 0 < k - self._lookahead <= self.cfg.max_replay_ticks and k < len(inputs):
                self.u_prev = inputs[k]
                return TickResult(self._command(inputs[k], state), "fallback_previous", status,
                                  solve_time, -1, err)
        self.mpc.reset()
        return TickResult(hover_command(self.cfg.conversion), "fallback_hold", status, solve_time, -1, err)
