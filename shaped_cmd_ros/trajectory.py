"""A move as trajectory points, and the quintic interpolation that executes them.

ros2_control's joint_trajectory_controller samples a ``trajectory_msgs/JointTrajectory``
on its own control clock: between two points that carry position, velocity and
acceleration it runs the quintic polynomial that matches all three at both ends. Such a
polynomial reproduces any polynomial of degree <= 5 exactly, so a segment of a move whose
position is one (cruise, rest, a TORB or staircase step, a Ruckig jerk phase: cubic at
most) needs only its two ends; a shaped segment (PIC, WIC) gets points at ``rate`` in
between. The message then grows with the shaped time, never with the cruise.

A step in acceleration (TORB, the impulse shapers' staircases, Ruckig without a jerk
limit) has no single value at its instant, and point times must increase: it becomes two
points, :data:`STEP` apart, with the values of either side.

:func:`quintic_sample` is that interpolation, for the plant's ``input: trajectory`` and for
the tests that measure how coarse a rate still reproduces the move.
"""

from __future__ import annotations

import numpy as np

from .move import Move, PolySegment

#: Time between the two points of a step in acceleration [s]: one nanosecond, the
#: resolution of ``time_from_start``.
STEP = 1e-9


def points(move: Move, rate: float) -> tuple[np.ndarray, ...]:
    """Return (t [s], p [m], v [m/s], a [m/s^2]) of the points that describe ``move``.

    Every segment boundary, the move's ends included, and within each non-polynomial
    segment the times k / ``rate`` from the move's start. Values are exact (the move's
    own), at a boundary the right limit, at the end the state at rest; where the
    acceleration steps, a point :data:`STEP` before the boundary carries the left limit.

    Parameters
    ----------
    move : Move
    rate : float
        Points per second inside shaped segments [Hz], > 0.

    """
    t = point_times(move, rate)
    p, v, a = move.sample(t)
    return t, p, v, a


def joint_points(moves, rate: float) -> tuple[np.ndarray, ...]:
    """Return (t [s], p, v, a) of the points that describe several joints' moves at once.

    The points of one trajectory message are shared by its joints: t is the union of
    every move's :func:`point_times`, and each move is sampled exactly there (a move
    that ended holds its end at rest). Each joint's own points are among them, and a
    point added inside a polynomial piece is that polynomial's exact value, so the
    quintic interpolation reproduces each joint as :func:`points` alone would.

    Parameters
    ----------
    moves : sequence of Move
        One per joint, on one time base (t = 0 is the start of each).
    rate : float
        Points per second inside shaped segments [Hz], > 0.

    Returns
    -------
    tuple of numpy.ndarray
        t (K,), then position [m], velocity [m/s], acceleration [m/s^2], each (K, J):
        one column per joint, in the order of ``moves``.

    """
    t = np.unique(np.concatenate([point_times(move, rate) for move in moves]))
    samples = [move.sample(t) for move in moves]
    return (t,) + tuple(np.stack(x, axis=-1) for x in zip(*samples, strict=True))


def point_times(move: Move, rate: float) -> np.ndarray:
    """Return the sorted times [s] of :func:`points` of ``move`` at ``rate`` [Hz], > 0."""
    if not rate > 0.0:
        raise ValueError(f'rate: must be > 0 Hz, got {rate!r}')
    times = [move.starts]
    for i, seg in enumerate(move.segments):
        if not isinstance(seg, PolySegment):
            k0 = int(np.floor(move.starts[i] * rate)) + 1
            k1 = int(np.ceil(move.starts[i + 1] * rate))
            times.append(np.arange(k0, k1) / rate)
    left = [move.starts[i + 1] - STEP for i, seg in enumerate(move.segments)
            if _end_acceleration(seg) != _next_acceleration(move, i)]
    return np.unique(np.concatenate(times + [np.array(left)]))


def _end_acceleration(seg) -> float:
    return float(seg.kinematics(np.array([seg.duration]))[0][0])


def _next_acceleration(move: Move, i: int) -> float:
    """Return the acceleration right after segment i: the next one's start, or 0 at rest."""
    return move.segments[i + 1].start_acceleration if i + 1 < len(move.segments) else 0.0


def quintic_sample(t_points, p, v, a, t) -> tuple[np.ndarray, ...]:
    """Return (p, v, a) at times t of the quintic spline through the points.

    Between two points the quintic that matches position, velocity and acceleration at
    both (Hermite data); before the first point its state, after the last one its state
    extrapolated at constant velocity (the controller holds the final point).

    Parameters
    ----------
    t_points : array_like
        (K,) strictly increasing point times [s].
    p, v, a : array_like
        (K,) position [m], velocity [m/s], acceleration [m/s^2] at the points.
    t : array_like
        Query times [s].

    """
    tp, p, v, a = (np.asarray(x, dtype=float) for x in (t_points, p, v, a))
    t = np.asarray(t, dtype=float)
    if tp.size == 1:
        return (np.full_like(t, p[0]), np.full_like(t, v[0]), np.full_like(t, a[0]))
    i = np.clip(np.searchsorted(tp, t, side='right') - 1, 0, tp.size - 2)
    h = tp[i + 1] - tp[i]
    s = np.clip((t - tp[i]) / h, 0.0, 1.0)
    # Hermite data in the unit interval: derivatives scaled by h, h^2.
    p0, p1 = p[i], p[i + 1]
    v0, v1 = v[i] * h, v[i + 1] * h
    a0, a1 = a[i] * h * h, a[i + 1] * h * h
    # Coefficients of x(s) = sum c_k s^k matching x, x', x'' at s = 0 and 1.
    c3 = 10.0 * (p1 - p0) - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15.0 * (p1 - p0) + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1
    c5 = 6.0 * (p1 - p0) - 3.0 * (v0 + v1) - 0.5 * (a0 - a1)
    pos = p0 + s * (v0 + s * (0.5 * a0 + s * (c3 + s * (c4 + s * c5))))
    vel = (v0 + s * (a0 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))) / h
    acc = (a0 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))) / (h * h)
    before, after = t < tp[0], t > tp[-1]
    pos[before], vel[before], acc[before] = p[0], v[0], a[0]
    late = t[after] - tp[-1]
    pos[after], vel[after], acc[after] = p[-1] + v[-1] * late, v[-1], 0.0
    return pos, vel, acc
