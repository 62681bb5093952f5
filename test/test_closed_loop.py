"""Closed loop: shaper_node drives plant_node over the topics, in one executor, in real time.

The swing left after the stop on the quintuple rig (config/quintuple_pendulum.yaml, 1 m
move), max |theta_i| over the 2 s after the planned end of the move, measured on this
2-core machine while others used it (the offline numbers are deterministic). The closed
loop runs as the demo does, on a clock shared by both nodes that leaves out the stalls of
the process (:class:`~shaped_cmd_ros.harness.StallFreeClock`):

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
from scipy.integrate import solve_ivp

from shaped_cmd_ros.analysis import sample_times
from shaped_cmd_ros.config import PlantConfig, ShaperConfig, parse_ros_args
from shaped_cmd_ros.harness import run_move, swing_after
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.planners.torb import TorbPlanner
from shaped_cmd_ros.plant.pendulum import (
    Pendulum,
    accelerations,
    make_state,
    simulate,
    split_state,
    step_rk4,
)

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


@pytest.mark.slow
def test_the_plant_sees_a_torb_step_from_the_first_sample_on():
    """Held samples of the move are the exact TORB input when its steps lie on the grid.

    ``Move.sample`` gives the right limit at a boundary, so the step at t = 0 is in the
    first sample: the plant stepped by :func:`step_rk4` on the held samples equals the
    exact TORB response (DOP853 over each constant piece, rtol = atol = 1e-12) to 1e-8
    rad. With the left limit (a = 0 at t = 0) it was a one-sample ramp, 1e-3 rad off.
    """
    move = TorbPlanner('torb', 0.3, 0.6).plan(0.0, 0.9)  # steps at 0, 0.5, 3.0, 3.5 s
    dt = 1e-3
    t = np.arange(round(4.5 / dt) + 1) * dt
    a = move.sample(t)[2]
    p = Pendulum(PLANT.masses, PLANT.lengths, PLANT.gravity, PLANT.joint_damping)
    state, held = make_state(p), [make_state(p)]
    for k in range(t.size - 1):
        state = step_rk4(p, state, a[k], a[k], dt)
        held.append(state)
    n = p.n

    def rhs(_, y, level):
        return np.concatenate([y[n:], accelerations(p, y[:n], y[n:], level)])

    y, exact = np.zeros(2 * n), [np.zeros(2 * n)]
    for k in range(t.size - 1):
        level = move.sample([t[k] + 0.5 * dt])[2][0]
        y = solve_ivp(rhs, (t[k], t[k + 1]), y, 'DOP853', args=(level,), rtol=1e-12,
                      atol=1e-12).y[:, -1]
        exact.append(y)
    theta = np.array(held)[:, 2:2 + n]
    assert np.max(np.abs(theta - np.array(exact)[:, :n])) < 1e-8


@pytest.fixture(scope='module')
def closed_loop(ros_module_context):
    """Run TORB and PIC once each through the real nodes; return {method: Run}."""
    runs = {}
    for m in ('torb', 'pic'):
        cfg = replace(SHAPER, method=m)
        runs[m] = run_move(ros_module_context, cfg, PLANT, make_planner(cfg), GOAL, WINDOW,
                           namespace='/closed_loop')
    return runs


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
        # The plant's input, the setpoints, within the limit, the peak among them.
        assert 0.99 < run.peak_acceleration / SHAPER.max_acceleration < 1.0 + 1e-9
        after = run.t >= run.move_time
        print(f'{run.method}: peak {run.peak_acceleration:.4f} m/s^2, trolley '
              f'{np.min(run.position[after]):.6f} to {np.max(run.position[after]):.6f} m '
              'after the move')
        # On the setpoints at rest from the first one after the move (the last state of
        # the move may still be extrapolated past its end by up to a period, 0.6 mm here).
        assert np.all(np.abs(run.position[after] - GOAL) < 1e-3), run.method
        assert run.position[-1] == pytest.approx(GOAL, abs=1e-12), run.method
