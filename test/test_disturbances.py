"""Seeded disturbances of the simulator (no ROS): wind, motor mismatch, payload, pose noise/latency."""
import hashlib
import math

import numpy as np
import pytest

from crazyflie_sim import params as P
from crazyflie_sim.disturbances import DisturbanceConfig, Disturbances, PoseSensor
from crazyflie_sim.dynamics import RigidBody, RigidBodyState, euler_from_quaternion
from crazyflie_sim.simulator import SimConfig, Simulator

HOVER = P.hover_pwm()
ALL_ON = dict(wind=(0.5, -0.3, 0.0), gust_rms=0.4, gust_time_constant=0.5, motor_thrust_std=0.03,
              payload_mass=0.003, payload_offset=0.01, pose_position_std=0.005,
              pose_velocity_std=0.01, pose_yaw_std=0.01, pose_latency=0.03)

# sha256 of the trace below, recorded with the simulator before disturbances existed
GOLDEN = "f3fe68256324337fd6ebc46a84965de440f3a333c6a00cf963aeabd88caf5492"
GOLDEN_OLD_NOISE = "1cf2325a6fc218d0c6bde2d92f5112ecb3d5d594041c019d6c18ec10c7d37e8b"


def trace(sim: Simulator) -> list:
    """A fixed command sequence (unlock, climb, tilt, yaw, descend); state + measurement each tick."""
    seq = ([(0, 0, 0, 0)] * 5 + [(0, 0, 0, HOVER * 1.3)] * 40 + [(5, -3, 20, HOVER * 1.05)] * 30
           + [(-4, 6, -40, HOVER)] * 30 + [(0, 0, 0, HOVER * 0.9)] * 20)
    out = []
    for c in seq:
        sim.command(*c)
        sim.advance(0.02)
        s, m = sim.state, sim.measure()
        out.append([x.hex() for x in (*s.p, *s.v, *s.q, *s.omega, *s.rpm, sim.time, m.time,
                                      *m.position, *m.velocity, *m.quaternion, *m.body_rates)])
    return out


def digest(sim: Simulator) -> str:
    return hashlib.sha256(repr(trace(sim)).encode()).hexdigest()


def sim_with(start=(0.3, -0.2, 0.0), hovering=False, **dist) -> Simulator:
    return Simulator(SimConfig(initial_position=start, start_hovering=hovering,
                               disturbances=DisturbanceConfig(**dist)))


def test_off_is_bit_identical_to_the_undisturbed_simulator():
    assert digest(Simulator(SimConfig(initial_position=(0.3, -0.2, 0.0)))) == GOLDEN
    assert digest(sim_with()) == GOLDEN
    assert digest(sim_with(seed=7)) == GOLDEN                     # a seed alone changes nothing
    assert digest(sim_with(motor_thrust_factors=(1, 1, 1, 1), seed=1)) == GOLDEN
    old = SimConfig(initial_position=(0.3, -0.2, 0.0), position_noise=0.01, velocity_noise=0.02, seed=3)
    assert digest(Simulator(old)) == GOLDEN_OLD_NOISE             # the legacy noise path too


def test_same_seed_repeats_exactly_and_seeds_differ():
    a, b, c = (trace(sim_with(seed=s, **ALL_ON)) for s in (11, 11, 12))
    assert a == b
    assert a != c
    assert trace(sim_with(seed=11, **ALL_ON)) != trace(sim_with())  # and it is disturbed


def test_seed_none_refused_when_anything_is_on():
    for kw in ({"wind": (1, 0, 0)}, {"gust_rms": 0.1}, {"motor_thrust_std": 0.01},
               {"motor_thrust_factors": (1, 1, 1, 0.9)}, {"payload_mass": 0.001},
               {"pose_position_std": 0.01}, {"pose_latency": 0.02}):
        with pytest.raises(ValueError, match="seed"):
            DisturbanceConfig(**kw)
        DisturbanceConfig(seed=0, **kw)
    with pytest.raises(ValueError):
        DisturbanceConfig(seed=0, gust_rms=-1)
    with pytest.raises(ValueError):
        DisturbanceConfig(seed=0, motor_thrust_factors=(1, 1, 1))
    with pytest.raises(ValueError):      # two noise models on the published pose: say which
        SimConfig(position_noise=0.01, disturbances=DisturbanceConfig(seed=0, pose_position_std=0.01))


def test_constant_wind_drifts_the_hover_downwind_at_cd_over_m():
    sim = sim_with(start=(0, 0, 1.0), hovering=True, wind=(1.0, 0.0, 0.0), seed=0)
    sim.advance(0.02)
    a0 = sim.state.v[0] / sim.time
    assert a0 == pytest.approx(P.WIND_DRAG_COEFFICIENT * 1.0 / P.MASS, rel=0.02)
    assert abs(sim.state.v[1]) < 1e-9
    hold = sim_with(start=(0, 0, 1.0), hovering=True, wind=(1.0, 0.0, 0.0), seed=0)
    for _ in range(50):
        hold.command(0, 0, 0, HOVER)
        hold.advance(0.02)
    assert hold.state.p[0] > 0.05 and abs(hold.state.p[1]) < 1e-6


def test_gusts_have_the_set_rms_and_correlation_time():
    cfg = DisturbanceConfig(seed=3, gust_rms=0.5, gust_time_constant=0.5)
    d = Disturbances(cfg, P.VehicleParams(), 0.001)
    g = np.empty((300_000, 3))
    for k in range(len(g)):
        d.force((0.0, 0.0, 0.0))
        g[k] = d.gust
    assert g.std(axis=0) == pytest.approx([0.5] * 3, rel=0.1)
    lag = 500                                     # one correlation time: rho = 1/e
    rho = [np.corrcoef(g[:-lag, i], g[lag:, i])[0, 1] for i in range(3)]
    assert rho == pytest.approx([math.exp(-1)] * 3, abs=0.08)


def open_loop_hover(dist: Disturbances, seconds: float) -> RigidBodyState:
    body = RigidBody(dist.vehicle, dist.thrust_factors)
    state = RigidBodyState(p=[0, 0, 10.0], rpm=[P.pwm_to_rpm(HOVER)] * 4)
    for _ in range(int(round(seconds / dist.dt))):
        body.step(state, [HOVER] * 4, dist.dt, dist.force(state.v))
    return state


def test_weak_front_right_motor_rolls_and_pitches_toward_it():
    # M1 is front-right: a weak M1 drops the right side (+roll) and the nose (+pitch)
    d = Disturbances(DisturbanceConfig(seed=0, motor_thrust_factors=(0.9, 1, 1, 1)),
                     P.VehicleParams(), 0.001)
    t = 0.05
    roll, pitch, _ = euler_from_quaternion(open_loop_hover(d, t).q)
    torque = P.ARM * 0.1 * P.MASS * P.GRAVITY / 4
    assert roll == pytest.approx(0.5 * torque / P.INERTIA[0] * t * t, rel=0.05)
    assert pitch == pytest.approx(0.5 * torque / P.INERTIA[1] * t * t, rel=0.05)


def test_drawn_motor_factors_tilt_the_way_they_should():
    d = Disturbances(DisturbanceConfig(seed=4, motor_thrust_std=0.05), P.VehicleParams(), 0.001)
    k1, k2, k3, k4 = d.thrust_factors
    assert len(set(d.thrust_factors)) == 4 and all(abs(k - 1) < 0.25 for k in d.thrust_factors)
    roll, pitch, _ = euler_from_quaternion(open_loop_hover(d, 0.05).q)
    assert np.sign(roll) == np.sign(-k1 - k2 + k3 + k4)
    assert np.sign(pitch) == np.sign(-k1 + k2 + k3 - k4)
    again = Disturbances(DisturbanceConfig(seed=4, motor_thrust_std=0.05), P.VehicleParams(), 0.001)
    assert again.thrust_factors == d.thrust_factors


def test_payload_sags_the_nominal_hover():
    dm = 0.005
    sim = sim_with(start=(0, 0, 1.0), hovering=True, payload_mass=dm, seed=0)
    sim.advance(0.05)
    expect = -P.GRAVITY * dm / (P.MASS + dm)
    assert sim.state.v[2] / sim.time == pytest.approx(expect, rel=0.02)
    assert sim.state.p[2] < 1.0
    # inertia: point mass d below the centre of mass (parallel axis about the combined centre)
    d = Disturbances(DisturbanceConfig(seed=0, payload_mass=dm, payload_offset=0.02),
                     P.VehicleParams(), 0.001)
    extra = dm * P.MASS / (P.MASS + dm) * 0.02 ** 2
    assert d.vehicle.mass == P.MASS + dm
    assert d.vehicle.inertia == pytest.approx((P.INERTIA[0] + extra, P.INERTIA[1] + extra, P.INERTIA[2]))


def test_pose_noise_has_the_set_std():
    sensor = PoseSensor(0.01, 0.02, 0.05, 0.0, np.random.default_rng(5))
    state = RigidBodyState(p=[1.0, -2.0, 0.5], v=[0.3, 0.0, -0.1], q=[math.cos(0.3), 0, 0, math.sin(0.3)])
    sensor.record(0.0, state)
    ms = [sensor.measure(0.0) for _ in range(20_000)]
    dp = np.array([m.position for m in ms]) - state.p
    dv = np.array([m.velocity for m in ms]) - state.v
    dyaw = np.array([euler_from_quaternion(m.quaternion)[2] - 0.6 for m in ms])
    roll_pitch = np.array([euler_from_quaternion(m.quaternion)[:2] for m in ms])
    assert dp.std(axis=0) == pytest.approx([0.01] * 3, rel=0.03)
    assert dv.std(axis=0) == pytest.approx([0.02] * 3, rel=0.03)
    assert dyaw.std() == pytest.approx(0.05, rel=0.03)
    assert np.abs(dp.mean(axis=0)).max() < 3 * 0.01 / math.sqrt(len(ms))
    assert np.abs(roll_pitch).max() < 1e-12                      # yaw noise only rotates about z


def test_pose_latency_returns_the_state_latency_ago():
    lat = 0.05
    sim = sim_with(start=(0, 0, 1.0), hovering=True, pose_latency=lat, seed=0)
    truth = {}
    for k in range(60):
        sim.command(3.0, -2.0, 10.0, HOVER * 1.1)       # moving, so every sample differs
        sim.advance(0.01)
        truth[round(sim.time, 9)] = (tuple(sim.state.p), tuple(sim.state.v), tuple(sim.state.q))
        m = sim.measure()
        assert m.time == sim.time
        past = round(sim.time - lat, 9)
        if past in truth:
            assert (m.position, m.velocity, m.quaternion) == truth[past]
        else:                                           # before the history: the initial state
            assert sim.time < lat + 1e-9 and m.position == (0.0, 0.0, 1.0)
    # standalone, with irregular record times: the latest sample at or before t - latency
    s = PoseSensor(latency=0.1, rng=np.random.default_rng(0))
    for t in (0.0, 0.03, 0.07, 0.12, 0.2):
        s.record(t, RigidBodyState(p=[t, 0.0, 0.0]))
    assert [s.measure(t).position[0] for t in (0.12, 0.18, 0.22, 0.3)] == [0.0, 0.07, 0.12, 0.2]
