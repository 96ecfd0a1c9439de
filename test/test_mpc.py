"""The QP MPC on its own model, the (2.29) conversion, and every tracker fallback (no ROS)."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crazyflie_sim.dynamics import euler_from_quaternion
from crazyflie_sim.params import GRAVITY, hover_pwm
from crazyflie_sim.simulator import SimConfig, Simulator
from mpc_tracker.conversion import ConversionParams, acceleration_to_command, command_to_acceleration
from mpc_tracker.mpc import SOLVED_INSIDE_BOUNDS, DoubleIntegratorMPC, Limits, MPCConfig
from mpc_tracker.reference import Reference
from mpc_tracker.tracker import Tracker, VehicleState

DT, N = 0.02, 100
LIMITS = Limits()


def step_model(x, u):
    return np.concatenate([x[:3] + DT * x[3:] + 0.5 * DT * DT * u, x[3:] + DT * u])


def run_model(mpc, ref_fn, x, ticks):
    """Closed loop on the discretised model itself; returns states, inputs, solutions."""
    u_prev, xs, us, sols = np.zeros(3), [x], [], []
    for k in range(ticks):
        t = k * DT + DT * np.arange(N + 1)
        p, v, a = ref_fn(t)
        sol = mpc.solve(x, p, v, a[:N], u_prev, LIMITS)
        assert sol.success, sol.status
        u_prev = sol.u[0]
        x = step_model(x, u_prev)
        xs.append(x), us.append(u_prev), sols.append(sol)
    return np.array(xs), np.array(us), sols


def circle(t, r=0.5, w=0.3):
    p = np.c_[r * np.cos(w * t) - r, r * np.sin(w * t), 0.5 + 0 * t]
    v = np.c_[-r * w * np.sin(w * t), r * w * np.cos(w * t), 0 * t]
    a = np.c_[-r * w * w * np.cos(w * t), -r * w * w * np.sin(w * t), 0 * t]
    return p, v, a


def test_tracks_a_circle_within_a_millimetre():
    xs, us, _ = run_model(DoubleIntegratorMPC(), circle, np.array([0, 0, 0.5, 0, 0.15, 0.0]), 400)
    p_ref = circle(np.arange(len(xs)) * DT)[0]
    err = np.linalg.norm(xs[100:, :3] - p_ref[100:], axis=1)
    assert err.max() < 1e-3


def test_step_respects_every_limit_on_every_predicted_step():
    target = np.array([1.0, -0.8, 1.2])
    step = lambda t: (np.tile(target, (len(t), 1)), np.zeros((len(t), 3)), np.zeros((len(t), 3)))
    xs, us, sols = run_model(DoubleIntegratorMPC(), step, np.array([0, 0, 0.5, 0, 0, 0.0]), 600)
    assert np.linalg.norm(xs[-1, :3] - target) < 0.01          # settles within 1 cm in 12 s
    tol = 1e-3
    for sol in sols:
        assert np.all(np.abs(sol.u) <= 0.25 + tol)
        assert np.all(np.abs(sol.x[1:, 3:]) <= 0.5 + tol)
        assert np.all(sol.x[1:, :3] >= np.array(LIMITS.workspace_min) - tol)
        assert np.all(sol.x[1:, :3] <= np.array(LIMITS.workspace_max) + tol)
        assert not sol.widened
    assert np.abs(xs[:, 3:]).max() > 0.45                      # it does use the speed it has


def test_outside_the_limits_the_qp_stays_feasible_and_steers_back():
    mpc = DoubleIntegratorMPC()
    hold = lambda t: (np.tile([1.0, 0, 1.0], (len(t), 1)), np.zeros((len(t), 3)), np.zeros((len(t), 3)))
    x = np.array([1.7, 0.0, 1.0, 0.9, 0.0, 0.0])               # outside the box and too fast
    xs, _, sols = run_model(mpc, hold, x, 900)     # 3.6 s to stop 1.6 m out, then come back
    assert sols[0].widened
    assert xs[-1, 0] == pytest.approx(1.0, abs=0.02) and not sols[-1].widened
    assert np.all(np.abs(np.array([s.u for s in sols])) <= 0.25 + 1e-3)


# OSQP to 1e-10 (its default 1e-4 is 0.1 mm), as the reference the shortcut is judged against
_TIGHT_OSQP = {"osqp": {"verbose": False, "eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 100_000,
                        "polish": True, "scaling": 0}, "error_on_fail": False}


def _conic_only(**weights):
    return DoubleIntegratorMPC(MPCConfig(bounds_inactive_first=False, solver_options=_TIGHT_OSQP, **weights))


def test_a_tick_with_no_active_bound_is_solved_without_the_conic_solver_and_as_it_would():
    """Following a circle well inside the limits no bound is active: the equality-constrained
    optimum is the QP's (OSQP's, solved to 1e-10), reported as such, with no iteration."""
    mpc, conic = DoubleIntegratorMPC(), _conic_only()
    p, v, a = circle(DT * np.arange(N + 1))
    x0 = np.array([0.003, -0.002, 0.5, 0.0, 0.15, 0.0])
    ours, theirs = (m.solve(x0, p, v, a[:N], np.zeros(3), LIMITS) for m in (mpc, conic))
    assert ours.success and ours.status == SOLVED_INSIDE_BOUNDS and ours.iterations == 0
    assert theirs.success and theirs.status == "solved"
    assert np.abs(ours.u - theirs.u).max() < 1e-6 and np.abs(ours.x - theirs.x).max() < 1e-6
    assert np.allclose(ours.x[0], x0) and np.allclose(ours.x[1], step_model(x0, ours.u[0]))


def test_a_tick_whose_optimum_needs_a_bound_goes_to_the_conic_solver_warm():
    """1.2 m away at rest: the unconstrained optimum pulls harder than 0.25 m/s^2, so OSQP
    solves it (warm from the tick before, which had none active) and every bound holds."""
    mpc = DoubleIntegratorMPC()
    x0 = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    still = np.tile(x0[:3], (N + 1, 1))
    first = mpc.solve(x0, still, np.zeros((N + 1, 3)), np.zeros((N, 3)), np.zeros(3), LIMITS)
    assert first.status == SOLVED_INSIDE_BOUNDS and np.allclose(first.u, 0.0, atol=1e-9)
    far = np.tile([1.2, 0.0, 0.5], (N + 1, 1))
    pulled = mpc.solve(x0, far, np.zeros((N + 1, 3)), np.zeros((N, 3)), np.zeros(3), LIMITS)
    assert pulled.success and pulled.status == "solved"
    assert np.abs(pulled.u).max() == pytest.approx(0.25, abs=1e-3)     # it uses the bound
    assert np.all(np.abs(pulled.u) <= 0.25 + 1e-3) and np.all(np.abs(pulled.x[1:, 3:]) <= 0.5 + 1e-3)
    reference = _conic_only().solve(x0, far, np.zeros((N + 1, 3)), np.zeros((N, 3)), np.zeros(3), LIMITS)
    assert np.abs(pulled.u[0] - reference.u[0]).max() < 1e-3     # OSQP's own 1e-4 tolerance


def test_weights_set_between_ticks_change_the_optimum_taken_without_the_conic_solver():
    """The KKT matrix holds the weights: set_weights must refactor it before the next tick."""
    mpc = DoubleIntegratorMPC()
    x0 = np.array([0.02, -0.01, 0.5, 0.0, 0.0, 0.0])
    hold = (np.tile([0.0, 0.0, 0.5], (N + 1, 1)), np.zeros((N + 1, 3)), np.zeros((N, 3)), np.zeros(3), LIMITS)
    before = mpc.solve(x0, *hold)
    mpc.set_weights(q_position=40.0, r_rate=1.0)
    after = mpc.solve(x0, *hold)
    fresh = _conic_only(q_position=40.0, r_rate=1.0).solve(x0, *hold)
    assert before.status == after.status == SOLVED_INSIDE_BOUNDS
    assert np.abs(after.u - fresh.u).max() < 1e-6
    assert np.abs(after.u[0]).max() > 1.5 * np.abs(before.u[0]).max()


def test_weights_that_leave_the_inputs_free_go_to_the_conic_solver():
    """Every weight zero (ros2 param set allows each >= 0) makes the KKT matrix singular: the
    factorisation raised out of the tick. Now such a weight set goes to the conic solver, and
    the shortcut comes back with weights that pose the problem again."""
    mpc = DoubleIntegratorMPC()
    x0 = np.array([0.02, -0.01, 0.5, 0.0, 0.0, 0.0])
    hold = (np.tile([0.0, 0.0, 0.5], (N + 1, 1)), np.zeros((N + 1, 3)), np.zeros((N, 3)), np.zeros(3), LIMITS)
    mpc.set_weights(q_position=0.0, q_velocity=0.0, r_input=0.0, r_rate=0.0, terminal_weight=0.0)
    free = mpc.solve(x0, *hold)
    assert free.status != SOLVED_INSIDE_BOUNDS and np.all(np.isfinite(free.u))
    mpc.set_weights(q_position=10.0, q_velocity=1.0, r_input=0.5, r_rate=2.0, terminal_weight=10.0)
    assert mpc.solve(x0, *hold).status == SOLVED_INSIDE_BOUNDS


def test_braking_trajectory_is_feasible():
    mpc = DoubleIntegratorMPC()
    x0 = np.array([0.2, -0.3, 0.6, 0.45, -0.2, 0.1])
    brake = mpc.braking_trajectory(x0, LIMITS)
    assert np.allclose(brake[0], x0) and np.allclose(brake[-1, 3:], 0)
    u = np.diff(brake[:, 3:], axis=0) / DT
    assert np.all(np.abs(u) <= 0.25 + 1e-12)
    for k in range(N):   # it obeys the exact ZOH dynamics
        assert np.allclose(brake[k + 1], step_model(brake[k], u[k]))


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_2_29_round_trips_through_2_28(yaw):
    params = ConversionParams(tilt_compensation=False)
    for a in [(0.2, -0.1, 0.05), (-0.25, 0.25, -0.2), (0.0, 0.0, 0.0)]:
        cmd = acceleration_to_command(a, yaw, 0.0, params)
        assert np.allclose(command_to_acceleration(cmd, yaw, params), a, atol=1e-6)


def test_conversion_signs_limits_and_hover():
    p = ConversionParams()
    assert acceleration_to_command((0.5, 0, 0), 0.0, 0, p).pitch_deg > 0     # +x: pitch forward
    assert acceleration_to_command((0, 0.5, 0), 0.0, 0, p).roll_deg < 0      # +y: roll negative
    big = acceleration_to_command((50, 50, 0), 0.3, 0, p)
    assert abs(big.roll_deg) == pytest.approx(20) and abs(big.pitch_deg) == pytest.approx(20)
    assert acceleration_to_command((0, 0, 0), 0.0, 0, p).thrust == pytest.approx(hover_pwm())
    assert acceleration_to_command((0, 0, -GRAVITY), 0.0, 0, p).thrust == p.min_thrust


def test_conversion_gives_the_simulators_acceleration():
    """A commanded tilt held by the onboard PID accelerates the rigid body as (2.28) says."""
    sim = Simulator(SimConfig(initial_position=(0, 0, 1), start_hovering=True))
    want = (0.2, -0.15, 0.0)
    cmd = acceleration_to_command(want, 0.0, 0.0, ConversionParams())
    for _ in range(50):                        # 1 s to settle the attitude
        sim.command(cmd.roll_deg, cmd.pitch_deg, 0.0, cmd.thrust)
        sim.advance(0.02)
    v0, t0 = np.array(sim.state.v), sim.time
    for _ in range(50):
        sim.command(cmd.roll_deg, cmd.pitch_deg, 0.0, cmd.thrust)
        sim.advance(0.02)
    accel = (np.array(sim.state.v) - v0) / (sim.time - t0)
    assert np.allclose(accel, want, atol=0.02)


def state(t, p=(0, 0, 0.5), v=(0, 0, 0)):
    return VehicleState(t, np.array(p, float), np.array(v, float), 0.0)


def line_reference(stamp, duration=2.0):
    offs = np.arange(0, duration + 1e-9, 0.02)
    pos = np.c_[0.1 * offs, 0 * offs, 0.5 + 0 * offs]
    vel = np.c_[0.1 + 0 * offs, 0 * offs, 0 * offs]
    return Reference(stamp, offs, pos, vel, np.zeros_like(pos))


def test_tracker_modes_and_fallbacks():
    tr = Tracker()
    assert tr.tick(0.0, None).mode == "no_odometry"
    r = tr.tick(0.0, state(0.0, p=(0.3, 0.2, 0.0)))                      # on the ground
    assert r.mode == "unlock" and r.command.thrust == 0.0
    r = tr.tick(0.02, state(0.02, p=(0.3, 0.2, 0.6)))
    assert r.mode == "no_reference"
    assert np.allclose(r.predicted[-1], (0.3, 0.2, 0.6), atol=0.01)     # holds where it is
    tr.set_reference(line_reference(stamp=1.0))
    assert tr.tick(1.5, state(1.5)).mode == "tracking"
    # a plan that arrives late is tracked from where the vehicle should be now
    r = tr.tick(2.0, state(2.0, p=(0.1, 0, 0.5)))
    assert r.tracking_error == pytest.approx(0.0, abs=1e-9)
    assert tr.tick(3.5, state(3.5, p=(0.2, 0, 0.5))).mode == "reference_ended"
    r = tr.tick(4.5, state(4.5, p=(0.25, 0, 0.5)))
    assert r.mode == "stale_reference" and np.allclose(r.predicted[-1], (0.25, 0, 0.5), atol=0.01)
    r = tr.tick(5.0, state(4.0))                                           # odometry 1 s old
    assert r.mode == "stale_odometry" and r.command.roll_deg == 0 and r.command.thrust > 0


def test_airborne_start_needs_no_unlock():
    tr = Tracker()
    r = tr.tick(0.0, state(0.0, p=(0, 0, 0.8)))
    assert r.mode == "no_reference" and r.command.thrust > 0


def test_solver_failure_replays_then_holds(monkeypatch):
    tr = Tracker()
    tr.tick(0.0, state(0.0))
    tr.set_reference(line_reference(stamp=0.0, duration=10.0))
    good = tr.tick(0.02, state(0.02))
    assert good.mode == "tracking"
    real = tr.mpc.solve

    def broken(*a, **k):
        sol = real(*a, **k)
        sol.success, sol.status = False, "forced failure"
        return sol

    monkeypatch.setattr(tr.mpc, "solve", broken)
    modes = [tr.tick(0.02 + 0.02 * k, state(0.02 + 0.02 * k)).mode for k in range(1, 14)]
    assert modes[:10] == ["fallback_previous"] * 10 and set(modes[10:]) == {"fallback_hold"}
    r = tr.tick(0.5, state(0.5))
    assert r.command.is_finite() and r.command.roll_deg == 0.0


def test_never_a_non_finite_command():
    tr = Tracker()
    tr.tick(0.0, state(0.0))
    r = tr.tick(0.02, VehicleState(0.02, np.array([np.nan, 0, 0.5]), np.zeros(3), 0.0))
    assert r.command.is_finite()


def test_bad_references_are_refused():
    with pytest.raises(ValueError):
        Reference(0.0, np.array([0.0, 0.0]), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError):
        Reference(0.0, np.array([0.0]), np.full((1, 3), np.inf), np.zeros((1, 3)), np.zeros((1, 3)))


def test_closed_loop_with_the_simulator_tracks_a_circle():
    sim = Simulator(SimConfig(initial_position=(0, 0, 0.5), start_hovering=True))
    tr = Tracker()
    t = np.arange(0, 20, 0.02)
    p, v, a = circle(t)
    tr.set_reference(Reference(0.5, t, p, v, a))
    errors = []
    for _ in range(600):
        m = sim.measure()
        res = tr.tick(sim.time, VehicleState(m.time, np.array(m.position), np.array(m.velocity),
                                             euler_from_quaternion(m.quaternion)[2]))
        c = res.command
        sim.command(c.roll_deg, c.pitch_deg, c.yaw_rate_deg, c.thrust)
        sim.advance(0.02)
        if sim.time > 5:
            errors.append(res.tracking_error)
    assert np.sqrt(np.mean(np.square(errors))) < 0.005 and max(errors) < 0.01


_MPC = DoubleIntegratorMPC()


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-2.0, 2.5), min_size=3, max_size=3), st.lists(st.floats(-0.8, 0.8), min_size=3, max_size=3),
       st.sampled_from([LIMITS, Limits(velocity=(1.0, 1.0, 0.3), acceleration=(0.5, 0.5, 0.1))]))
def test_bounds_made_without_the_braking_trajectory_are_the_widened_bounds_bit_for_bit(p, v, limits):
    """bounds() skips the braking trajectory when it cannot widen anything; the bounds are then
    exactly those made with it."""
    x0 = np.array(p + v)
    fast, full = _MPC.bounds(x0, limits), _MPC.widened_bounds(x0, limits)
    assert np.array_equal(fast[0], full[0]) and np.array_equal(fast[1], full[1]) and fast[2] == full[2]


def test_a_state_well_inside_its_limits_needs_no_braking_trajectory():
    lo, hi, acc = _MPC._limits(LIMITS)[:3]
    assert _MPC._brakes_inside(np.array([0.0, 0.0, 1.0, 0.3, -0.2, 0.1]), lo, hi, acc)
    assert not _MPC._brakes_inside(np.array([1.4, 0.0, 1.0, 0.45, 0.0, 0.0]), lo, hi, acc)   # stops outside
    assert not _MPC._brakes_inside(np.array([0.0, 0.0, 1.0, np.nan, 0.0, 0.0]), lo, hi, acc)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.02, 0.5), st.floats(-0.02, 0.02), st.sampled_from([0, 1, 2]), st.sampled_from([-1.0, 1.0]))
def test_bounds_of_a_state_that_stops_at_a_wall_are_the_widened_bounds_bit_for_bit(speed, offset, axis, direction):
    """Moving towards a wall with its stop, v^2/(2a), within 2 cm of it: where the discrete
    stop's last partial step decides whether a bound is widened."""
    lo, hi, acc = _MPC._limits(LIMITS)[:3]
    x0 = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    wall = hi[axis] if direction > 0 else lo[axis]
    x0[axis] = wall - direction * (speed * speed / (2 * acc[axis]) + offset)
    x0[3 + axis] = direction * speed
    fast, full = _MPC.bounds(x0, LIMITS), _MPC.widened_bounds(x0, LIMITS)
    assert np.array_equal(fast[0], full[0]) and np.array_equal(fast[1], full[1]) and fast[2] == full[2]
