"""Fault suite: a killed MPC. The simulator's firmware watchdog must level the vehicle after
0.5 s without setpoints and switch the motors off after 2 s, and say so on /diagnostics."""
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter

from crazyflie_sim.sim_node import SimNode
from mpc_tracker.mpc_node import MPCNode
from rosutil import Spinner, wait_for


class DiagnosticsProbe(Node):
    def __init__(self, context):
        super().__init__("killed_mpc_probe", context=context)
        self.messages = []
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 100)

    def on_diagnostics(self, msg):
        self.messages += [st.message for st in msg.status if st.name == "cf1/sim_node"]


@pytest.mark.timeout(90)
def test_a_killed_mpc_leaves_the_vehicle_to_the_firmware_watchdog():
    with Spinner() as ros:
        sim = ros.add(SimNode(context=ros.context, parameter_overrides=[
            Parameter("real_time_factor", value=1.0), Parameter("start_hovering", value=True),
            Parameter("initial_position", value=[0.0, 0.0, 1.0])]))
        probe = ros.add(DiagnosticsProbe(ros.context))
        # the MPC in a context of its own, as its own process would be: leaving the block kills it
        with Spinner() as mpc_process:
            mpc_process.add(MPCNode(context=mpc_process.context, parameter_overrides=[
                Parameter("use_sim_time", value=True)]))
            wait_for(lambda: "flying" in probe.messages, 30, "the MPC flying the vehicle")
        seen = len(probe.messages)
        wait_for(lambda: "watchdog: level" in probe.messages[seen:], 30, "the watchdog levelling out")
        wait_for(lambda: "watchdog: shutdown" in probe.messages[seen:], 30, "the watchdog cutting the motors")
        levelled = probe.messages.index("watchdog: level", seen)
        assert probe.messages.index("watchdog: shutdown", seen) > levelled
        assert sim.sim.controller.watchdog_state(sim.sim.time) == "shutdown"
