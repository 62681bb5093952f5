"""``design --goal-xy X Y``: the two-axis form of the design tool (node ``shaper_xy``).

Usage::

    ros2 run shaped_cmd_ros design --goal-xy 1.0 0.6 --plot top.png \
        --ros-args --params-file config/xy_gantry.yaml

It reads the two-axis shaper's parameters (:data:`~shaped_cmd_ros.config.XY_SHAPER_PARAMS`),
plans the move from ``initial_position`` to (X, Y) as the two-axis shaper would
(:func:`~shaped_cmd_ros.planners.xy.build`) and prints its summary
(:func:`~shaped_cmd_ros.analysis_xy.xy_summary`); ``--compare`` does so for every method.
"""

from __future__ import annotations

import json
import math

from ..analysis import with_torb_ratio
from ..analysis_xy import design_swing, xy_summary
from ..config import ConfigError, XYShaperConfig, parse_ros_args
from ..design import DesignError
from ..planners import METHODS
from ..planners.xy import XYPlanner, build
from .samples import save_csv

NODE_NAME = 'shaper_xy'
CSV_HEADER = 't,x,y,vx,vy,ax,ay'


def config_of(argv, any_method: bool, tool: str = 'design --goal-xy') -> XYShaperConfig:
    """Return the ``shaper_xy`` parameters of the command line, validated.

    A missing required parameter names the section to give (``tool`` says who reads it).
    """
    values, _ = parse_ros_args(argv, NODE_NAME)
    try:
        return XYShaperConfig.from_values(values, any_method=any_method)
    except ConfigError as exc:
        if not exc.reason.startswith('is required'):
            raise
        raise ConfigError(exc.name, f'{exc.reason}: {tool} reads the parameters '
                          f'of the node {NODE_NAME} (a /**/{NODE_NAME} section, as in '
                          'config/xy_gantry.yaml)') from None


def goal_of(args, cfg: XYShaperConfig) -> tuple[float, float]:
    """Return ``--goal-xy`` [m], finite and within each axis's ``position_limits``."""
    if args.goal is not None:
        raise ConfigError('--goal', 'is the one-axis goal: use --goal-xy X Y alone')
    goal = tuple(args.goal_xy)
    if not all(math.isfinite(g) for g in goal):
        raise ConfigError('--goal-xy', f'must be two finite numbers [m], got {list(goal)}')
    for axis, c, g in zip('xy', cfg.axes, goal, strict=True):
        if not c.within_limits(g):
            raise ConfigError('--goal-xy', f'{axis} = {g!r} m is outside position_limits '
                              f'{list(c.position_limits)} of axis {axis}')
    return goal


def start_of(cfg: XYShaperConfig) -> tuple[float, float]:
    """Return ``initial_position`` (x, y) [m]."""
    return cfg.x.initial_position, cfg.y.initial_position


def path_of(planner) -> str:
    """Return the kind of path of a two-axis planner: straight, in step or per axis."""
    if planner.straight:
        return 'straight'
    return 'in step' if isinstance(planner, XYPlanner) else 'per axis'


def _print_summary(s: dict, path: str) -> None:
    print(f"method            {s['method']} ({path})")
    print(f"move              ({s['start'][0]:g}, {s['start'][1]:g}) m -> "
          f"({s['goal'][0]:g}, {s['goal'][1]:g}) m ({s['distance']:g} m)")
    print(f"command length    {s['command_length']:.4f} s")
    print(f"move time         {s['move_time']:.4f} s")
    print(f"line deviation    {s['line_deviation']:.3e} m (trolley path from the straight "
          f"start-goal line, to {s['line_deviation_bound']:.0e} m)")
    print(f"{'axis':5} {'time [s]':>9} {'peak a / max [m/s^2]':>21} "
          f"{'peak v / max [m/s]':>19} {'residual %':>11}")
    for axis in ('x', 'y'):
        a = s[axis]
        print(f"{axis:5} {a['move_time']:9.4f} {a['peak_acceleration']:10.4f} / "
              f"{a['max_acceleration']:<8g} {a['peak_velocity']:9.4f} / {a['max_velocity']:<7g}"
              f" {a['residual_percent']:11.2e}")
    print(f"residual: worst design mode after each axis's move, % of an unshaped step of "
          f"its cruise speed, sampled at {s['sample_rate']:g} Hz")


def _trace(label: str, move, cfg, columns=None):
    from ..plot import Trace

    sw = design_swing(move, cfg)
    keep = slice(None) if columns is None else slice(0, columns)
    return Trace(label, sw.t, sw.trolley, sw.load, sw.offset_x[:, keep], sw.offset_y[:, keep],
                 move.duration)


def _plot(path: str, traces, cfg, start, goal, columns: str) -> None:
    from ..plot import plot_top_view

    plot_top_view(path, traces, start, goal,
                  f'equivalent pendulum offset q [m], {columns}',
                  load_label='trolley + q of mode 1',
                  title="the design's view (no pendulum model): each design mode as a simple "
                  "pendulum of length g / omega^2, q'' + 2 zeta omega q' + omega^2 q = -u'' in "
                  "each plane; load = trolley + q of the lowest mode")


def _compare(cfg: XYShaperConfig, start, goal) -> tuple[list[dict], dict]:
    rows, moves = [], {}
    for method in METHODS:
        try:
            c = cfg.for_method(method)
            planner = build(*c.axes)
        except (ConfigError, DesignError) as exc:
            rows.append({'method': method, 'error': str(exc)})
            continue
        moves[method] = planner.plan(start, goal)
        rows.append({**xy_summary(planner, moves[method], c), 'path': path_of(planner)})
    return with_torb_ratio(rows), moves


def _print_compare(rows, start, goal) -> None:
    print(f'all methods, move ({start[0]:g}, {start[1]:g}) m -> ({goal[0]:g}, {goal[1]:g}) m; '
          'line deviation: the trolley path from the straight line; residual per axis: '
          'worst design mode, % of an unshaped step')
    print(f"{'method':8} {'path':9} {'tau [s]':>8} {'move [s]':>9} {'/torb':>6} "
          f"{'line dev [m]':>13} {'resid x %':>10} {'resid y %':>10}")
    for r in rows:
        if 'error' in r:
            print(f"{r['method']:8} {r['error']}")
            continue
        print(f"{r['method']:8} {r['path']:9} {r['command_length']:8.4f} {r['move_time']:9.4f} "
              f"{r['ratio_to_torb']:6.3f} {r['line_deviation']:13.3e} "
              f"{r['x']['residual_percent']:10.2e} {r['y']['residual_percent']:10.2e}")


def run_xy(argv, args) -> int:
    """Run ``design --goal-xy`` on ``argv`` and its parsed options ``args``."""
    if args.compare and args.csv:
        raise ConfigError('--csv', 'writes one move: leave out --compare')
    cfg = config_of(argv, any_method=args.compare)
    goal = goal_of(args, cfg)
    start = start_of(cfg)
    if args.compare:
        rows, moves = _compare(cfg, start, goal)
        if args.json:
            print(json.dumps(rows))
        else:
            _print_compare(rows, start, goal)
        if args.plot:
            _plot(args.plot, [_trace(m, mv, cfg.for_method(m), 1) for m, mv in moves.items()],
                  cfg, start, goal, 'mode 1')
        return 0
    planner = build(*cfg.axes)
    move = planner.plan(start, goal)
    summary = {**xy_summary(planner, move, cfg), 'path': path_of(planner)}
    if args.plot:
        _plot(args.plot, [_trace(planner.method, move, cfg)], cfg, start, goal, 'every mode')
    if args.csv:
        save_csv(args.csv, move, cfg.x.sample_rate, CSV_HEADER)
    if args.json:
        print(json.dumps(summary))
    elif args.csv != '-':
        _print_summary(summary, summary['path'])
    return 0

