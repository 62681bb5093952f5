"""Design latency of PIC and WIC (command length search included) for 1, 5 and 20 modes.

Printed beside two baselines measured in the same run on the same modes: a multi-mode ZV
shaper (the classical convolved design) and one Ruckig trajectory calculation. Times are
medians of repeated runs (the machine is shared: compare ratios, not absolute values).

Run from the repository root: ``python bench/bench_design.py``.
"""

import time

import numpy as np
from ruckig import InputParameter, Ruckig, Trajectory

from shaped_cmd_ros.commands import impulse
from shaped_cmd_ros.commands.pic import FAMILY as PIC
from shaped_cmd_ros.commands.wic import FAMILY as WIC
from shaped_cmd_ros.design import design_shaped
from shaped_cmd_ros.modes import Modes

FAMILY = {PIC.name: PIC, WIC.name: WIC}

CASES = {
    1: Modes([4.71], 0.0),
    5: Modes([4.71, 10.3, 17.4, 20.9, 30.6], 0.0),
    20: Modes(np.geomspace(1.0, 100.0, 20), 0.02),
}
V_MAX, A_MAX = 0.3, 0.9


def median_time(func, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def ruckig_once():
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [V_MAX], [A_MAX], [20.0]
    Ruckig(1).calculate(inp, Trajectory(1))


def main():
    design_shaped(PIC, CASES[1], V_MAX, A_MAX)  # imports and caches warm
    base_ruckig = median_time(ruckig_once, 200)
    print(f'{"modes":>5} {"method":>6} {"tau [s]":>8} {"shortest [ms]":>14} '
          f'{"fixed tau [ms]":>15} {"MMZV [ms]":>10} {"vs MMZV":>8} {"vs ruckig":>10}')
    for n, modes in CASES.items():
        mmzv = median_time(lambda m=modes: impulse.multi_mode(impulse.zv, m.omega, m.zeta), 20)
        for method in ('pic', 'wic'):
            repeat = 5 if n < 20 else 3
            d = design_shaped(FAMILY[method], modes, V_MAX, A_MAX)
            family = FAMILY[method]
            shortest = median_time(lambda m=modes, f=family: design_shaped(f, m, V_MAX, A_MAX),
                                   repeat)
            fixed = median_time(lambda m=modes, f=family, t=d.tau:
                                design_shaped(f, m, V_MAX, A_MAX, command_length=t), repeat)
            print(f'{n:5d} {method:>6} {d.tau:8.4f} {1e3 * shortest:14.1f} {1e3 * fixed:15.2f} '
                  f'{1e3 * mmzv:10.3f} {shortest / mmzv:8.0f} {shortest / base_ruckig:10.0f}')
    print(f'ruckig: one jerk-limited trajectory in {1e6 * base_ruckig:.1f} us')


if __name__ == '__main__':
    main()
