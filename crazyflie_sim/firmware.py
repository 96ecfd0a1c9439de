"""The Crazyflie firmware's legacy attitude path, as the real aircraft runs it.

Legacy setpoint (roll, pitch [deg], yaw rate [deg/s], thrust [PWM]) -> attitude PID (500 Hz) ->
rate PID -> legacy mixer -> per-motor PWM clipped to 0..65535. Plus the two behaviours users
meet on the real vehicle: the thrust lock (no thrust until one zero-thrust setpoint arrives) and
the commander watchdog (level out after 0.5 s without setpoints, motors off after 2 s).

Axes are the simulator's physical ones: +roll about +x (tilts thrust toward -y), +pitch about +y
(toward +x), +yaw rate about +z. The firmware internally flips pitch (and yaw) to its legacy
convention and flips them back in its mixer; doing neither gives the same motor commands.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from . import params as P


class PID:
    """Firmware pid.c: output = kp e + ki int(e) + kd de/dt, integral clamped to +-i_limit."""

    def __init__(self, kp: float, ki: float, kd: float, i_limit: float, dt: float):
        self.kp, self.ki, self.kd, self.i_limit, self.dt = kp, ki, kd, i_limit, dt
        self.reset()

    def reset(self):
        self.integral = 0.0
        self.prev_error = 0.0

    def update(self, error: float) -> float:
        self.integral = min(max(self.integral + error * self.dt, -self.i_limit), self.i_limit)
        derivative = (error - self.prev_error) / self.dt
        self.prev_error = error
        return self.kp * error + self.ki * self.integral + self.kd * derivative


class LowPass2:
    """Second-order Butterworth low-pass, the firmware's lpf2p (filter.c)."""

    def __init__(self, sample_hz: float, cutoff_hz: float):
        fr = sample_hz / cutoff_hz
        ohm = math.tan(math.pi / fr)
        c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
        self.b0 = ohm * ohm / c
        self.b1 = 2.0 * self.b0
        self.b2 = self.b0
        self.a1 = 2.0 * (ohm * ohm - 1.0) / c
        self.a2 = (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c
        self.d1 = self.d2 = 0.0

    def apply(self, x: float) -> float:
        d0 = x - self.d1 * self.a1 - self.d2 * self.a2
        y = d0 * self.b0 + self.d1 * self.b1 + self.d2 * self.b2
        self.d2, self.d1 = self.d1, d0
        return y


def _int16(x: float) -> float:
    return min(max(x, -32768.0), 32767.0)


@dataclass
class LegacySetpoint:
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_rate_deg: float = 0.0
    thrust: float = 0.0

    def is_valid(self) -> bool:
        vals = (self.roll_deg, self.pitch_deg, self.yaw_rate_deg, self.thrust)
        return (all(math.isfinite(v) for v in vals)
                and abs(self.roll_deg) <= P.MAX_ANGLE_DEG and abs(self.pitch_deg) <= P.MAX_ANGLE_DEG
                and abs(self.yaw_rate_deg) <= P.MAX_YAW_RATE_DEG
                and 0.0 <= self.thrust <= P.MAX_THRUST_CMD)


class OnboardController:
    """Attitude + rate PID and legacy mixer at `rate_hz`, with thrust lock and watchdog."""

    def __init__(self, rate_hz: float = P.ATTITUDE_RATE_HZ, thrust_locked: bool = True):
        dt = 1.0 / rate_hz
        self.dt = dt
        self.roll = PID(P.ATTITUDE_KP, P.ATTITUDE_KI, P.ATTITUDE_KD, P.ATTITUDE_ILIMIT, dt)
        self.pitch = PID(P.ATTITUDE_KP, P.ATTITUDE_KI, P.ATTITUDE_KD, P.ATTITUDE_ILIMIT, dt)
        self.roll_rate = PID(P.RATE_KP, P.RATE_KI, P.RATE_KD, P.RATE_ILIMIT, dt)
        self.pitch_rate = PID(P.RATE_KP, P.RATE_KI, P.RATE_KD, P.RATE_ILIMIT, dt)
        self.yaw_rate = PID(P.YAW_RATE_KP, P.YAW_RATE_KI, P.YAW_RATE_KD, P.YAW_RATE_ILIMIT, dt)
        # the gyro reaches the rate loop through the IMU driver's 80 Hz low-pass
        # (sensors_bmi088_bmp3xx.c, GYRO_LPF_CUTOFF_FREQ)
        self.gyro_filters = [LowPass2(rate_hz, P.GYRO_LPF_CUTOFF_HZ) for _ in range(3)]
        self.thrust_locked = thrust_locked
        self.setpoint = LegacySetpoint()
        self.last_setpoint_time: float | None = None
        self.rejected = 0
        self.pwm = [0.0, 0.0, 0.0, 0.0]

    def command(self, sp: LegacySetpoint, now: float) -> bool:
        """Accept a setpoint at time `now`; False (and counted) if it is non-finite or out of range."""
        if not sp.is_valid():
            self.rejected += 1
            return False
        if self.thrust_locked and sp.thrust == 0.0:
            self.thrust_locked = False
        self.setpoint = sp
        self.last_setpoint_time = now
        return True

    def watchdog_state(self, now: float) -> str:
        if self.last_setpoint_time is None:
            return "no_setpoint"
        age = now - self.last_setpoint_time
        if age > P.WATCHDOG_SHUTDOWN_S:
            return "shutdown"
        if age > P.WATCHDOG_LEVEL_S:
            return "level"
        return "ok"

    def active_setpoint(self, now: float) -> LegacySetpoint:
        state = self.watchdog_state(now)
        if state in ("no_setpoint", "shutdown") or self.thrust_locked:
            return LegacySetpoint()
        if state == "level":
            return LegacySetpoint(0.0, 0.0, 0.0, self.setpoint.thrust)
        return self.setpoint

    def update(self, roll: float, pitch: float, omega, now: float) -> list:
        """One controller tick: attitude (rad) and body rates (rad/s) in, four PWMs out."""
        sp = self.active_setpoint(now)
        if sp.thrust <= 0.0:
            # the firmware resets its PIDs and stops the motors on zero thrust
            for pid in (self.roll, self.pitch, self.roll_rate, self.pitch_rate, self.yaw_rate):
                pid.reset()
            self.pwm = [0.0, 0.0, 0.0, 0.0]
            return self.pwm
        deg = 180.0 / math.pi
        omega = [f.apply(w) for f, w in zip(self.gyro_filters, omega)]
        rate_roll = self.roll.update(sp.roll_deg - roll * deg)
        rate_pitch = self.pitch.update(sp.pitch_deg - pitch * deg)
        u_roll = _int16(self.roll_rate.update(rate_roll - omega[0] * deg))
        u_pitch = _int16(self.pitch_rate.update(rate_pitch - omega[1] * deg))
        u_yaw = _int16(self.yaw_rate.update(sp.yaw_rate_deg - omega[2] * deg))
        r, p, y, t = u_roll / 2.0, u_pitch / 2.0, u_yaw, sp.thrust
        # legacy mixer (power_distribution_quadrotor.c) in physical axes, see module docstring
        pwm = (t - r - p - y, t - r + p + y, t + r + p - y, t + r - p + y)
        self.pwm = [min(max(m, 0.0), float(P.PWM_MAX)) for m in pwm]
        return self.pwm
