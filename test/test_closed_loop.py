"""Closed loop: shaper_node drives plant_node over the topics, in one executor, in real time.

The swing left after the stop on the quintuple rig (config/quintuple_pendulum.yaml, 1 m
move), max |theta_i| over the 2 s after the planned end of the move, measured on this
2-core machine while others used it (the offline numbers are deterministic). The closed
loop runs as the demo does, on a clock shared by both nodes that leaves out the stalls of
the process (:class:`~shaped_cmd_ros.cli.demo.StallFreeClock`):

========  ============================  ==================================
method    offline, simulate at 1 kHz    closed loop, real time (10 runs)
========  ============================  ==================================
torb      33.55 deg                     33.51 to 33.61 deg
pic       0.0108 deg (0.03 % of torb)   0.02 to 0.53 deg (0.05 to 1.6 %)
========  ============================  ==================================

The PIC leaves the linearised modes at rest; what the nonlinear plant keeps offline is
the effect of the large angles (7 deg on the lowest cable while accelerating). The closed
loop adds the timing of a best-effort real-time loop in Python: each setpoint is held
from its arrival until the next one, so the jitter of the shaper's ticks, of the delivery
and of the plant's steps distorts the acceleration a little; the busier the machine, the
more. The trolley ends exactly on the goal: the ideal drive keeps it on the setpoints.
"""

import functools
import os
from dataclasses import replace

import installed
import numpy as np
import pytest

from shaped_cmd_ros.analysis import sample_times
from shaped_cmd_ros.cli.demo import run_move, swing_after
from shaped_cmd_ros.config import PlantConfig, ShaperConfig, parse_ros_args
from shaped_cmd_ros.design import make_planner
from shaped_cmd_ros.plant.pendulum import Pendulum, simulate, split_state

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
ARGS = ['--ros-args', '--params-file', QUINTUPLE]
SHAPER = ShaperConfig.from_values(parse_ros_args(ARGS, 'shaper')[0])
PLANT = PlantConfig.from_values(parse_ros_args(ARGS, 'plant')[0])
GOAL = 1.0
WINDOW = 2.0


@functools.cache
def offline_swing(method):
    """Return the swing [rad] of the exact move sampled at 1 kHz, simulated offline."""
    move = make_planner(replace(SHAPER, method=method)).plan(SHAPER.initial_position, GOAL)
    t = sample_times(move.duration + WINDOW, 1000.0)
    p = Pendulum(PLANT.masses, PLANT.lengths, PLANT.gravity, PLANT.joint_damping)
    _, _, theta, _ = split_state(p, simulate(p, t, move.sample(t)[2]))
    return swing_after(t, theta, move.duration, WINDOW)


def test_offline_swing_of_the_pic_on_the_nonlinear_plant():
    pic, torb = offline_swing('pic'), offline_swing('torb')
    print(f'offline swing: pic {np.degrees(pic):.4f} deg, torb {np.degrees(torb):.2f} deg')
    assert 0.0 < np.degrees(pic) < 0.02  # measured 0.0108 deg
    assert np.degrees(torb) == pytest.approx(33.55, abs=0.05)


@pytest.fixture(scope='module')
def closed_loop(ros_module_context):
    """Run TORB and PIC once each through the real nodes; return {method: Run}."""
    return {m: run_move(ros_module_context, replace(SHAPER, method=m), PLANT, GOAL, WINDOW,
                        namespace='/closed_loop') for m in ('torb', 'pic')}


def test_pic_leaves_a_small_fraction_of_the_torb_swing(closed_loop):
    torb, pic = closed_loop['torb'], closed_loop['pic']
    print(f'closed loop swing: pic {np.degrees(pic.swing):.3f} deg, torb '
          f'{np.degrees(torb.swing):.2f} deg, ratio {100 * pic.swing / torb.swing:.2f} %; '
          f'clock left out {pic.left_out:.3f} s, {torb.left_out:.3f} s')
    assert pic.swing < 0.05 * torb.swing  # measured 0.05 to 1.6 %
    # The loop reproduces the offline TORB: what it leaves is the model's, not the loop's.
    assert torb.swing == pytest.approx(offline_swing('torb'), rel=0.03)


def test_the_trolley_ends_at_the_goal(closed_loop):
    for run in closed_loop.values():
        # The peak is that of the trolley's velocity record, which also holds the
        # corrections of the ideal drive at each setpoint: where TORB's acceleration jumps
        # by a, the setpoint before the corner is extrapolated past it for up to a
        # setpoint period (2 ms), and the next one takes back up to 2 ms * a within a 1 ms
        # step: up to 3 a in the record (measured 1.04 a to 1.9 a), while the pendulum
        # only ever sees accelerations of the setpoints. On PIC's smooth command the
        # correction is the jerk's share of the extrapolation (measured up to 0.1 %).
        limit = 3.0 if run.method == 'torb' else 1.01
        assert 0.99 < run.peak_acceleration / SHAPER.max_acceleration < limit
        after = run.t >= run.move_time
        print(f'{run.method}: peak {run.peak_acceleration:.4f} m/s^2, trolley '
              f'{np.min(run.position[after]):.6f} to {np.max(run.position[after]):.6f} m '
              'after the move')
        # On the setpoints at rest from the first one after the move (the last state of
        # the move may still be extrapolated past its end by up to a period, 0.6 mm here).
        assert np.all(np.abs(run.position[after] - GOAL) < 1e-3), run.method
        assert run.position[-1] == pytest.approx(GOAL, abs=1e-12), run.method
