"""The package's programs that run solvers: the three nodes (`ros2 run stl_planner sim_node |
mpc_node | planner_node`), stl-mission and stl-bench, also as `python -m stl_planner.executables PROGRAM
[ARGS]`. Each holds SIGINT before it imports anything, that is before numpy, CasADi or rclpy
start a thread, so that no solver's SIGINT handler can take a Ctrl-C meant for the program
(ros_common.interrupts). `python -m stl_planner.planner_node` (and the others, and `python -m
stl_planner.mission_runner`) still run, but a Ctrl-C landing at the end of a solve can then be
lost."""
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


def stl_mission():
    hold_sigint()
    from stl_planner.mission_runner import main
    return main()


def stl_bench():
    hold_sigint()
    from stl_planner.bench import main
    return main()


PROGRAMS = {"sim_node": sim_node, "mpc_node": mpc_node, "planner_node": planner_node,
            "stl-mission": stl_mission, "stl-bench": stl_bench}

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in PROGRAMS:
        sys.exit(f"usage: python -m stl_planner.executables {{{','.join(PROGRAMS)}}} [ARGS]")
    name = sys.argv.pop(1)
    sys.argv[0] = name
    sys.exit(PROGRAMS[name]())
