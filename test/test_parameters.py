"""Parameters the way `ros2 param` drives them (issue 11), with rclpy in-process: descriptors
carry the description, the range and read_only; a read-only parameter's set is refused with the
reason; a live one takes effect (the MPC's weights in its next QP solution, the simulator's
real-time factor in its clock); the parameter files hold overrides only."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter

from crazyflie_sim import sim_node
from mpc_tracker import mpc_node
from mpc_tracker.mpc import DoubleIntegratorMPC, Limits, MPCConfig
from ros_common.params import ParameterError, Spec, check_set, coerce, declare
from rosutil import Spinner
from stl_planner import planner_node

ROOT = Path(__file__).resolve().parent.parent
SHORT = Path(__file__).parent / "data" / "short_mission.yaml"
NODES = {"planner_node": planner_node, "mpc_node": mpc_node, "sim_node": sim_node}


def bounded(spec: Spec) -> bool:
    return spec.low is not None or spec.positive or spec.high is not None


@pytest.mark.timeout(60)
@pytest.mark.parametrize("name", list(NODES))
def test_descriptors_carry_description_range_and_read_only(name):
    specs = NODES[name].PARAMETERS
    with Spinner() as ros:
        node = ros.add(Node(f"described_{name}", context=ros.context))
        values = declare(node, specs)
        for key, spec in specs.items():
            d = node.describe_parameter(key)
            assert spec.description and spec.description in d.description, key
            assert d.read_only == bool(spec.read_only), key
            assert (spec.read_only in d.description) if spec.read_only else ("when set" in d.description), key
            assert values[key] == coerce(key, spec.default, spec), key
            if isinstance(spec.default, bool) or not bounded(spec):
                assert not d.floating_point_range and not d.integer_range, key
            elif isinstance(spec.default, int):
                (r,) = d.integer_range
                assert r.from_value <= (spec.low if spec.low is not None else 0) and r.step == 1, key
                assert spec.high is None or r.to_value == spec.high, key
            elif isinstance(spec.default, (float, list)):
                (r,) = d.floating_point_range
                low = 0.0 if spec.positive else spec.low
                assert low is None or r.from_value == (min(low, spec.unset) if spec.unset is not None else low), key
                assert r.to_value == (spec.high if spec.high is not None else float("inf")), key
            if bounded(spec) or spec.choices:
                assert d.additional_constraints, key     # "> 0", ">= 1, or 0.0: not set", "one of ..."
        # every node has parameters that change while it runs, and ones that cannot
        assert any(s.read_only for s in specs.values()) and any(not s.read_only for s in specs.values())


def test_check_set_refuses_a_read_only_parameter_with_its_reason():
    specs = {"a": Spec(1.0, "a", read_only="built at start-up"), "b": Spec(1.0, "b", low=0.0)}
    refused = check_set(specs, [Parameter("a", value=2.0)])
    assert not refused.successful and refused.reason == "a is read-only: built at start-up"
    assert not check_set(specs, [Parameter("b", value=-1.0)]).successful
    assert check_set(specs, [Parameter("b", value=2)]).successful          # an integer for a double


def qp_inputs(mpc: DoubleIntegratorMPC):
    """2 cm off a reference at rest, at rest (no input at its limit): the position weight decides
    how hard it pulls."""
    N = mpc.N
    x0 = np.array([0.02, -0.01, 1.0, 0.0, 0.0, 0.0])
    p_ref = np.tile([0.0, 0.0, 1.0], (N + 1, 1))
    return x0, p_ref, np.zeros((N + 1, 3)), np.zeros((N, 3)), np.zeros(3), Limits()


@pytest.mark.timeout(60)
def test_mpc_weights_set_live_change_the_next_qp_solution():
    with Spinner() as ros:
        mpc = ros.add(mpc_node.MPCNode(context=ros.context, parameter_overrides=[
            Parameter("run_on_odometry", value=True)]))          # no timer: nothing ticks on its own
        qp = mpc.tracker.mpc
        before = qp.solve(*qp_inputs(qp))
        qp.reset()
        (result,) = mpc.set_parameters([Parameter("q_position", value=100.0)])
        assert result.successful, result.reason
        after = qp.solve(*qp_inputs(qp))
        assert mpc.tracker.mpc is qp and mpc.tracker.cfg.mpc.q_position == 100.0   # not rebuilt
        # the same solution as a QP built with that weight, and another than before
        fresh = DoubleIntegratorMPC(replace(MPCConfig(), q_position=100.0)).solve(*qp_inputs(qp))
        assert before.success and after.success and fresh.success
        assert np.allclose(after.u, fresh.u, atol=1e-3)
        assert np.abs(after.u[0]).max() > 1.5 * np.abs(before.u[0]).max()      # pulls harder
        # `ros2 param set /mpc_node r_rate 5` sends an integer: taken as 5.0
        (result,) = mpc.set_parameters([Parameter("r_rate", value=5)])
        assert result.successful and mpc.tracker.cfg.mpc.r_rate == 5.0
        assert mpc.get_parameter("r_rate").type_ == Parameter.Type.DOUBLE      # stored as the double
        assert list(qp.weights) == [100.0, 1.0, 0.5, 5.0, 10.0]
        # out of range: refused, nothing changes
        (result,) = mpc.set_parameters([Parameter("q_velocity", value=-1.0)])
        assert not result.successful and mpc.tracker.cfg.mpc.q_velocity == 1.0


@pytest.mark.timeout(60)
def test_mpc_read_only_parameters_are_refused_and_live_ones_apply():
    with Spinner() as ros:
        mpc = ros.add(mpc_node.MPCNode(context=ros.context, parameter_overrides=[
            Parameter("run_on_odometry", value=True)]))
        for name, value in (("horizon_steps", 50), ("dt", 0.01), ("solver", "qrqp"), ("robot_name", "cf2")):
            (result,) = mpc.set_parameters([Parameter(name, value=value)])
            assert not result.successful and "read-only" in result.reason, name
            assert mpc_node.PARAMETERS[name].read_only in mpc.describe_parameter(name).description
        assert mpc.tracker.mpc.N == 100 and mpc.get_parameter("horizon_steps").value == 100
        # the tracker's own settings and the thrust model take effect from the next tick
        result = mpc.set_parameters_atomically([Parameter("thrust_trim", value=500.0),
                                                Parameter("yaw_gain", value=1.0),
                                                Parameter("command_lookahead_s", value=0.04)])
        assert result.successful
        cfg = mpc.tracker.cfg
        assert cfg.conversion.thrust_trim == 500.0 and cfg.yaw_gain == 1.0 and mpc.tracker._lookahead == 2
        # limits: the parameters', and a mission's over them; a mission that does not load is refused
        (result,) = mpc.set_parameters([Parameter("max_velocity", value=[0.4, 0.4, 0.3])])
        assert result.successful and mpc.tracker.limits.velocity == (0.4, 0.4, 0.3)
        (result,) = mpc.set_parameters([Parameter("mission", value=str(SHORT))])
        mission = yaml.safe_load(SHORT.read_text())
        assert result.successful and mpc.tracker.limits.velocity == (mission["limits"]["velocity"],) * 3
        limits = mpc.tracker.limits
        (result,) = mpc.set_parameters([Parameter("mission", value="/no/such/mission.yaml")])
        assert not result.successful and "no/such" in result.reason
        assert mpc.tracker.limits is limits and mpc.p["mission"] == str(SHORT)
        result = mpc.set_parameters_atomically([Parameter("clock_timeout_s", value=3.0),
                                                Parameter("path_every_ticks", value=2)])
        assert result.successful and mpc.clock_watchdog.timeout == 3.0 and mpc.path_every == 2


@pytest.mark.timeout(60)
def test_a_bad_start_up_value_is_one_line_naming_it():
    with Spinner() as ros:
        with pytest.raises(ParameterError, match="parameter q_position: must be >= 0"):
            mpc_node.MPCNode(context=ros.context, parameter_overrides=[Parameter("q_position", value=-1.0)])
        with pytest.raises(ParameterError, match="parameter horizon_steps: must be <= 10000"):
            mpc_node.MPCNode(context=ros.context, parameter_overrides=[Parameter("horizon_steps", value=20000)])


@pytest.mark.timeout(60)
def test_a_start_below_the_floor_is_refused():
    """A 2D mission at altitude_2d -1 was planned, and a simulator started at z = -1 (under the
    floor at z = 0, which the physics then snapped it up to): both are start-up errors now."""
    with Spinner() as ros:
        with pytest.raises(ParameterError, match="parameter altitude_2d: must be > 0"):
            planner_node.PlannerNode(context=ros.context, parameter_overrides=[Parameter("altitude_2d", value=-1.0)])
        with pytest.raises(ValueError, match=r"initial_position z = -1 m is below the floor at z = 0"):
            sim_node.SimNode(context=ros.context, parameter_overrides=[
                Parameter("initial_position", value=[0.0, 0.0, -1.0])])


class FakeWall:
    """time.monotonic of sim_node, moved by the test (no real time passes, none is asserted)."""

    def __init__(self):
        self.now = 100.0

    def monotonic(self):
        return self.now


@pytest.mark.timeout(60)
def test_real_time_factor_set_live_changes_the_simulated_clock_rate(monkeypatch):
    from geometry_msgs.msg import Twist

    from crazyflie_sim.params import hover_pwm

    wall = FakeWall()
    monkeypatch.setattr(sim_node, "time", wall)
    with Spinner() as ros:
        sim = ros.add(sim_node.SimNode(context=ros.context, parameter_overrides=[
            Parameter("start_hovering", value=True), Parameter("initial_position", value=[0.0, 0.0, 1.0]),
            Parameter("autostart", value=False)]))                 # no timers: the test ticks it
        sim.started = True
        hover = Twist()
        hover.linear.z = float(hover_pwm())
        sim.on_command(hover)                                      # the first command starts time
        sim.on_realtime_tick()
        wall.now += 1.0
        sim.on_realtime_tick()
        assert sim.sim.time == pytest.approx(1.0, abs=2e-3)
        (result,) = sim.set_parameters([Parameter("real_time_factor", value=0.5)])
        assert result.successful and sim.rtf == 0.5
        wall.now += 2.0
        sim.on_realtime_tick()
        assert sim.sim.time == pytest.approx(2.0, abs=2e-3)        # 1 s + 2 s x 0.5, no jump
        (result,) = sim.set_parameters([Parameter("real_time_factor", value=0.0)])
        assert not result.successful and sim.rtf == 0.5
        (result,) = sim.set_parameters([Parameter("seed", value=7)])
        assert not result.successful and "read-only" in result.reason
        (result,) = sim.set_parameters([Parameter("control_period_s", value=0.01)])
        assert result.successful and sim.period == 0.01


@pytest.mark.timeout(120)
def test_planner_live_and_read_only_parameters():
    with Spinner() as ros:
        planner = ros.add(planner_node.PlannerNode(context=ros.context, parameter_overrides=[
            Parameter("mission", value=str(SHORT)), Parameter("resume_wait_s", value=0.0)]))
        for name, value in (("spline", "rest_to_rest"), ("N", 12), ("replan_period_s", 0.5),
                            ("altitude_2d", 1.0)):
            (result,) = planner.set_parameters([Parameter(name, value=value)])
            assert not result.successful and "read-only" in result.reason, name
        result = planner.set_parameters_atomically([Parameter("sample_period_s", value=0.05),
                                                    Parameter("clock_timeout_s", value=2.5),
                                                    Parameter("odometry_margin_m", value=0.25)])
        assert result.successful
        assert planner.p["sample_period_s"] == 0.05 and planner.p["odometry_margin_m"] == 0.25
        assert planner.clock_watchdog.timeout == 2.5
        (result,) = planner.set_parameters([Parameter("sample_period_s", value=-0.05)])
        assert not result.successful and planner.p["sample_period_s"] == 0.05


@pytest.mark.parametrize("name", list(NODES))
def test_parameter_files_hold_only_overrides_of_declared_parameters(name):
    """config/*.yaml cannot disagree silently with the defaults: it holds no default (a value
    equal to the node's is refused here), and every key it has is a declared parameter with a
    valid value."""
    specs = NODES[name].PARAMETERS
    text = (ROOT / "config" / f"{name.removesuffix('_node')}.yaml").read_text()
    assert "ros2 param describe" in text
    (node, entry), = yaml.safe_load(text).items()
    assert node == name
    for key, value in entry["ros__parameters"].items():
        assert key in specs, f"{key}: not a parameter of {name}"
        assert coerce(key, value, specs[key]) != coerce(key, specs[key].default, specs[key]), \
            f"{key}: the default again (it lives in {name}'s PARAMETERS)"
