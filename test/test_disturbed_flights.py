"""Seeded disturbances through sim_node and stl-mission: a disturbed flight differs from an
undisturbed one, the same seed repeats it exactly, and the report says what was on."""
import json

import pytest
from rclpy.parameter import Parameter

from crazyflie_sim.params import hover_pwm
from crazyflie_sim.sim_node import SimNode
from rosutil import Spinner, wait_for
from test_sim_node import Probe, t


def fly(**disturbances) -> list:
    """Positions over 40 lockstep periods of open-loop hover, commands sent one per period."""
    overrides = [Parameter("lockstep", value=True), Parameter("start_hovering", value=True),
                 Parameter("initial_position", value=[0.0, 0.0, 1.0]),
                 Parameter("lockstep_timeout_s", value=60.0)]
    overrides += [Parameter(k, value=v) for k, v in disturbances.items()]
    with Spinner() as ros:
        sim = ros.add(SimNode(context=ros.context, parameter_overrides=overrides))
        probe = ros.add(Probe(ros.context))
        # time stands still until the first command (lockstep): discovery first, then step
        wait_for(lambda: probe.cmd.get_subscription_count() > 0 and sim.odom_pub.get_subscription_count() > 0,
                 20, "the simulator and the probe matched both ways")

        def now():
            with probe.lock:
                return t(probe.odoms[-1]) if probe.odoms else -1.0

        probe.send(thrust=0.0)
        for k in range(1, 41):
            wait_for(lambda: now() >= 0.02 * k - 1e-9, 10, f"odometry of period {k}")
            probe.send(thrust=hover_pwm())
        wait_for(lambda: now() >= 0.82 - 1e-9, 10, "the last period")
        with probe.lock:
            return [(t(m), m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z)
                    for m in probe.odoms]


@pytest.mark.timeout(120)
def test_wind_moves_the_vehicle_and_the_same_seed_repeats_the_flight():
    calm = fly()
    gusty = dict(wind=[1.0, 0.0, 0.0], gust_rms=0.3, seed=7)
    first, again, other = fly(**gusty), fly(**gusty), fly(**{**gusty, "seed": 8})
    assert first == again                                 # seeded: bit for bit
    assert first != other                                 # another seed, other gusts
    assert first[-1][1] > calm[-1][1] + 1e-3               # blown downwind (+x)


@pytest.mark.timeout(180)
def test_the_report_says_which_disturbances_were_on(tmp_path):
    from stl_planner.mission_runner import main

    report = tmp_path / "r.json"
    code = main(["test/data/short_mission.yaml", "--bag", str(tmp_path / "bag"), "--report", str(report),
                 "--sim-param", "wind=[0.3, 0.0, 0.0]", "--sim-param", "seed=3"])
    r = json.loads(report.read_text())
    assert r["disturbances"] == {"wind": [0.3, 0.0, 0.0], "seed": 3}
    assert code in (0, 1, 3) and r["verdict"] in ("satisfied", "violated", "undecided")
