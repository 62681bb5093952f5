"""The time-optimal rigid-body move (TORB) and its impulse-shaped variants.

TORB is bang-coast-bang: full acceleration to the cruise velocity, cruise, full
deceleration. It is the fastest move within the limits and the unshaped reference of the
paper's figures. Convolved with an impulse shaper (ZV, ZVD, EI per mode, the paper's MMZV
and MMZVD), its acceleration becomes a staircase that still ends exactly at the goal: the
shaper's amplitudes are positive and sum to one, so the limits hold as well.
"""

from __future__ import annotations

import numpy as np

from ..move import PolySegment
from .impulse import Shaper

UNSHAPED = Shaper(np.array([1.0]), np.array([0.0]))


def bang_coast_bang(distance: float, max_velocity: float, max_acceleration: float):
    """Return (steps times [s], step sizes [m/s^2]) of the TORB acceleration.

    The cruise velocity is ``min(max_velocity, sqrt(|d| a))``; a short move has no cruise.
    """
    speed = min(max_velocity, np.sqrt(abs(distance) * max_acceleration))
    ramp = speed / max_acceleration
    cruise = abs(distance) / speed - ramp
    a = np.sign(distance) * max_acceleration
    times = np.array([0.0, ramp, ramp + cruise, 2.0 * ramp + cruise])
    return times, np.array([a, -a, -a, a])


def staircase(step_times, step_sizes, shaper: Shaper, scale: float) -> list[PolySegment]:
    """Return the piecewise-constant acceleration of the steps convolved with ``shaper``.

    Steps closer than 1e-12 of the move time merge, and levels within 1e-12 of ``scale``
    of zero are set to exactly zero, so that a cruise is recognised as quiescent.
    """
    times = (shaper.times[:, None] + step_times[None, :]).ravel()
    sizes = (shaper.amplitudes[:, None] * step_sizes[None, :]).ravel()
    order = np.argsort(times, kind='stable')
    times, sizes = times[order], sizes[order]
    keep = np.concatenate([[True], np.diff(times) > 1e-12 * max(times[-1], 1e-300)])
    groups = np.cumsum(keep) - 1
    merged = np.zeros(groups[-1] + 1)
    np.add.at(merged, groups, sizes)
    edges = times[keep]
    levels = np.cumsum(merged)[:-1]
    levels[np.abs(levels) < 1e-12 * scale] = 0.0
    return [PolySegment(float(d), (float(a),)) for d, a in zip(np.diff(edges), levels,
                                                                  strict=True)]
