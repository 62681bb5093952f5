"""``design``: the offline twin of shaper_node (same parameters, no ROS graph).

Usage::

    ros2 run shaped_cmd_ros design --goal 0.55 --json \
        --ros-args --params-file config/quintuple_pendulum.yaml -p method:=wic

With ``--goal-xy X Y`` it is the twin of the two-axis shaper instead: the parameters of
the node ``shaper_xy`` (:mod:`.design_xy`).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..analysis import compare, summarize
from ..config import ConfigError, ShaperConfig, arguments_outside_ros, parse_ros_args
from ..design import DesignError
from ..planners import METHODS, make_planner
from .samples import save_csv
from .tool import run_tool

NODE_NAME = 'shaper'
CSV_HEADER = 't,position,velocity,acceleration'


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='design', description='Design a shaped move offline from the shaper parameters '
        '(given after --ros-args, as for shaper_node).')
    p.add_argument('--goal', type=float, default=None,
                   help='target position [m] (default: 1.0 m from initial_position)')
    p.add_argument('--goal-xy', type=float, nargs=2, metavar=('X', 'Y'), default=None,
                   help='two-axis target (x, y) [m]: the shaper_xy node\'s parameters, '
                   'the move from its initial_position')
    p.add_argument('--csv', metavar='FILE', help='write the move sampled at sample_rate '
                   '(t,position,velocity,acceleration; with --goal-xy t,x,y,vx,vy,ax,ay); '
                   '- for stdout')
    p.add_argument('--json', action='store_true', help='print the summary as one JSON object')
    p.add_argument('--plot', metavar='FILE.png',
                   help='draw the profiles (with --goal-xy: the top view and the swing)')
    p.add_argument('--compare', action='store_true', help='all methods side by side')
    return p


def _print_summary(s: dict) -> None:
    print(f"method            {s['method']}")
    print(f"move              {s['start']:g} m -> {s['goal']:g} m ({s['distance']:+g} m)")
    print(f"command length    {s['command_length']:.4f} s")
    print(f"move time         {s['move_time']:.4f} s")
    print(f"peak acceleration {s['peak_acceleration']:.4f} m/s^2")
    print(f"cruise velocity   {s['cruise_velocity']:.4f} m/s")
    print(f"residual          {s['residual_percent']:.2e} % of an unshaped step, worst mode, "
          f"sampled at {s['sample_rate']:g} Hz")


def _compare(cfg: ShaperConfig, goal: float) -> tuple[list[dict], dict]:
    """Return the rows of every method, and each method's move (designed once)."""
    planners = {}
    for method in METHODS:
        try:
            planners[method] = make_planner(cfg.for_method(method))
        except (ConfigError, DesignError) as exc:
            planners[method] = str(exc)
    moves = {m: p.plan(cfg.initial_position, goal) for m, p in planners.items()
             if not isinstance(p, str)}
    return compare(planners, moves, cfg.modes, cfg.sample_rate), moves


def _print_compare(rows, goal) -> None:
    print(f'all methods, move to {goal:g} m; residual after the accelerate part over an '
          'unshaped step, worst design mode; band: frequency ratio (true / design, all modes '
          'together) where it stays <= 5 %')
    print(f"{'method':8} {'tau [s]':>8} {'move [s]':>9} {'/torb':>6} {'a_max':>7} "
          f"{'jerk':>8} {'resid %':>9} {'5 % band':>15}")
    for r in rows:
        if 'error' in r:
            print(f"{r['method']:8} {r['error']}")
            continue
        jerk = 'step' if np.isinf(r['peak_jerk']) else f"{r['peak_jerk']:.4g}"
        print(f"{r['method']:8} {r['command_length']:8.4f} {r['move_time']:9.4f} "
              f"{r['ratio_to_torb']:6.3f} {r['peak_acceleration']:7.4f} {jerk:>8} "
              f"{r['residual_percent']:9.2e} {r['band_low']:7.4f}-{r['band_high']:.4f}")


def run(argv) -> int:
    """Run the tool on ``argv`` (without the program name); return the exit code."""
    args = _parser().parse_args(arguments_outside_ros(argv))
    if args.goal_xy is not None:
        from .design_xy import run_xy
        return run_xy(argv, args)
    values, _ = parse_ros_args(argv, NODE_NAME)
    # For --compare the options are every method's: each takes those that apply to it.
    cfg = ShaperConfig.from_values(values, any_method=args.compare)
    goal = cfg.initial_position + 1.0 if args.goal is None else args.goal
    if not np.isfinite(goal):
        raise ConfigError('--goal', f'must be finite, got {goal!r}')
    if not cfg.within_limits(goal):
        raise ConfigError('--goal', f'{goal!r} m is outside position_limits '
                          f'{list(cfg.position_limits)}')
    if args.compare:
        rows, moves = _compare(cfg, goal)
        if args.json:
            print(json.dumps([{k: v for k, v in r.items() if k != 'curve'} for r in rows]))
        else:
            _print_compare(rows, goal)
        if args.plot:
            from ..plot import plot_comparison
            plot_comparison(args.plot, cfg.sample_rate, rows, moves)
        return 0
    planner = make_planner(cfg)
    move = planner.plan(cfg.initial_position, goal)
    if args.plot:
        from ..plot import plot_move
        plot_move(args.plot, planner, move, cfg)
    summary = summarize(planner, move, cfg.modes, cfg.sample_rate)
    if args.csv:
        save_csv(args.csv, move, cfg.sample_rate, CSV_HEADER)
    if args.json:
        print(json.dumps(summary))
    elif args.csv != '-':
        _print_summary(summary)
    return 0


def main(argv=None) -> int:
    """Entry point: one clear error line and exit code 2 for bad input (:mod:`.tool`)."""
    return run_tool('design', run, argv)


if __name__ == '__main__':
    sys.exit(main())
