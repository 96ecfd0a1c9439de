"""Rigid body + onboard firmware controller + simulated time: what sim_node wraps."""
from __future__ import annotations

import math
import random
from dataclasses import dataclass

from . import params as P
from .disturbances import DisturbanceConfig, Disturbances
from .dynamics import RigidBody, RigidBodyState, euler_from_quaternion
from .firmware import LegacySetpoint, OnboardController


@dataclass(frozen=True)
class SimConfig:
    initial_position: tuple = (0.0, 0.0, 0.0)
    start_hovering: bool = False       # True: in the air at hover (unlocked, hover setpoint just
                                       # received); False: resting on the ground, thrust locked
    physics_rate_hz: float = 1000.0
    controller_rate_hz: float = P.ATTITUDE_RATE_HZ
    position_noise: float = 0.0        # m, std of the measured position (0: exact)
    velocity_noise: float = 0.0        # m/s, std of the measured velocity
    seed: int = 0
    vehicle: P.VehicleParams = P.VehicleParams()
    disturbances: DisturbanceConfig = DisturbanceConfig()   # all off: the undisturbed path

    def __post_init__(self):
        if not self.initial_position[2] >= 0.0:       # (a nan too)
            raise ValueError(f"initial_position z = {self.initial_position[2]:g} m is below the floor at z = 0")
        if self.physics_rate_hz < 500:
            raise ValueError("physics_rate_hz must be >= 500")
        ratio = self.physics_rate_hz / self.controller_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError("physics_rate_hz must be a whole multiple of controller_rate_hz")
        if self.disturbances.pose_on and (self.position_noise > 0 or self.velocity_noise > 0):
            raise ValueError("use either position_noise/velocity_noise or the disturbances' "
                             "pose_* settings, not both")


@dataclass
class Measurement:
    """What the vehicle reports: world position and velocity, attitude, body rates."""
    time: float
    position: tuple
    velocity: tuple
    quaternion: tuple
    body_rates: tuple


class Simulator:
    def __init__(self, config: SimConfig = SimConfig()):
        self.config = config
        self.dt = 1.0 / config.physics_rate_hz
        # the true vehicle (payload, motor factors); the controller and hover trim stay nominal
        self.disturbances = Disturbances(config.disturbances, config.vehicle, self.dt)
        self.body = RigidBody(self.disturbances.vehicle, self.disturbances.thrust_factors)
        self.controller = OnboardController(config.controller_rate_hz)
        self.substeps = int(round(config.physics_rate_hz / config.controller_rate_hz))
        self.state = RigidBodyState(p=list(map(float, config.initial_position)))
        if config.start_hovering:
            # in flight already: unlocked, holding the hover setpoint it was last sent
            hover = P.hover_pwm(config.vehicle.mass)
            self.state.rpm = [P.pwm_to_rpm(hover)] * 4
            self.controller.thrust_locked = False
            self.controller.setpoint = LegacySetpoint(0.0, 0.0, 0.0, hover)
            self.controller.last_setpoint_time = 0.0
        self.steps = 0
        self.time = 0.0
        self._rng = random.Random(config.seed)
        self.nonfinite_resets = 0
        self.pose_sensor = None        # measured pose/odometry (noise, latency), if configured
        if config.disturbances.pose_on:
            self.pose_sensor = self.disturbances.pose_sensor()
            self.pose_sensor.record(0.0, self.state)

    def command(self, roll_deg, pitch_deg, yaw_rate_deg, thrust) -> bool:
        """A legacy setpoint at the current simulated time; False if it was rejected."""
        sp = LegacySetpoint(float(roll_deg), float(pitch_deg), float(yaw_rate_deg), float(thrust))
        return self.controller.command(sp, self.time)

    def advance(self, duration: float) -> None:
        """Simulate `duration` seconds (rounded to whole physics steps)."""
        n = int(round(duration / self.dt))
        body, ctrl, state, dt = self.body, self.controller, self.state, self.dt
        dist, sensor = self.disturbances, self.pose_sensor
        if not dist.wind_on and sensor is None:
            for _ in range(n):          # the undisturbed path (payload/motors live in the body)
                if self.steps % self.substeps == 0:
                    roll, pitch, _ = euler_from_quaternion(state.q)
                    ctrl.update(roll, pitch, state.omega, self.time)
                body.step(state, ctrl.pwm, dt)
                self.steps += 1
                self.time = self.steps * dt
        else:
            record_each = sensor is not None and sensor.latency > 0
            for _ in range(n):
                if self.steps % self.substeps == 0:
                    roll, pitch, _ = euler_from_quaternion(state.q)
                    ctrl.update(roll, pitch, state.omega, self.time)
                body.step(state, ctrl.pwm, dt, dist.force(state.v))
                self.steps += 1
                self.time = self.steps * dt
                if record_each:
                    sensor.record(self.time, state)
        if not all(math.isfinite(x) for x in (*state.p, *state.v, *state.q, *state.omega)):
            # cannot happen with valid inputs; never let NaN reach a subscriber
            self.nonfinite_resets += 1
            self.state = RigidBodyState(p=[state.p[0] if math.isfinite(state.p[0]) else 0.0,
                                           state.p[1] if math.isfinite(state.p[1]) else 0.0, 0.0])
            if sensor is not None:
                sensor.clear()
        if sensor is not None and not (record_each and n > 0 and self.state is state):
            sensor.record(self.time, self.state)

    def measure(self) -> Measurement:
        """What the node publishes: through the pose sensor (noise, latency) if configured."""
        if self.pose_sensor is not None:
            return self.pose_sensor.measure(self.time)
        s, c = self.state, self.config
        pos, vel = tuple(s.p), tuple(s.v)
        if c.position_noise > 0:
            pos = tuple(x + self._rng.gauss(0.0, c.position_noise) for x in pos)
        if c.velocity_noise > 0:
            vel = tuple(x + self._rng.gauss(0.0, c.velocity_noise) for x in vel)
        return Measurement(self.time, pos, vel, tuple(s.q), tuple(s.omega))
