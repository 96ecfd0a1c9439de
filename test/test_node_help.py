"""`--help` prints the node's parameters and exits 0 without starting the node."""
import subprocess
import sys

import pytest

from crazyflie_sim import sim_node
from mpc_tracker import mpc_node
from stl_planner import planner_node


@pytest.mark.timeout(120)
@pytest.mark.parametrize("module,flag", [(planner_node, "--help"), (mpc_node, "-h"), (sim_node, "--help")])
def test_help_lists_the_parameters_and_exits_0(module, flag):
    prog = module.__name__.rsplit(".", 1)[-1]
    # a mission that does not exist: a node that started would exit 2 on it
    out = subprocess.run([sys.executable, "-m", module.__name__, flag, "--ros-args", "-p", "mission:=/no/such"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: ros2 run stl_planner {prog}")
    for name, spec in module.PARAMETERS.items():
        assert any(line.split()[:1] == [name] and spec.description in line for line in out.stdout.splitlines()), name
    assert "[INFO]" not in out.stdout + out.stderr      # no node was started
