"""Crazyflie 2.1 physical and firmware constants, each with its source."""
from __future__ import annotations

from dataclasses import dataclass

GRAVITY = 9.81   # m/s^2

# Crazyswarm2's Python simulator (crazyflie_sim, backend "np", class Quadrotor) for a Crazyflie
# 2.x carrying a mocap marker deck: mass, inertia, arm length and thrust-to-torque ratio.
MASS = 0.034                                # kg
INERTIA = (16.571710e-6, 16.655602e-6, 29.261652e-6)   # kg m^2, diag(Jxx, Jyy, Jzz)
ARM = 0.046 * 0.7071                        # m, motor to x/y axis: 46 mm arm at 45 deg (X frame)
THRUST_TO_TORQUE = 0.006                    # m: yaw reaction torque per newton of thrust

# Motor map, Crazyswarm2 simulator (after Bitcraze's thrust-stand measurements of the 2.x motors):
# force [g] = a rpm^2 + b rpm + c, rpm = PWM_TO_RPM_SCALE pwm + PWM_TO_RPM_OFFSET
FORCE_RPM2 = 2.55077341e-8
FORCE_RPM = -4.92422570e-5
FORCE_OFFSET = -0.151910248
PWM_TO_RPM_SCALE = 0.3265
PWM_TO_RPM_OFFSET = 3375.0
PWM_MAX = 65535                             # uint16 motor ratio (firmware motors.c)

# Firmware defaults, src/platform/interface/platform_defaults_cf2.h (deg, deg/s; PID outputs are
# in the mixer's PWM units). Roll and pitch share values.
ATTITUDE_KP, ATTITUDE_KI, ATTITUDE_KD, ATTITUDE_ILIMIT = 6.0, 3.0, 0.0, 20.0
RATE_KP, RATE_KI, RATE_KD, RATE_ILIMIT = 250.0, 500.0, 2.5, 33.3
YAW_RATE_KP, YAW_RATE_KI, YAW_RATE_KD, YAW_RATE_ILIMIT = 120.0, 16.7, 0.0, 166.7
GYRO_LPF_CUTOFF_HZ = 80.0                   # sensors_bmi088_bmp3xx.c GYRO_LPF_CUTOFF_FREQ
ATTITUDE_RATE_HZ = 500.0                    # firmware ATTITUDE_RATE (stabilizer loop for attitude)

# Firmware commander watchdog (src/modules/src/commander.c): level out, then cut the motors.
WATCHDOG_LEVEL_S = 0.5                      # COMMANDER_WDT_TIMEOUT_STABILIZE
WATCHDOG_SHUTDOWN_S = 2.0                   # COMMANDER_WDT_TIMEOUT_SHUTDOWN

# Aerodynamic (rotor) drag, for the wind model: F = c_d (v_wind - v). Förster, "System
# Identification of the Crazyflie 2.0 Nano Quadrocopter" (ETH Zurich, 2015), identified
# F_drag = K * (sum of rotor speeds [rad/s]) * v_rel with K_xy = 9.1785e-7 kg/rad (K_z = 10.311e-7).
# At hover on this motor map (4 x 19,408 rpm = 4 x 2,032 rad/s): c_d = 9.1785e-7 * 8,129 =
# 7.46e-3 N per m/s, i.e. 1 m/s of wind accelerates the 34 g vehicle at ~0.22 m/s^2. Held constant
# (linearised at hover) and isotropic (the z value is 12% larger; neglected).
WIND_DRAG_COEFFICIENT = 7.46e-3             # N per m/s

# Accepted legacy setpoints (Crazyswarm2 cmd_vel_legacy); out of range is rejected, not clipped.
MAX_ANGLE_DEG = 90.0
MAX_YAW_RATE_DEG = 720.0
MAX_THRUST_CMD = 60000.0


@dataclass(frozen=True)
class VehicleParams:
    mass: float = MASS
    inertia: tuple = INERTIA
    arm: float = ARM
    thrust_to_torque: float = THRUST_TO_TORQUE
    motor_time_constant: float = 0.015  # s, first-order rpm lag: typical of 7 mm coreless motors (0: none)
    linear_drag: float = 0.0           # N per m/s, opposing velocity (0: none)


def pwm_to_rpm(pwm: float) -> float:
    return PWM_TO_RPM_SCALE * pwm + PWM_TO_RPM_OFFSET if pwm > 0 else 0.0


def rpm_to_force(rpm: float) -> float:
    """Thrust of one motor in newtons (never negative; a stopped motor gives none)."""
    if rpm <= 0:
        return 0.0
    grams = FORCE_RPM2 * rpm * rpm + FORCE_RPM * rpm + FORCE_OFFSET
    return max(grams, 0.0) * 1e-3 * GRAVITY


def force_to_pwm(force: float) -> float:
    """Inverse motor map: PWM for one motor's thrust in newtons (used for trims and the MPC)."""
    grams = max(force, 0.0) * 1e3 / GRAVITY
    a, b, c = FORCE_RPM2, FORCE_RPM, FORCE_OFFSET - grams
    rpm = (-b + (b * b - 4 * a * c) ** 0.5) / (2 * a)
    return min(max((rpm - PWM_TO_RPM_OFFSET) / PWM_TO_RPM_SCALE, 0.0), PWM_MAX)


def hover_pwm(mass: float = MASS) -> float:
    """Per-motor PWM (= legacy thrust command) at which four motors carry the vehicle."""
    return force_to_pwm(mass * GRAVITY / 4.0)
