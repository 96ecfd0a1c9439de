"""One fleet vehicle's sim_node, mpc_node and planner_node, spun in a process of their own.

stl-mission --fleet ... --planner-executor vehicle starts one of these per vehicle
(`python -m stl_planner.executables fleet_vehicle CONFIG`), so that the vehicles' loops run on
both cores; the recorder and FleetClock stay in stl-mission's process, and every message
between the two goes over DDS as between any two ROS processes. CONFIG is a JSON file written
by VehicleProcess: {"namespace", "domain_id", "executor", "expect", "sim", "mpc", "planner"},
the last three each a node's parameters (fleet.vehicle_parameters).

The parent and the child talk over the child's stdin and stdout, one line at a time:
1. the child builds its nodes and waits until its subscriptions hear the topics only others
   publish (`expect` in CONFIG: topic -> publishers, its commands from FleetClock and the
   peers' plans), then prints one JSON line: {"ready": namespace, "publishers": {topic: count},
   "subscriptions": {topic: count}, "disturbances": [...]}, so that the parent can wait until
   its recorder and FleetClock are matched to every one of them;
2. the parent writes "start" once the recorder has the latched mission: the child starts its
   simulator;
3. SIGINT (held, as in every executable of the package), or the end of stdin (the parent is
   gone), ends the child: its nodes are destroyed and it exits 0.
"""
from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

START_LINE = "start"


def _wait_for_remote(executor, nodes, expect: dict, stop, timeout: float) -> None:
    """Until each subscription of ours on a topic of `expect` is matched to that many
    publishers in other processes, and ours to each other (or an interrupt); TimeoutError
    after `timeout` s."""
    from .mission_runner import unmatched_topics

    deadline = time.monotonic() + timeout
    while unmatched_topics(nodes, remote_publishers=expect):
        if stop.is_set():
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f"DDS discovery incomplete after {timeout:g} s: "
                               f"{', '.join(unmatched_topics(nodes, remote_publishers=expect))}")
        executor.spin_once(timeout_sec=0.01)


def main(argv=None) -> int:
    import rclpy

    from ros_common.interrupts import InterruptFlag
    from ros_common.node import shutdown
    from ros_common.params import ParameterError

    from .fleet import vehicle_nodes
    from .mission import MissionError
    from .mission_runner import PROCESS_START_TIMEOUT_S, flight_executor, release_nodes, topic_counts

    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: fleet_vehicle CONFIG.json (started by stl-mission --fleet ... --planner-executor vehicle)",
              file=sys.stderr)
        return 2
    config = json.loads(Path(argv[0]).read_text())
    stop = InterruptFlag()
    commands: list = []          # the parent's lines; None once its end of the pipe closed

    def read_parent():
        commands.extend(line.strip() for line in sys.stdin)
        commands.append(None)

    reader = threading.Thread(target=read_parent, name="parent", daemon=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(config["domain_id"]))
    nodes, executor = [], None
    try:
        try:
            nodes = vehicle_nodes(ctx, config["namespace"], config, own_clock=True)
            sim = nodes[0]
            executor = flight_executor(config["executor"], ctx)
            for node in nodes:
                executor.add_node(node)
            _wait_for_remote(executor, nodes, config["expect"], stop, PROCESS_START_TIMEOUT_S)
        except (ParameterError, MissionError, TimeoutError) as err:   # one line; the parent names the vehicle
            print(f"fleet_vehicle {config['namespace']}: {err}", file=sys.stderr)
            return 2
        print(json.dumps({"ready": config["namespace"],
                          "publishers": topic_counts(p for n in nodes for p in n.publishers),
                          "subscriptions": topic_counts(s for n in nodes for s in n.subscriptions),
                          "disturbances": sim.sim.config.disturbances.active()}), flush=True)
        reader.start()
        while not stop.is_set(at_most_every=0.01):
            if commands:
                if commands[0] is None:        # stdin closed: the parent is gone
                    break
                if commands.pop(0) == START_LINE:
                    sim.start()
            executor.spin_once(timeout_sec=0.1)
    finally:
        release_nodes(executor)
        for node in nodes:
            node.destroy_node()
        shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
