"""``identify``: the vibration modes of a recorded response, or of a live test move.

Usage::

    ros2 run shaped_cmd_ros identify --csv record.csv --yaml modes.yaml --plot modes.png
    ros2 run shaped_cmd_ros identify --move 0.05 --duration 10 --ros-args -r __ns:=/crane1

With ``--csv`` the record is a file with the header ``t,trolley,theta_1,...,theta_N``
(what ``plant_node`` publishes on ``joint_states``). Without it the node ``identify``
commands a test move of ``--move`` metres on ``goal``, records ``joint_states`` until
``--duration`` seconds after the shaper's ``status`` says the move is over, and analyses
that. The modes are
printed as a table (``--json``: one JSON object); ``--yaml FILE`` writes a params file
with a ``/**/shaper:`` section for ``--params-file``, holding the modes that are not
flagged uncertain, with the suggested tolerances as comments.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..config import ConfigError, parse_ros_args
from ..identify import COVERAGE, Identification, IdentifyError, identify, read_csv
from .tool import run_tool

NODE_NAME = 'identify'
#: Default test move of the live mode [m] and free response recorded after it [s].
DEFAULT_MOVE = 0.05
DEFAULT_DURATION = 10.0


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        # One line, like every other error of the tool (argparse would add the usage).
        raise IdentifyError(message)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog='identify', description='Identify the vibration modes (frequency, '
                'damping, share, uncertainty) from a recorded response, or live from '
                'joint_states after a test move.')
    p.add_argument('--csv', metavar='FILE', help='recorded response with the header '
                   't,trolley,theta_1,...,theta_N; - for stdin (default: live)')
    p.add_argument('--modes', type=int, default=None,
                   help='number of modes (default: chosen automatically)')
    p.add_argument('--window', type=float, nargs='+', metavar='T',
                   help='T0 [T1]: analysed part of the record [s] (default: from the end of '
                   'the move to the end)')
    p.add_argument('--max-frequency', type=float, default=None, metavar='W',
                   help='highest frequency of interest [rad/s] (default: from the spectrum)')
    p.add_argument('--json', action='store_true', help='print the result as one JSON object')
    p.add_argument('--yaml', metavar='FILE', help='write the shaper parameters')
    p.add_argument('--plot', metavar='FILE.png', help='draw record, fit and spectrum')
    p.add_argument('--move', type=float, default=DEFAULT_MOVE, metavar='D',
                   help='live: test move from where the trolley stands [m] '
                   '(default: %(default)s)')
    p.add_argument('--duration', type=float, default=DEFAULT_DURATION, metavar='T',
                   help='live: free response recorded after the move [s] '
                   '(default: %(default)s)')
    return p


def table(result: Identification) -> str:
    """Return the modes as a text table with the window, the fit and the tolerances."""
    lines = [f"{'mode':>4} {'omega [rad/s]':>14} {'+-':>9} {'zeta':>9} {'+-':>9} "
             f"{'share [%]':>10}"]
    for i, m in enumerate(result.modes, 1):
        flag = '  uncertain' if m.uncertain else ''
        lines.append(f'{i:>4} {m.omega:14.5f} {m.omega_sigma:9.2e} {m.zeta:9.5f} '
                     f'{m.zeta_sigma:9.2e} {100.0 * m.share:10.3f}{flag}')
    lines.append(f'window {result.window[0]:.3f} .. {result.window[1]:.3f} s, fitted at '
                 f'{result.sample_rate:.4g} Hz, residual {np.degrees(result.residual_rms):.2e} '
                 'deg RMS; +-: one standard uncertainty')
    lines.append(f'suggested frequency_tolerance {result.frequency_tolerance:.3g}, '
                 f'damping_tolerance {result.damping_tolerance:.3g} '
                 f'({COVERAGE:g} standard uncertainties of the confident modes)')
    return '\n'.join(lines)


def shaper_yaml(result: Identification, source: str) -> str:
    """Return a ROS params file with the confident modes in a ``/**/shaper:`` section.

    Uncertain modes and the suggested tolerances are comments: the tolerances switch the
    shaper to its band design, which only the ``pic`` and ``wic`` methods have.
    """
    confident = result.confident
    if not confident:
        raise IdentifyError('no mode was identified with confidence: nothing to write to '
                            'the YAML file')
    lines = [f'# Modes identified by identify from {source}, window '
             f'{result.window[0]:.3f} .. {result.window[1]:.3f} s.',
             f'# Suggested, {COVERAGE:g} standard uncertainties (band design of pic and wic):',
             f'#   frequency_tolerance: {result.frequency_tolerance:.3g}',
             f'#   damping_tolerance: {result.damping_tolerance:.3g}']
    for m in result.modes:
        if m.uncertain:
            lines.append(f'# Left out, uncertain: {m.omega:.6g} +- {m.omega_sigma:.2g} rad/s, '
                         f'zeta {m.zeta:.3g} +- {m.zeta_sigma:.2g}')
    # A ratio fitted slightly below zero (within its uncertainty) is zero for the shaper.
    frequencies = ', '.join(f'{m.omega:.7g}' for m in confident)
    ratios = ', '.join(f'{max(m.zeta, 0.0):.5g}' for m in confident)
    lines += ['/**/shaper:', '  ros__parameters:',
              f'    natural_frequencies: [{frequencies}]',
              f'    damping_ratios: [{ratios}]', '']
    return '\n'.join(lines)


def run(argv) -> int:
    """Run the tool on ``argv`` (without the program name); return the exit code."""
    # The tool has no parameters of its own; reading them checks the files and overrides,
    # which the live mode passes on to its node with the other ROS arguments.
    _, rest = parse_ros_args(argv, NODE_NAME)
    args = _parser().parse_args(rest)
    if args.window is not None and len(args.window) > 2:
        raise ConfigError('--window', f'expected T0 [T1], got {len(args.window)} values')
    if args.csv == '-':
        record, source = read_csv(sys.stdin), 'stdin'
    elif args.csv:
        record, source = read_csv(args.csv), args.csv
    else:
        from .identify_live import record_live
        record, source = record_live(argv, args.move, args.duration), 'a live test move'
    result = identify(record, modes=args.modes, window=args.window,
                      max_frequency=args.max_frequency)
    if args.yaml:
        text = shaper_yaml(result, source)
        with open(args.yaml, 'w', encoding='utf-8') as f:
            f.write(text)
    if args.plot:
        from ..plot import plot_identification
        plot_identification(args.plot, record, result)
    print(json.dumps(result.as_dict()) if args.json else table(result))
    return 0


def main(argv=None) -> int:
    """Entry point: one clear error line and exit code 2 for bad input (:mod:`.tool`)."""
    return run_tool('identify', run, argv, bad_input=(IdentifyError,))


if __name__ == '__main__':
    sys.exit(main())
