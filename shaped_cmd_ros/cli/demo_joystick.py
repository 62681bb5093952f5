"""``demo --joystick``: a scripted joystick on the operator assist, against the unshaped ramp.

Usage::

    ros2 run shaped_cmd_ros demo --joystick --plot joystick.png \
        --ros-args --params-file config/quintuple_pendulum.yaml

One closed-loop run of fresh ``shaper`` and ``plant`` nodes per method
(:func:`shaped_cmd_ros.harness.run_joystick`), each given the same script
(:data:`shaped_cmd_ros.joystick.SCRIPT`: start, speed up, reversal, release, restart, a
silence that the ``velocity_timeout`` ends with a stop, and a request that cruises into
the upper position limit, where the shaper stops by itself), with ``position_limits`` set
for the run (``--limits``, else the configuration's, else ``initial_position`` -0.5 m and
+1.6 m). ``torb`` is
the unshaped reference: in velocity mode each change is a ramp at ``max_acceleration``
(a reversal ramps through rest). The table gives, per change and method, the swing
max |theta_i| over every cable from the end of the change to the start of the next one,
and the latency from the request as sent to the first changed setpoint; then where each
run stopped against the limit. About 20 s of real time per method.
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from .. import joystick
from ..config import ConfigError, PlantConfig, ShaperConfig
from ..harness import run_joystick
from ..planners import make_planner
from .loop import closed_loop, design_each

REFERENCE = 'torb'


def limits_of(cfg: ShaperConfig, limits) -> tuple:
    """Return the run's position_limits [m]: ``limits``, the configured, or the default.

    The default lies around ``initial_position`` (:data:`~shaped_cmd_ros.joystick.LIMITS`).

    Raises
    ------
    ConfigError
        Limits that are not finite, not increasing, or do not hold ``initial_position``.

    """
    if limits is None:
        limits = cfg.position_limits or tuple(cfg.initial_position + d for d in joystick.LIMITS)
    low, high = limits
    if not (math.isfinite(low) and math.isfinite(high) and low < cfg.initial_position < high):
        raise ConfigError('--limits', f'expected MIN < initial_position '
                          f'({cfg.initial_position:g} m) < MAX, finite, got {low:g} {high:g}')
    return float(low), float(high)


def methods_of(methods: list[str] | None, cfg: ShaperConfig) -> list[str]:
    """Return the methods to run: the reference first, then ``methods`` or the configured."""
    chosen = methods if methods is not None else [cfg.method]
    return list(dict.fromkeys([REFERENCE, *chosen]))


def _number(x: float, width: int, digits: int) -> str:
    return f'{x:{width}.{digits}f}' if math.isfinite(x) else f"{'-':>{width}}"


def table(runs: list[joystick.JoystickRun]) -> str:
    """Return the per-change table of ``runs`` (the reference first), and the final positions.

    Swing [deg] and latency [ms] per method; each other method's swing also as a share
    of the reference's [%]; then each run's final setpoint and trolley position against
    the limit ahead, and the furthest either came past it over the whole run.
    """
    reference = runs[0].method == REFERENCE
    per_run = [joystick.changes(r) for r in runs]
    head = f"{'':<14}{'':>7}{'':>9}"
    names = f"{'change':<14}{'t':>7}{'request':>9}"
    units = f"{'':<14}{'[s]':>7}{'[m/s]':>9}"
    for k, r in enumerate(runs):
        share = reference and k > 0
        head += f'  {r.method:<{26 if share else 17}}'
        names += f"  {'swing':>8}{'latency':>9}" + (f"{'of ' + REFERENCE:>9}" if share else '')
        units += f"  {'[deg]':>8}{'[ms]':>9}" + (f"{'[%]':>9}" if share else '')
    lines = [head.rstrip(), names, units]
    for i, first in enumerate(per_run[0]):
        request = '-' if first.request is None else f'{first.request:+.3f}'
        line = f'{first.label:<14}{first.start:7.2f}{request:>9}'
        for k, changes in enumerate(per_run):
            c = changes[i] if i < len(changes) else None
            swing = np.degrees(c.swing) if c else math.nan
            line += f'  {_number(swing, 8, 4)}{_number(1e3 * c.latency if c else math.nan, 9, 1)}'
            if reference and k > 0:
                base = np.degrees(per_run[0][i].swing)
                line += _number(100.0 * swing / base if base > 0.0 else math.nan, 9, 3)
        lines.append(line)
    bound = joystick.limit_ahead(runs[0])
    lines.append('')
    lines.append(f'limit ahead of the last request: {bound:g} m')
    for r in runs:
        past = max(np.max(joystick.past_limit(r, r.setpoints[:, 1])),
                   np.max(joystick.past_limit(r, r.position)))
        lines.append(f'final {r.method}: setpoint {r.setpoints[-1, 1]:.9f} m, trolley '
                     f'{r.position[-1]:.9f} m; furthest past the limit {past:.3g} m')
    return '\n'.join(lines)


def run(argv, args, methods: list[str] | None, cfg: ShaperConfig,
        plant_cfg: PlantConfig) -> int:
    """Run the joystick demo with the demo's parsed ``args``; return the exit code."""
    limits = limits_of(cfg, args.limits)
    try:
        joystick.check_script(joystick.SCRIPT, cfg.velocity_timeout)
    except ValueError as exc:
        raise ConfigError('velocity_timeout', str(exc)) from None
    plant_cfg = dataclasses.replace(plant_cfg, input='setpoint')

    def design(method):
        shaper = dataclasses.replace(cfg.for_method(method), position_limits=limits)
        return shaper, make_planner(shaper)

    planners, notes = design_each(methods_of(methods, cfg), design)
    namespace = f'/demo_{os.getpid()}'
    print(f'joystick, closed loop over ROS topics (namespace {namespace}) in real time, less '
          f'the stalls of the process: requests on velocity_command every {joystick.REPEAT:g} '
          f's while held, none in a silence; velocity_timeout {cfg.velocity_timeout:g} s; '
          f'position_limits [{limits[0]:g}, {limits[1]:g}] m for the run; {REFERENCE}: the '
          'unshaped ramp at max_acceleration', flush=True)
    runs = []
    with closed_loop(argv) as (context, stop):
        for method, (shaper, planner) in planners.items():
            print(f'  {method} ...', end=' ', flush=True)
            r = run_joystick(context, shaper, plant_cfg, planner, namespace=namespace,
                             stop=stop)
            worst = np.nanmax([c.swing for c in joystick.changes(r)])
            print(f'largest swing after a change {np.degrees(worst):.4f} deg', flush=True)
            runs.append(r)
    print()
    if runs:
        print(table(runs))
        print('swing: max |theta_i| over every cable from the end of the change (the first '
              'setpoint after the last accelerating one) to the start of the next change; '
              'latency: from the request as sent (the timeout: the last request plus '
              'velocity_timeout) to the first setpoint that differs from the state held; '
              '-: none (a swing: the change had not ended when the next one began, the '
              'script being timed for changes of about 1.1 s)')
    for note in notes:
        print(f'note: {note}')
    left_out = sum(r.left_out for r in runs)
    if left_out:
        print(f'note: the shared clock left out {left_out:.3f} s in all, where callbacks came '
              'more than one setpoint period apart (a busy machine)')
    if runs:
        from ..plot import plot_joystick
        plot_joystick(args.plot, runs)
        print(f'plot: {os.path.abspath(args.plot)}')
    return 0 if runs else 1
