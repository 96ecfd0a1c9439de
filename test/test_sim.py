"""Crazyflie simulator physics and firmware behaviour (no ROS)."""
import math

import pytest

from crazyflie_sim import params as P
from crazyflie_sim.dynamics import RigidBody, RigidBodyState, euler_from_quaternion, quaternion_from_euler
from crazyflie_sim.simulator import SimConfig, Simulator

HOVER = P.hover_pwm()


def flying(**kw) -> Simulator:
    """Hovering at 1 m with the thrust lock already released."""
    sim = Simulator(SimConfig(initial_position=(0.0, 0.0, 1.0), start_hovering=True, **kw))
    assert not sim.controller.thrust_locked        # a vehicle in the air was unlocked before
    return sim


def hold(sim: Simulator, seconds: float, roll=0.0, pitch=0.0, yaw_rate=0.0, thrust=HOVER, dt=0.02):
    """Stream a setpoint at 50 Hz, as the MPC does."""
    for _ in range(int(round(seconds / dt))):
        sim.command(roll, pitch, yaw_rate, thrust)
        sim.advance(dt)


def test_motor_map_round_trip():
    assert 4 * P.rpm_to_force(P.pwm_to_rpm(HOVER)) == pytest.approx(P.MASS * P.GRAVITY, rel=1e-9)
    for f in (0.02, 0.08, 0.12):
        assert P.rpm_to_force(P.pwm_to_rpm(P.force_to_pwm(f))) == pytest.approx(f, rel=1e-9)
    assert P.rpm_to_force(P.pwm_to_rpm(0)) == 0.0


def test_hover_pwm_holds_altitude():
    sim = flying()
    hold(sim, 3.0)
    assert sim.state.p[2] == pytest.approx(1.0, abs=0.005)
    assert max(abs(v) for v in sim.state.v) < 0.005


def test_open_loop_tilt_drifts_like_g_sin():
    body = RigidBody(P.VehicleParams(motor_time_constant=0.0))
    roll = math.radians(5)
    state = RigidBodyState(p=[0, 0, 10.0], q=quaternion_from_euler(roll, 0, 0))
    for _ in range(1000):
        body.step(state, [HOVER] * 4, 0.001)
    expect = -P.GRAVITY * math.sin(roll) * 1.0 ** 2 / 2
    assert state.p[1] == pytest.approx(expect, rel=0.02)
    assert abs(euler_from_quaternion(state.q)[0] - roll) < 1e-9


def test_roll_step_through_the_onboard_pid():
    sim = flying()
    t90, z0 = None, sim.state.p[2]
    for _ in range(50):
        hold(sim, 0.02, roll=5.0)
        r = math.degrees(euler_from_quaternion(sim.state.q)[0])
        if t90 is None and r >= 4.5:
            t90 = sim.time
    assert 0.2 <= t90 <= 0.35                     # Crazyswarm2 SITL: about 0.28 s
    assert -0.40 <= sim.state.p[1] <= -0.28        # SITL: -0.34 m after 1 s
    assert abs(sim.state.p[2] - z0) < 0.03
    assert r == pytest.approx(5.0, abs=0.5)


def test_positive_pitch_moves_plus_x_and_yaw_rate_turns_left():
    sim = flying()
    hold(sim, 1.0, pitch=5.0)
    assert sim.state.p[0] > 0.2 and abs(sim.state.p[1]) < 0.02
    sim = flying()
    hold(sim, 1.0, yaw_rate=45.0)
    assert math.degrees(euler_from_quaternion(sim.state.q)[2]) == pytest.approx(45.0, abs=8.0)


def test_thrust_lock_until_one_zero_thrust_setpoint():
    sim = Simulator(SimConfig(initial_position=(0.0, 0.0, 0.0)))
    hold(sim, 1.0, thrust=55000)
    assert sim.state.p[2] == 0.0 and sim.controller.thrust_locked
    hold(sim, 0.02, thrust=0)
    hold(sim, 1.0, thrust=55000)
    assert sim.state.p[2] > 0.1 and not sim.controller.thrust_locked


def test_watchdog_levels_then_cuts_the_motors():
    sim = flying()
    hold(sim, 0.3, roll=10.0)
    sim.advance(0.4)                  # 0.4 s without setpoints: still obeying roll 10
    assert sim.controller.watchdog_state(sim.time) == "ok"
    sim.advance(0.6)                  # now > 0.5 s: level, same thrust
    assert sim.controller.watchdog_state(sim.time) == "level"
    assert abs(math.degrees(euler_from_quaternion(sim.state.q)[0])) < 2.0
    assert sim.controller.pwm[0] > 0
    sim.advance(1.1)                  # > 2 s: motors off
    assert sim.controller.watchdog_state(sim.time) == "shutdown"
    assert sim.controller.pwm == [0.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("bad", [(math.nan, 0, 0, HOVER), (0, math.inf, 0, HOVER), (0, 0, 0, -1),
                                 (0, 0, 0, 70000), (120, 0, 0, HOVER), (0, 0, 1e4, HOVER)])
def test_bad_setpoints_are_rejected_not_integrated(bad):
    sim = flying()
    hold(sim, 0.2)
    before = sim.controller.setpoint
    assert sim.command(*bad) is False
    assert sim.controller.rejected == 1 and sim.controller.setpoint is before
    sim.advance(0.2)
    assert all(math.isfinite(x) for x in (*sim.state.p, *sim.state.v, *sim.state.q))


def test_ground_rest_without_drift():
    sim = Simulator(SimConfig(initial_position=(0.3, -0.2, 0.0)))
    hold(sim, 0.02, thrust=0)
    hold(sim, 3.0, roll=10.0, thrust=20000)      # not enough to lift off
    assert sim.state.p == [0.3, -0.2, 0.0]
    # falling from 0.2 m with motors off ends resting on the floor
    sim = Simulator(SimConfig(initial_position=(0.0, 0.0, 0.2)))
    sim.advance(2.0)
    assert sim.state.p[2] == 0.0 and sim.state.v == [0.0, 0.0, 0.0]


def test_quaternion_stays_unit_and_physics_rate_is_checked():
    sim = flying()
    hold(sim, 2.0, yaw_rate=300.0, roll=3.0)
    assert math.fsum(x * x for x in sim.state.q) == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError):
        SimConfig(physics_rate_hz=200.0)
    with pytest.raises(ValueError):
        SimConfig(physics_rate_hz=1200.0)
