"""A move sampled at the sample rate as CSV: ``design --csv`` of one axis and of two."""

from __future__ import annotations

import sys

import numpy as np

from ..analysis import sample_times


def write_csv(stream, move, rate: float, header: str) -> None:
    """Write the move sampled at ``rate`` [Hz], from t = 0 to rest at the goal.

    One row per sample: t, then the positions, velocities and accelerations of the move's
    axes (a two-axis :class:`~shaped_cmd_ros.planners.xy.XYMove` samples (K, 2) arrays),
    in the order of ``header``.
    """
    t = sample_times(move.duration, rate)
    p, v, a = move.sample(t)
    stream.write(header + '\n')
    np.savetxt(stream, np.column_stack([t, p, v, a]), fmt='%.17g', delimiter=',')


def save_csv(target: str, move, rate: float, header: str) -> None:
    """Write the CSV of :func:`write_csv` to the file ``target``, or to stdout for ``-``."""
    if target == '-':
        write_csv(sys.stdout, move, rate, header)
        return
    with open(target, 'w', encoding='utf-8') as f:
        write_csv(f, move, rate, header)
