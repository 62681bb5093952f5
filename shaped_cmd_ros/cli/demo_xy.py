"""``demo --goal-xy X Y``: the two-axis closed loop, each method against per-axis TORB.

Usage::

    ros2 run shaped_cmd_ros demo --goal-xy 1.0 0.6 --plot top.png \
        --ros-args --params-file config/xy_gantry.yaml

For each method (by default ``torb`` first, each axis planned on its own at its own
limits: the baseline; then the configured method) fresh ``shaper_xy`` and ``plant``
(``axes: 2``) nodes and a recorder run one move from ``initial_position`` to (X, Y) in
closed loop over the topics (:func:`shaped_cmd_ros.harness.run_move_xy`), once per plant
input (``--input``, both by default). Measured from the recorded ``joint_states``: the
planned move time; the largest distance from the straight start-goal line of the trolley
and of the load (the lowest mass, :func:`~shaped_cmd_ros.plant.xy.load_position`), over
the move, the stop and the window; the swing left after the stop in each plane, max
|theta| over every cable of the plane and the window. The table gives each method's as a
ratio to per-axis TORB's. Then the offline twin's figures for the same planned moves
(:func:`~shaped_cmd_ros.analysis_xy.simulate_xy_run`: the exact move sampled at the
plant's rate on the same pendulum, ideal drive, no stream and no timing), so that closed
loop and exact can be compared. ``--plot`` draws the top view of the recorded paths and
the swings (:func:`~shaped_cmd_ros.plot.plot_top_view`; of the first input's runs).

Parameters: the ``shaper_xy`` section (:data:`~shaped_cmd_ros.config.XY_SHAPER_PARAMS`)
and a ``plant`` section with ``axes: 2`` whose ``initial_position`` and
``initial_position_y`` are the shaper's ``initial_position``, as in
``config/xy_gantry.yaml``. A plant of one axis, or one that starts elsewhere, is refused
(one error line, exit 2) rather than changed for the run: it describes another rig, and a
silent change would hide that.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os

import numpy as np

from ..analysis_xy import DEVIATION_TOLERANCE, XYRun, simulate_xy_run
from ..config import INPUTS, ConfigError, PlantConfig, parse_ros_args
from ..harness import run_move_xy
from ..planners.xy import build
from ..plant.drive import plant_from_config
from .demo_joystick import REFERENCE
from .design_xy import config_of, goal_of, path_of, start_of
from .loop import closed_loop, design_each

TOOL = 'demo --goal-xy'


def plant_of(argv, drive: str | None, start) -> PlantConfig:
    """Return the plant's parameters: two axes, at rest at ``start`` (x, y) [m].

    ``drive`` (``--drive``) replaces the parameter drive.

    Raises
    ------
    ConfigError
        No plant section, a plant of one axis, or one that starts elsewhere.

    """
    values, _ = parse_ros_args(argv, 'plant')
    if drive is not None:
        values = {**values, 'drive': drive}
    cfg = PlantConfig.from_values(values)
    if cfg.axes != 2:
        raise ConfigError('axes', f'the plant has axes {cfg.axes}: {TOOL} needs a plant of '
                          'axes 2 (an x-y trolley; a /**/plant section as in '
                          'config/xy_gantry.yaml)')
    if cfg.initial_positions != tuple(start):
        raise ConfigError('initial_position', f'the plant starts at '
                          f'{list(cfg.initial_positions)} m (initial_position, '
                          f'initial_position_y), the shaper_xy at {list(start)} m: they must '
                          'be the same')
    return cfg


def _share(value: float, reference: float | None) -> str:
    return f'{100.0 * value / reference:9.2f}' if reference else f"{'-':>9}"


def table(runs: list[XYRun], paths: dict) -> str:
    """Return the table of two-axis runs, each figure also as a share of TORB's [%].

    Per method its kind of path (``paths``: method -> :func:`~.design_xy.path_of`), move
    time [s] and its ratio to TORB's; the trolley's largest distance from the line [m]
    and the load's [mm]; the swing after the stop in the x and the y plane [deg].
    """
    reference = next((r for r in runs if r.method == REFERENCE), None)
    lines = [f"{'method':<8}{'path':<10}{'move time':>10}{'/ TORB':>8}{'trolley off':>13}"
             f"{'load off':>10}{'of TORB':>9}{'swing x':>9}{'of TORB':>9}{'swing y':>9}"
             f"{'of TORB':>9}",
             f"{'':<8}{'':<10}{'[s]':>10}{'':>8}{'line [m]':>13}{'line [mm]':>10}"
             f"{'[%]':>9}{'[deg]':>9}{'[%]':>9}{'[deg]':>9}{'[%]':>9}"]
    for r in runs:
        ratio = f'{r.move_time / reference.move_time:8.3f}' if reference else f"{'-':>8}"
        lines.append(
            f'{r.method:<8}{paths[r.method]:<10}{r.move_time:10.3f}{ratio}'
            f'{r.trolley_deviation.value:13.2e}{1e3 * r.load_deviation:10.3f}'
            f'{_share(r.load_deviation, reference and reference.load_deviation)}'
            f'{math.degrees(r.swing[0]):9.3f}'
            f'{_share(r.swing[0], reference and reference.swing[0])}'
            f'{math.degrees(r.swing[1]):9.3f}'
            f'{_share(r.swing[1], reference and reference.swing[1])}')
    return '\n'.join(lines)


def _tables(runs: list[XYRun], paths: dict) -> str:
    """Return one closed-loop table per plant input, in the order run."""
    inputs = list(dict.fromkeys(r.input for r in runs))
    return '\n\n'.join(f'closed loop, input: {i}\n' + table([r for r in runs if r.input == i],
                                                               paths) for i in inputs)


def _plot(path: str, runs: list[XYRun], start, goal) -> None:
    """Draw the top view of the runs of the first plant input (the others' look the same)."""
    from ..plot import Trace, plot_top_view

    shown = runs[0].input
    traces = [Trace(r.method, r.t, r.trolley, r.load, np.degrees(r.phi), np.degrees(r.psi),
                    r.move_time) for r in runs if r.input == shown]
    plot_top_view(path, traces, start, goal, 'cable angle [deg]',
                  load_label='load (lowest mass)',
                  title=f'closed loop over the topics: shaper_xy -> plant (axes 2, input '
                  f'{shown}) -> joint_states; load = trolley + sum l_j sin(theta_j) per plane')


def run(argv, args, methods: list[str] | None) -> int:
    """Run the two-axis demo with the demo's parsed ``args``; return the exit code.

    ``methods``: as given to ``--methods``, else None for TORB and the configured method.
    """
    cfg = config_of(argv, any_method=True, tool=TOOL)  # each method takes its options
    goal = goal_of(args, cfg)
    start = start_of(cfg)
    if goal == start:
        raise ConfigError('--goal-xy', f'{list(goal)} m is where the move starts: nothing to '
                          'compare')
    plant_cfg = plant_of(argv, args.drive, start)
    inputs = INPUTS if args.input == 'both' else (args.input,)

    def design(method):
        config = cfg.for_method(method)
        return config, build(*config.axes)

    designed, notes = design_each(methods or dict.fromkeys([REFERENCE, cfg.x.method]), design)
    configs = {method: config for method, (config, _) in designed.items()}
    planners = {method: planner for method, (_, planner) in designed.items()}
    paths = {method: path_of(planner) for method, planner in planners.items()}
    pendulum = plant_from_config(plant_cfg).pendulum
    namespace = f'/demo_{os.getpid()}'
    distance = math.hypot(goal[0] - start[0], goal[1] - start[1])
    print(f'two axes, closed loop over ROS topics (namespace {namespace}) in real time, less '
          f'the stalls of the process: shaper_xy at {cfg.x.sample_rate:g} Hz -> '
          f'{pendulum.n}-pendulum x-y plant at {plant_cfg.rate:g} Hz -> joint_states; move '
          f'({start[0]:g}, {start[1]:g}) m -> ({goal[0]:g}, {goal[1]:g}) m ({distance:g} m); '
          f'swing = max |theta| of each plane over the {args.window:g} s after the move',
          flush=True)
    runs, left_out = [], 0.0
    with closed_loop(argv) as (context, stop):
        for plant_input, (method, planner) in itertools.product(inputs, planners.items()):
            print(f'  {method} ({plant_input}) ...', end=' ', flush=True)
            r = run_move_xy(context, configs[method],
                            dataclasses.replace(plant_cfg, input=plant_input), planner, goal,
                            args.window, namespace, stop)
            print(f'swing x {math.degrees(r.swing[0]):.3f} deg, y '
                  f'{math.degrees(r.swing[1]):.3f} deg', flush=True)
            left_out += r.left_out
            runs.append(r)
    print()
    if runs:
        print(_tables(runs, paths))
        print()
        twins = [simulate_xy_run(pendulum, planner, start, goal, args.window, plant_cfg.rate)
                 for planner in planners.values()]
        print(f'offline twin (the planned move sampled at {plant_cfg.rate:g} Hz on the same '
              'pendulum, ideal drive, no stream and no timing)')
        print(table(twins, paths))
        print('off line: the largest distance from the straight start-goal line over the '
              'move, the stop and the window (load: the lowest mass); offline the '
              f"trolley's is the planned path's, to {DEVIATION_TOLERANCE:.0e} m; swing: in the "
              'window after the move')
    for note in notes:
        print(f'note: {note}')
    if plant_cfg.drive != 'ideal':
        print(f'note: the closed-loop plant has the {plant_cfg.drive} drive, the offline twin '
              'the ideal one')
    if left_out:
        print(f'note: the shared clock left out {left_out:.3f} s in all, where callbacks came '
              'more than one setpoint period apart (a busy machine)')
    if runs:
        _plot(args.plot, runs, start, goal)
        print(f'plot: {os.path.abspath(args.plot)}')
    return 0 if runs else 1
