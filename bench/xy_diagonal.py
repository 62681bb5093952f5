"""A diagonal two-axis move of the quintuple rig, every method against per-axis TORB.

The shaper is the ``shaper_xy`` section of ``config/xy_gantry.yaml``, the load the
``plant`` section of ``config/quintuple_pendulum.yaml`` in both planes (two planar
pendulums under the ideal drive, :func:`shaped_cmd_ros.analysis_xy.simulate_xy_run`),
offline at 1 kHz. For each
method: the move time, the largest distance of trolley and load from the straight line,
and the swing after the stop (largest |angle| of any cable in each plane over the window),
with the ratios to per-axis TORB. ``test_analysis_xy.py`` checks the PIC, TORB and ZV
rows.

Run from the repository root: ``python bench/xy_diagonal.py [X Y]`` (default 1.0 0.6).
"""

import sys
from pathlib import Path

import numpy as np

# The working tree, also when the package is not installed.
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shaped_cmd_ros.analysis_xy import simulate_xy_run  # noqa: E402
from shaped_cmd_ros.config import (  # noqa: E402
    ConfigError,
    PlantConfig,
    XYShaperConfig,
    load_params_file,
)
from shaped_cmd_ros.design import DesignError  # noqa: E402
from shaped_cmd_ros.planners import METHODS  # noqa: E402
from shaped_cmd_ros.planners.xy import build  # noqa: E402
from shaped_cmd_ros.plant.pendulum import Pendulum  # noqa: E402

WINDOW = 4.0  # [s] after the stop: three periods of the lowest mode


def main(argv) -> None:
    """Print the table for the goal in ``argv`` (x, y) [m]."""
    goal = tuple(float(v) for v in argv) if argv else (1.0, 0.6)
    cfg = XYShaperConfig.from_values(
        load_params_file(str(ROOT / 'config/xy_gantry.yaml'), 'shaper_xy'), any_method=True)
    plant = PlantConfig.from_values(
        load_params_file(str(ROOT / 'config/quintuple_pendulum.yaml'), 'plant'))
    rig = Pendulum(plant.masses, plant.lengths, plant.gravity)
    start = (cfg.x.initial_position, cfg.y.initial_position)
    runs = {}
    for method in ('torb',) + tuple(m for m in METHODS if m != 'torb'):
        try:
            planner = build(*cfg.for_method(method).axes)
        except (ConfigError, DesignError) as exc:
            print(f'{method}: skipped: {exc}')
            continue
        runs[method] = simulate_xy_run(rig, planner, start, goal, WINDOW)
    torb = runs['torb']
    print(f'quintuple rig, {start} -> {goal} m, 1 kHz, swing over {WINDOW:g} s after the stop')
    print(f"{'method':8}{'path':>10}{'move [s]':>10}{'/ torb':>8}{'trolley off':>13}"
          f"{'load off':>11}{'/ torb':>9}{'swing x':>9}{'swing y':>9}{'/ torb':>9}")
    print(f"{'':8}{'':>10}{'':>10}{'':>8}{'[m]':>13}{'[m]':>11}{'':>9}{'[deg]':>9}"
          f"{'[deg]':>9}{'(worst)':>9}")
    for method, r in runs.items():
        swing = max(s / t for s, t in zip(r.swing, torb.swing, strict=True))
        print(f"{method:8}{'straight' if r.straight else 'per axis':>10}{r.move_time:10.3f}"
              f'{r.move_time / torb.move_time:8.3f}{r.trolley_deviation.value:13.2e}'
              f'{r.load_deviation:11.2e}{r.load_deviation / torb.load_deviation:9.1e}'
              f'{np.degrees(r.swing[0]):9.4f}{np.degrees(r.swing[1]):9.4f}{swing:9.1e}')


if __name__ == '__main__':
    main(sys.argv[1:])
