"""``identify`` live: a test move through the real shaper and plant nodes over topics."""

import json

import numpy as np
import pytest
from rclpy.parameter import Parameter

from shaped_cmd_ros.cli import identify as cli
from shaped_cmd_ros.harness import StallFreeClock
from shaped_cmd_ros.nodes.plant import PlantNode
from shaped_cmd_ros.nodes.shaper import ShaperNode
from shaped_cmd_ros.plant.pendulum import Pendulum, linear_modes

MASSES = [0.21, 0.11, 0.21, 0.11, 0.11]
LENGTHS = [0.15, 0.15, 0.10, 0.10, 0.10]
DAMPING = [1e-4]


@pytest.mark.slow
def test_live_test_move_identifies_the_quintuple_rig(capfd, ros_context, spin_in_background):
    # capfd, not capsys: rclpy's events executor enables faulthandler on the real stderr.
    namespace = '/identify_live'
    # One clock for both nodes that leaves out the stalls of a busy process, as the
    # closed-loop harness does: a stall pauses the test move and the record together
    # instead of corrupting the record with the stall.
    clock = StallFreeClock(1.0 / 500.0)
    shaper = ShaperNode(clock=clock, context=ros_context, namespace=namespace,
                        parameter_overrides=[
        Parameter('method', value='torb'), Parameter('natural_frequencies', value=[4.713]),
        Parameter('max_acceleration', value=0.5), Parameter('max_velocity', value=0.03)])
    plant = PlantNode(clock=clock, context=ros_context, namespace=namespace, parameter_overrides=[
        Parameter('masses', value=MASSES), Parameter('lengths', value=LENGTHS),
        Parameter('joint_damping', value=DAMPING)])
    # One thread for the shared clock (it is read by one thread only).
    spin_in_background(shaper, plant, shaper.stream_node)
    code = cli.main(['--move', '0.05', '--duration', '6', '--json',
                     '--ros-args', '-r', f'__ns:={namespace}'])
    out, err = capfd.readouterr()
    assert code == 0, err
    summary = json.loads(out)
    truth = linear_modes(Pendulum(MASSES, LENGTHS, joint_damping=DAMPING)).omega
    confident = [m['natural_frequency'] for m in summary['modes'] if not m['uncertain']]
    # The three strongest modes at least, each within 0.1 % of the plant's linear modes.
    assert len(confident) >= 3
    for omega in confident:
        assert np.min(np.abs(truth / omega - 1.0)) < 1e-3
