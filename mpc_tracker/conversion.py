"""Acceleration -> legacy roll/pitch/yaw-rate/thrust setpoint, (2.29), and the way back (2.28).

phi = (a_x sin(psi) - a_y cos(psi)) / g,  theta = (a_x cos(psi) + a_y sin(psi)) / g,
F = m (a_z + g). With tilt compensation F is divided by cos(phi) cos(theta), so the vertical
component of the thrust, not its magnitude, balances gravity (the two agree for small angles;
at the firmware's 20 deg limit they differ by 12%). Thrust maps to PWM with the simulator's motor
model (crazyflie_sim.params), per motor, plus a hover trim. Signs follow the simulator and
Crazyswarm2's cmd_vel_legacy: +pitch accelerates toward +x, +roll toward -y.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from crazyflie_sim.params import GRAVITY, MASS, MAX_THRUST_CMD, force_to_pwm, pwm_to_rpm, rpm_to_force


@dataclass(frozen=True)
class ConversionParams:
    mass: float = MASS
    max_angle_deg: float = 20.0       # firmware's RPY limits for the legacy setpoint
    thrust_trim: float = 0.0          # PWM added to the model's hover thrust
    min_thrust: float = 10000.0       # PWM; 0 would stop the motors (firmware)
    max_thrust: float = MAX_THRUST_CMD
    tilt_compensation: bool = True


@dataclass(frozen=True)
class LegacyCommand:
    roll_deg: float
    pitch_deg: float
    yaw_rate_deg: float
    thrust: float

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in (self.roll_deg, self.pitch_deg, self.yaw_rate_deg, self.thrust))


def acceleration_to_command(a, yaw: float, yaw_rate_deg: float, params: ConversionParams) -> LegacyCommand:
    ax, ay, az = a
    s, c = math.sin(yaw), math.cos(yaw)
    lim = math.radians(params.max_angle_deg)
    roll = min(max((ax * s - ay * c) / GRAVITY, -lim), lim)      # (2.29)
    pitch = min(max((ax * c + ay * s) / GRAVITY, -lim), lim)
    force = params.mass * (az + GRAVITY)
    if params.tilt_compensation:
        force /= math.cos(roll) * math.cos(pitch)
    thrust = force_to_pwm(force / 4.0) + params.thrust_trim
    thrust = min(max(thrust, params.min_thrust), params.max_thrust)
    return LegacyCommand(math.degrees(roll), math.degrees(pitch), yaw_rate_deg, thrust)


def command_to_acceleration(cmd: LegacyCommand, yaw: float, params: ConversionParams) -> tuple:
    """(2.28): the small-angle acceleration the vehicle gets from a command (for checks)."""
    roll, pitch = math.radians(cmd.roll_deg), math.radians(cmd.pitch_deg)
    s, c = math.sin(yaw), math.cos(yaw)
    force = 4.0 * rpm_to_force(pwm_to_rpm(cmd.thrust - params.thrust_trim))
    if params.tilt_compensation:
        force *= math.cos(roll) * math.cos(pitch)
    return (GRAVITY * (pitch * c + roll * s), GRAVITY * (pitch * s - roll * c), force / params.mass - GRAVITY)


def hover_command(params: ConversionParams) -> LegacyCommand:
    """Level attitude at the hover thrust: what 'hold' means without a state estimate."""
    return acceleration_to_command((0.0, 0.0, 0.0), 0.0, 0.0, params)
