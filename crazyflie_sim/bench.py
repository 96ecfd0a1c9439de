"""python -m crazyflie_sim.bench: how much faster than real time the simulator runs.

1. the core loop (rigid body at the physics rate + 500 Hz onboard PID), no ROS;
2. sim_node in lockstep against a trivial command publisher that answers every odometry
   message with a hover setpoint (one process, one SingleThreadedExecutor, Fast DDS).
Median and p95 over --repeats runs; peak resident memory at the end.
"""
from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np

from .params import hover_pwm
from .simulator import SimConfig, Simulator


def core_rtf(seconds: float, physics_hz: float) -> float:
    sim = Simulator(SimConfig(initial_position=(0, 0, 1), start_hovering=True, physics_rate_hz=physics_hz))
    thrust = hover_pwm()
    start = time.perf_counter()
    for k in range(int(seconds / 0.02)):
        sim.command(1.0 if k % 100 < 50 else -1.0, 0.5, 0.0, thrust)   # a square-wave roll
        sim.advance(0.02)
    return seconds / (time.perf_counter() - start)


def node_rtf(seconds: float) -> float:
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from ros_common.stamps import to_seconds

    from .sim_node import SimNode

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=os.getpid() % 200 + 20)
    sim = SimNode(context=ctx, parameter_overrides=[
        Parameter("lockstep", value=True), Parameter("start_hovering", value=True),
        Parameter("initial_position", value=[0.0, 0.0, 1.0])])
    pilot = Node("pilot", context=ctx)
    pub = pilot.create_publisher(Twist, "/cf1/cmd_vel_legacy", 10)
    state = {"t": 0.0, "n": 0}

    def answer(msg: Odometry):
        state["t"] = to_seconds(msg.header.stamp)
        cmd = Twist()
        cmd.linear.z = 0.0 if state["n"] == 0 else hover_pwm()
        state["n"] += 1
        pub.publish(cmd)

    pilot.create_subscription(Odometry, "/cf1/odom", answer, 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(sim)
    ex.add_node(pilot)
    while pub.get_subscription_count() == 0:
        ex.spin_once(timeout_sec=0.05)
    sim.publish_state()
    start, t_start = time.perf_counter(), state["t"]
    while state["t"] - t_start < seconds:
        ex.spin_once(timeout_sec=0.5)
    rtf = (state["t"] - t_start) / (time.perf_counter() - start)
    ex.shutdown()
    sim.destroy_node()
    pilot.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return rtf


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--no-node", action="store_true", help="skip the ROS node benchmark")
    args = ap.parse_args(argv)
    for hz in (1000.0, 500.0):
        rtf = [core_rtf(args.seconds, hz) for _ in range(args.repeats)]
        print(f"core loop, physics {hz:g} Hz + 500 Hz PID: real-time factor median {np.median(rtf):6.1f}x "
              f"p95-slowest {np.percentile(rtf, 5):6.1f}x  ({np.median(rtf) * hz:,.0f} physics steps/s)")
    if not args.no_node:
        rtf = [node_rtf(args.seconds) for _ in range(args.repeats)]
        print(f"sim_node lockstep (20 ms per command) + command publisher: real-time factor median "
              f"{np.median(rtf):6.1f}x p95-slowest {np.percentile(rtf, 5):6.1f}x")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory: {peak:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
