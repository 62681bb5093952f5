"""``demo``: the shaper driving the simulated plant, one move per method, and the comparison.

Usage::

    ros2 run shaped_cmd_ros demo --methods torb,pic,wic --plot demo.png \
        --ros-args --params-file config/quintuple_pendulum.yaml

Each method's planner is designed once, then one closed-loop move of the real nodes runs
per method and plant input (:func:`shaped_cmd_ros.harness.run_move`), in real time less
the stalls of the process: about 50 s per input for the seven methods on the quintuple
rig. ``--input`` chooses what the plant follows: the ``setpoint`` stream, the shaper's
``joint_trajectory`` sampled on the plant's clock, or ``both`` (the default: one table
each).

With ``--goal-xy X Y`` it runs the two-axis form instead (``shaper_xy`` and a plant of
two axes, straight-line PIC against per-axis TORB): see :mod:`shaped_cmd_ros.cli.demo_xy`.
With ``--joystick`` it runs a scripted joystick on the operator assist instead, against
the unshaped ramp: see :mod:`shaped_cmd_ros.cli.demo_joystick`. With ``--workflow`` it
runs the identification workflow instead (a test move, its modes identified, designs at
them compared with those at the configured modes): see
:mod:`shaped_cmd_ros.cli.demo_workflow`.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import sys
import time

import numpy as np

from ..config import (
    DRIVES,
    INPUTS,
    ConfigError,
    PlantConfig,
    ShaperConfig,
    arguments_outside_ros,
    parse_ros_args,
)
from ..harness import SWING_WINDOW, Run, run_move
from ..joystick import LIMITS as JOYSTICK_LIMITS
from ..planners import METHODS, make_planner
from ..workflow import BAND, FREE_RESPONSE, TEST_MOVE
from .loop import closed_loop, design_each
from .tool import run_tool

REFERENCE = 'torb'
#: Every registered method, the reference first: the table gives the others relative to it.
DEFAULT_METHODS = (REFERENCE,) + tuple(m for m in METHODS if m != REFERENCE)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='demo', description='Run the shaper and the simulated plant in closed loop, one '
        'move per method, and compare the swing left after the stop (parameters of both '
        'nodes after --ros-args, as for shaper_node and plant_node).')
    p.add_argument('--goal', type=float, default=None,
                   help='target position [m] (default: 1.0 m from initial_position)')
    p.add_argument('--goal-xy', type=float, nargs=2, metavar=('X', 'Y'), default=None,
                   help='a two-axis move to (x, y) [m] instead: the shaper_xy node and a '
                   'plant of axes 2 (parameters as in config/xy_gantry.yaml), by default '
                   'per-axis torb and the configured method; the table gives the trolley\'s '
                   "and the load's distance from the straight line and the swing in each "
                   'plane, closed loop and offline, and --plot draws the top view')
    p.add_argument('--methods', default=None,
                   help='comma-separated methods (default: ' + ','.join(DEFAULT_METHODS)
                   + '; with --joystick or --goal-xy: torb and the configured method)')
    p.add_argument('--plot', metavar='FILE.png', default='demo.png',
                   help='figure of trolley position and angles per method (default: '
                   '%(default)s in the current directory)')
    p.add_argument('--window', type=float, default=SWING_WINDOW,
                   help='swing window after the move [s] (default: %(default)s)')
    p.add_argument('--drive', choices=DRIVES, default=None,
                   help="the plant's trolley drive, over its parameter drive (the servo's "
                   'other parameters come from the plant section)')
    w = p.add_argument_group('know the modes (--workflow)')
    w.add_argument('--workflow', action='store_true',
                   help='a torb test move, its modes identified from joint_states, then pic '
                   'at the configured and at the identified modes, a robust pic and zv, zvd '
                   'at the configured modes, one move each (--methods is not used; the '
                   'window is at least 1.5 periods of the slowest identified mode, after the '
                   "drive's settling time)")
    w.add_argument('--test-move', type=float, default=TEST_MOVE, metavar='D',
                   help='test move [m] (default: %(default)s)')
    w.add_argument('--record', type=float, default=FREE_RESPONSE, metavar='T',
                   help='free response recorded after the test move [s] (default: '
                   '%(default)s)')
    w.add_argument('--band', type=float, default=BAND,
                   help='frequency band of the robust pic, at least the identified '
                   'uncertainty (default: %(default)s = +-5 %%)')
    j = p.add_argument_group('operator assist (--joystick)')
    j.add_argument('--joystick', action='store_true',
                   help='a scripted joystick on velocity_command (start, speed up, reversal, '
                   'release, restart, silence until velocity_timeout stops it, a request '
                   'into the upper limit), one run per method against the unshaped torb '
                   'ramp: the swing after each change and the latency (the plant follows '
                   'the setpoint stream; --goal, --window and --input are not used)')
    j.add_argument('--limits', type=float, nargs=2, metavar=('MIN', 'MAX'), default=None,
                   help='position_limits of the joystick run [m] (default: the configured '
                   f'ones, else initial_position {JOYSTICK_LIMITS[0]:+g}, '
                   f'{JOYSTICK_LIMITS[1]:+g})')
    p.add_argument('--input', choices=INPUTS + ('both',), default='both',
                   help="what the plant follows: the setpoint stream, the joint_trajectory "
                   "sampled on its own clock, or both, one table each (default: %(default)s)")
    return p


def _methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(',') if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if not methods or unknown:
        raise ConfigError('--methods', f"expected some of {', '.join(METHODS)}, got {text!r}")
    return list(dict.fromkeys(methods))


def _tables(runs: list[Run]) -> str:
    """Return one table per plant input, in the order run."""
    inputs = list(dict.fromkeys(r.input for r in runs))
    if len(inputs) == 1:
        return _table(runs)
    return '\n\n'.join(f'input: {i}\n' + _table([r for r in runs if r.input == i])
                        for i in inputs)


def _table(runs: list[Run]) -> str:
    reference = next((r for r in runs if r.method == REFERENCE), None)
    lines = [f"{'method':<8}{'move time':>11}{'/ TORB':>8}{'peak acc':>10}"
             f"{'swing':>10}{'of TORB':>9}",
             f"{'':<8}{'[s]':>11}{'':>8}{'[m/s^2]':>10}{'[deg]':>10}{'[%]':>9}"]
    for r in runs:
        ratio = f'{r.move_time / reference.move_time:8.3f}' if reference else f"{'-':>8}"
        share = (f'{100.0 * r.swing / reference.swing:9.2f}' if reference and reference.swing
                 else f"{'-':>9}")
        lines.append(f'{r.method:<8}{r.move_time:11.3f}{ratio}{r.peak_acceleration:10.3f}'
                     f'{np.degrees(r.swing):10.3f}{share}')
    return '\n'.join(lines)


def _check_window(window: float) -> None:
    if not (np.isfinite(window) and window > 0.0):
        raise ConfigError('--window', f'must be > 0 s, got {window:g}')


def run(argv) -> int:
    """Run the demo on ``argv`` (without the program name); return the exit code."""
    began = time.monotonic()
    args = _parser().parse_args(arguments_outside_ros(argv))
    methods = None if args.methods is None else _methods(args.methods)
    if args.joystick and args.workflow:
        raise ConfigError('--joystick', 'one of --joystick and --workflow, not both')
    if args.goal_xy is not None:  # the nodes shaper_xy and a plant of two axes
        other = '--joystick' if args.joystick else '--workflow' if args.workflow else None
        if other:
            raise ConfigError('--goal-xy', f'is the two-axis move demo: leave out {other}')
        _check_window(args.window)
        from .demo_xy import run as run_xy_demo
        code = run_xy_demo(argv, args, methods)
        print(f'demo took {time.monotonic() - began:.1f} s')
        return code
    shaper_values, _ = parse_ros_args(argv, 'shaper')
    plant_values, _ = parse_ros_args(argv, 'plant')
    cfg = ShaperConfig.from_values(shaper_values, any_method=True)  # each method its options
    if args.drive is not None:
        plant_values = {**plant_values, 'drive': args.drive}
    plant_cfg = PlantConfig.from_values(plant_values)
    if args.joystick:  # no goal, window or input: the script and its limits instead
        from .demo_joystick import run as run_joystick_demo
        code = run_joystick_demo(argv, args, methods, cfg, plant_cfg)
        print(f'demo took {time.monotonic() - began:.1f} s')
        return code
    inputs = INPUTS if args.input == 'both' else (args.input,)
    goal = cfg.initial_position + 1.0 if args.goal is None else args.goal
    if not np.isfinite(goal) or not cfg.within_limits(goal):
        raise ConfigError('--goal', f'{goal:g} m is not finite or outside position_limits')
    _check_window(args.window)
    if goal == cfg.initial_position:
        raise ConfigError('--goal', f'{goal:g} m is where the move starts: nothing to compare')
    if args.workflow:
        from .demo_workflow import run as run_workflow_demo
        code = run_workflow_demo(argv, args, cfg, plant_cfg, goal)
        print(f'demo took {time.monotonic() - began:.1f} s')
        return code
    planners, notes = design_each(methods or DEFAULT_METHODS,
                                  lambda method: make_planner(cfg.for_method(method)))
    namespace = f'/demo_{os.getpid()}'
    print(f'closed loop over ROS topics (namespace {namespace}) in real time, less the stalls '
          f'of the process: shaper at {cfg.sample_rate:g} Hz -> setpoint -> '
          f'{len(plant_cfg.masses)}-pendulum plant at {plant_cfg.rate:g} Hz -> joint_states; '
          f'move {cfg.initial_position:g} m -> {goal:g} m; swing = max |theta_i| over the '
          f'{args.window:g} s after the move', flush=True)
    runs, left_out = [], 0.0
    with closed_loop(argv) as (context, stop):
        for plant_input, (method, planner) in itertools.product(inputs, planners.items()):
            print(f'  {method} ({plant_input}) ...', end=' ', flush=True)
            r = run_move(context, cfg.for_method(method),
                         dataclasses.replace(plant_cfg, input=plant_input), planner, goal,
                         args.window, namespace, stop)
            print(f'swing {np.degrees(r.swing):.3f} deg', flush=True)
            left_out += r.left_out
            runs.append(r)
    print()
    if runs:
        print(_tables(runs))
        print('move time: planned; peak acc: the largest setpoint acceleration that the plant '
              'integrated; swing: in the window after the move')
    for note in notes:
        print(f'note: {note}')
    if left_out:
        print(f'note: the shared clock left out {left_out:.3f} s in all, where callbacks came '
              'more than one setpoint period apart (a busy machine)')
    if runs:
        from ..plot import plot_runs
        plot_runs(args.plot, runs, goal)
        print(f'plot: {os.path.abspath(args.plot)}')
    print(f'demo took {time.monotonic() - began:.1f} s')
    return 0 if runs else 1


def main(argv=None) -> int:
    """Entry point: one clear error line and exit code 2 for bad input (:mod:`.tool`)."""
    return run_tool('demo', run, argv)


if __name__ == '__main__':
    sys.exit(main())
