"""The executables of the three nodes (`ros2 run stl_planner sim_node | mpc_node | planner_node`,
and `python -m stl_planner.executables NODE [ARGS]`). Each holds SIGINT before it imports its
node, that is before numpy, CasADi or rclpy start a thread, so that no solver's SIGINT handler
can take a Ctrl-C meant for the node (ros_common.interrupts). `python -m stl_planner.planner_node`
still runs, but a Ctrl-C landing at the end of a solve can then be lost."""
import sys

from ros_common.interrupts import hold_sigint


def sim_node():
    hold_sigint()
    from crazyflie_sim.sim_node import main
    main()


def mpc_node():
    hold_sigint()
    from mpc_tracker.mpc_node import main
    main()


def planner_node():
    hold_sigint()
    from stl_planner.planner_node import main
    main()


NODES = {"sim_node": sim_node, "mpc_node": mpc_node, "planner_node": planner_node}

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in NODES:
        sys.exit(f"usage: python -m stl_planner.executables {{{','.join(NODES)}}} [ARGS]")
    name = sys.argv.pop(1)
    sys.argv[0] = name
    NODES[name]()
