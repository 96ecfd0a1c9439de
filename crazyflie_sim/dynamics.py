"""6-DOF rigid-body Crazyflie (thesis section 2.2, (2.24)-(2.27)), in plain floats.

State: position p and velocity v in the world frame (z up), attitude as a unit quaternion
q = (w, x, y, z) rotating body to world, body rates omega. Inputs: the four motor PWMs.
Motors (X configuration, Crazyswarm2's allocation matrix B0): M1 front-right, M2 back-right,
M3 back-left, M4 front-left; yaw reaction torque -c, +c, -c, +c per newton.

Integration: semi-implicit (symplectic) Euler at the physics rate (>= 500 Hz, default 1 kHz):
rates first from Euler's equation, then the attitude by the exact quaternion exponential of the
new rates (renormalised), then velocity from the thrust along the body z axis, then position
from the new velocity. One force evaluation per step keeps the simulator ~4x faster than RK4,
which the real-time-factor targets need in pure Python; at 1 kHz the fastest mode (the rate
loop, ~170 rad/s) has omega*dt ~ 0.17, well inside the method's stability region, and the
quaternion exponential keeps |q| = 1 to rounding.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .params import GRAVITY, VehicleParams, pwm_to_rpm, rpm_to_force


@dataclass
class RigidBodyState:
    p: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    v: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    q: list = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])
    omega: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpm: list = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])

    def copy(self) -> "RigidBodyState":
        return RigidBodyState(list(self.p), list(self.v), list(self.q), list(self.omega), list(self.rpm))


def rotation_matrix(q) -> tuple:
    """Body-to-world rotation of a unit quaternion (w, x, y, z), row-major 3x3."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def euler_from_quaternion(q) -> tuple:
    """(roll, pitch, yaw) in radians, R = Rz(yaw) Ry(pitch) Rx(roll); +pitch tilts thrust to +x."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> list:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


class RigidBody:
    def __init__(self, params: VehicleParams = VehicleParams(), thrust_factors=None):
        """thrust_factors: per-motor (M1..M4) thrust multipliers, None for nominal motors."""
        self.params = params
        self.Jx, self.Jy, self.Jz = params.inertia
        self.thrust_factors = None if thrust_factors is None else tuple(map(float, thrust_factors))

    def motor_forces(self, state: RigidBodyState, pwm, dt: float) -> list:
        """Advance the motors one step toward the commanded PWM; their thrusts in newtons."""
        tau = self.params.motor_time_constant
        alpha = 1.0 if tau <= 0 else 1.0 - math.exp(-dt / tau)
        rpm = state.rpm
        for i in range(4):
            rpm[i] += alpha * (pwm_to_rpm(pwm[i]) - rpm[i])
        if self.thrust_factors is not None:
            return [rpm_to_force(r) * k for r, k in zip(rpm, self.thrust_factors)]
        return [rpm_to_force(r) for r in rpm]

    def step(self, state: RigidBodyState, pwm, dt: float, force=None) -> None:
        """Advance `state` in place by dt with the motors at `pwm` (four values, 0..65535).

        force: an extra world-frame force in newtons (e.g. wind drag) held over the step, or None."""
        P = self.params
        f1, f2, f3, f4 = self.motor_forces(state, pwm, dt)
        thrust = f1 + f2 + f3 + f4
        # torques from the allocation matrix B0 (2.27)
        tx = P.arm * (-f1 - f2 + f3 + f4)
        ty = P.arm * (-f1 + f2 + f3 - f4)
        tz = P.thrust_to_torque * (-f1 + f2 - f3 + f4)
        wx, wy, wz = state.omega
        # (2.27) J w' = M - w x J w
        wx, wy, wz = (wx + dt * (tx - wy * wz * (self.Jz - self.Jy)) / self.Jx,
                      wy + dt * (ty - wz * wx * (self.Jx - self.Jz)) / self.Jy,
                      wz + dt * (tz - wx * wy * (self.Jy - self.Jx)) / self.Jz)
        state.omega[:] = (wx, wy, wz)
        # (2.26) R' = R [w]x, as q <- q * exp(w dt / 2)
        q = state.q
        angle = math.sqrt(wx * wx + wy * wy + wz * wz) * dt
        if angle > 1e-12:
            s = math.sin(angle / 2) / (angle / dt)
            dw, dx, dy, dz = math.cos(angle / 2), wx * s, wy * s, wz * s
            w0, x0, y0, z0 = q
            q[:] = (w0 * dw - x0 * dx - y0 * dy - z0 * dz, w0 * dx + x0 * dw + y0 * dz - z0 * dy,
                    w0 * dy - x0 * dz + y0 * dw + z0 * dx, w0 * dz + x0 * dy - y0 * dx + z0 * dw)
            n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
            q[:] = (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
        # (2.25) v' = g + R [0 0 F]^T / m (- drag)
        w, x, y, z = q
        bx, by, bz = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)
        a_t = thrust / P.mass
        v, p = state.v, state.p
        drag = P.linear_drag / P.mass
        v[0] += dt * (a_t * bx - drag * v[0])
        v[1] += dt * (a_t * by - drag * v[1])
        v[2] += dt * (a_t * bz - GRAVITY - drag * v[2])
        if force is not None:
            k = dt / P.mass
            v[0] += k * force[0]
            v[1] += k * force[1]
            v[2] += k * force[2]
        # (2.24) p' = v
        x_before, y_before = p[0], p[1]
        p[0] += dt * v[0]
        p[1] += dt * v[1]
        p[2] += dt * v[2]
        if p[2] <= 0.0:
            self._ground(state, thrust, x_before, y_before)

    def _ground(self, state: RigidBodyState, thrust: float, x_before: float, y_before: float) -> None:
        """The floor at z = 0: no sinking; resting (thrust below weight) means no sliding."""
        state.p[2] = 0.0
        if state.v[2] < 0:
            state.v[2] = 0.0
        if thrust < self.params.mass * GRAVITY:
            state.p[0], state.p[1] = x_before, y_before
            state.v[:] = (0.0, 0.0, 0.0)
            state.omega[:] = (0.0, 0.0, 0.0)
            _, _, yaw = euler_from_quaternion(state.q)
            state.q[:] = quaternion_from_euler(0.0, 0.0, yaw)    # sits level on its legs
