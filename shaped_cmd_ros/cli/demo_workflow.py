"""``demo --workflow``: know the modes, in the closed loop of the real nodes.

Usage::

    ros2 run shaped_cmd_ros demo --workflow --plot workflow.png \
        --ros-args --params-file config/servo_pendulum.yaml

Runs :func:`shaped_cmd_ros.workflow.run_workflow` with every move a closed-loop run of
fresh ``shaper`` and ``plant`` nodes over the topics (:func:`~shaped_cmd_ros.harness.
run_move`): a TORB test move recorded from ``joint_states``, its modes identified
in-process, then one move per design on the same driven plant, the comparison table and
the figure (:func:`~shaped_cmd_ros.plot.plot_workflow`). About two minutes of real time
on the 12 m crane (a test move and five moves of about 10 s, each with 12 s of swing).
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..config import ConfigError, PlantConfig, ShaperConfig
from ..harness import run_move
from ..identify import IdentifyError
from ..plant.drive import plant_from_config
from ..workflow import Runner, modes_text, run_workflow, settle_time, table
from .loop import closed_loop


def closed_loop_runner(context, plant: PlantConfig, namespace: str, stop) -> Runner:
    """Return the workflow's runner: one :func:`run_move` of fresh nodes per move."""
    def runner(shaper, planner, goal, window):
        return run_move(context, shaper, plant, planner, goal, window, namespace, stop)
    return runner


def check_options(cfg: ShaperConfig, test_move: float, record: float, band: float) -> None:
    """Raise :class:`ConfigError` for a bad ``--test-move``, ``--record`` or ``--band``."""
    if not (math.isfinite(test_move) and test_move != 0.0
            and cfg.within_limits(cfg.initial_position + test_move)):
        raise ConfigError('--test-move', f'expected a finite distance other than 0 m within '
                          f'position_limits, got {test_move:g}')
    if not (math.isfinite(record) and record > 0.0):
        raise ConfigError('--record', f'expected a time > 0 s, got {record:g}')
    if not (math.isfinite(band) and 0.0 < band <= 0.9):
        raise ConfigError('--band', f'expected a relative band in (0, 0.9], got {band:g}')


def run(argv, args, cfg: ShaperConfig, plant_cfg: PlantConfig, goal: float) -> int:
    """Run the workflow demo with the demo's parsed ``args``; return the exit code."""
    check_options(cfg, args.test_move, args.record, args.band)
    plant = plant_from_config(plant_cfg)
    settle = settle_time(plant)
    namespace = f'/demo_{os.getpid()}'
    print(f'know the modes, closed loop over ROS topics (namespace {namespace}) in real time: '
          f'{plant.drive.describe(plant.pendulum)}', flush=True)
    with closed_loop(argv) as (context, stop):
        try:
            workflow = run_workflow(
                cfg, closed_loop_runner(context, plant_cfg, namespace, stop), settle, goal,
                args.test_move, args.record, args.window, args.band,
                progress=lambda line: print(f'  {line}', flush=True))
        except IdentifyError as exc:
            raise RuntimeError(f'identify: {exc}') from None
    print()
    print(modes_text(workflow, cfg, plant))
    print()
    print(table(workflow))
    left_out = workflow.test.left_out + sum(r.run.left_out for r in workflow.results)
    if left_out:
        print(f'note: the shared clock left out {left_out:.3f} s in all, where callbacks came '
              'more than one setpoint period apart (a busy machine)')
    from ..plot import plot_workflow
    plot_workflow(args.plot, workflow)
    print(f'plot: {os.path.abspath(args.plot)}')
    best = min(workflow.results, key=lambda r: r.residual)
    print(f'least residual swing: {best.candidate.label}, '
          f'{np.degrees(best.residual):.4f} deg in a {best.run.move_time:.3f} s move')
    return 0
