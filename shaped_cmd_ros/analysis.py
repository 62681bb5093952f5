"""Figures of merit of moves and methods: summaries, sensitivity curves, comparisons.

Residual vibration here is the paper's Eq. 17 per mode after the *accelerate part* of a
move (rest to cruise), as a fraction of U / omega for the same velocity change U (the
normalisation that the README defines); where several modes count, the worst one does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modes import Modes
from .move import Move, PolySegment, ShapedSegment
from .residual import amplitudes, move_residual, quadrature_grid, residual


def sample_times(duration: float, rate: float) -> np.ndarray:
    """Return t_k = k / rate [s] from 0 until the first sample at or after ``duration``."""
    n = int(np.ceil(duration * rate))
    n += n / rate < duration  # rounding of the product must not leave the end unsampled
    return np.arange(n + 1) / rate


def cruise_of(move: Move) -> float:
    """Return the move's cruise speed [m/s]: the largest |v| where it switches segments.

    For a shaped move that is the velocity between its accelerate and decelerate
    segments: the planner's cruise velocity for a move long enough to reach it, |d| / tau
    for a short one. A shape's overshoot inside a segment does not count, the peak of a
    profile that only touches its top (TORB's triangle, a Ruckig phase boundary) does.
    """
    return float(np.max(np.abs(move.state[:, 1]))) if move.segments else 0.0


def summarize(planner, move, modes: Modes, rate: float) -> dict:
    """Return the design summary of a move sampled at ``rate`` [Hz].

    ``cruise_velocity`` is the move's own cruise speed (:func:`cruise_of`), which a short
    move lowers below the planner's, ``design_cruise_velocity``; ``peak_velocity`` is the
    largest sampled |v|. ``residual_percent`` is the worst design mode's residual after the
    whole move, in % of what an unshaped velocity step of the cruise speed leaves (the
    velocity change the move makes; sampled signal, actuator hold between samples): it
    includes the sampling error.
    """
    f = move_figures(move, modes, rate)
    return {
        'method': planner.method,
        'command_length': float(planner.command_length),
        'move_time': f['move_time'],
        'start': f['start'],
        'goal': f['goal'],
        'distance': f['distance'],
        'peak_acceleration': f['peak_acceleration'],
        'peak_velocity': f['peak_velocity'],
        'cruise_velocity': f['cruise_velocity'],
        'design_cruise_velocity': float(planner.cruise_velocity),
        'peak_jerk_sampled': f['peak_jerk_sampled'],
        'residual_percent': f['residual_percent'],
        'natural_frequencies': modes.omega.tolist(),
        'damping_ratios': modes.zeta.tolist(),
        'sample_rate': rate,
        'samples': f['samples'],
    }


def move_figures(move, modes: Modes, rate: float) -> dict:
    """Return the figures of one move (one axis) sampled at ``rate`` [Hz].

    ``start``, ``goal``, ``distance`` [m], ``move_time`` [s], the sampled peaks
    (``peak_acceleration``, ``peak_velocity``, ``peak_jerk_sampled``), ``cruise_velocity``
    (:func:`cruise_of`), ``residual_percent`` (see :func:`summarize`) and ``samples``.
    """
    t = sample_times(move.duration, rate)
    _, v, a = move.sample(t)
    jerk = np.abs(np.diff(a)) * rate
    cruise = cruise_of(move)
    res = (residual(a, 1.0 / rate, modes, velocity=cruise) if cruise > 0.0
           else np.zeros(len(modes)))
    return {
        'start': move.position,
        'goal': move.end_position,
        'distance': move.end_position - move.position,
        'move_time': move.duration,
        'peak_acceleration': float(np.max(np.abs(a))) if t.size else 0.0,
        'peak_velocity': float(np.max(np.abs(v))) if t.size else 0.0,
        'peak_jerk_sampled': float(np.max(jerk)) if jerk.size else 0.0,
        'cruise_velocity': cruise,
        'residual_percent': float(100.0 * np.max(res)),
        'samples': int(t.size),
    }


def accelerate_part(planner) -> Move:
    """Return the accelerate part of the planner's long moves: rest to cruise velocity.

    A move long enough to cruise is planned, and its segments up to the cruise are kept:
    the longest quiescent segment (a staircase may pause at zero acceleration on its way
    up, but only briefly next to a cruise many times longer).
    """
    span = planner.command_length * planner.cruise_velocity
    long_move = planner.plan(0.0, 10.0 * span + 1.0)
    quiet = [i for i, seg in enumerate(long_move.segments)
             if isinstance(seg, PolySegment) and seg.quiescent]
    cruise = max(quiet, key=lambda i: long_move.segments[i].duration)
    return Move.of(0.0, 0.0, long_move.segments[:cruise])


def peak_jerk(move: Move) -> float:
    """Return max |da/dt| [m/s^3]: infinite if the acceleration jumps between segments."""
    t = move.starts[1:-1]
    if t.size:
        left, right = move.sample(t - 1e-12 * max(move.duration, 1.0)), move.sample(t)
        if np.any(np.abs(right[2] - left[2]) > 1e-9):
            return float('inf')
    peak = 0.0
    for seg in move.segments:
        if isinstance(seg, ShapedSegment):
            peak = max(peak, abs(seg.dv) / seg.duration ** 2 * seg.shape.peak(1))
        elif len(seg.coeffs) > 1:
            c = np.polynomial.polynomial.polyder(seg.coeffs)
            ends = np.polynomial.polynomial.polyval(np.array([0.0, seg.duration]), c)
            peak = max(peak, float(np.max(np.abs(ends))))  # degree <= 2 here: ends bound it
    return peak


def sweep(part: Move, modes_at, values, weights_at=None) -> np.ndarray:
    """Return the residual after ``part`` for the modes of each parameter value.

    Parameters
    ----------
    part : Move
        An accelerate part (see :func:`accelerate_part`).
    modes_at : callable
        value -> Modes: the true modes when the parameter takes that value.
    values : array_like
        Parameter values.
    weights_at : callable, optional
        value -> per-mode input participation. Without it, the worst mode's residual over
        U / omega (this package's measure); with it, the paper's Eq. 17: the sum over the
        modes of the principal-coordinate amplitudes (participation times residual over
        omega), in units of U.

    Returns
    -------
    numpy.ndarray
        One value per parameter value. The part is sampled once on a quadrature grid fine
        enough for the fastest mode of the sweep.

    """
    values = np.atleast_1d(np.asarray(values, dtype=float))
    all_modes = [modes_at(v) for v in values]
    fastest = max(float(np.max(np.abs(m.poles))) for m in all_modes)
    t, w = quadrature_grid(part.duration, fastest, part.starts)
    wf = w * part.sample(t)[2]
    poles = np.concatenate([m.poles for m in all_modes])
    zeta = np.concatenate([m.zeta for m in all_modes])
    rho = amplitudes(t, wf, part.duration, poles, zeta, part.end_velocity)
    out, k = np.empty(values.size), 0
    for i, (v, m) in enumerate(zip(values, all_modes, strict=True)):
        r = rho[k:k + len(m)]
        k += len(m)
        out[i] = np.max(r) if weights_at is None else np.sum(np.abs(weights_at(v)) * r / m.omega)
    return out


@dataclass(frozen=True)
class Band:
    """The interval of a parameter ratio around 1 where the residual stays within a level."""

    low: float
    high: float

    @property
    def width(self) -> float:
        """Return high - low [-]."""
        return self.high - self.low


def band(curve, level: float = 0.05, span: tuple = (0.5, 2.0), points: int = 301) -> Band:
    """Return the connected interval around ratio 1 where ``curve(r) <= level``.

    ``curve`` maps an array of ratios to residuals. A grid of ``points`` over ``span``
    brackets each edge, then bisection refines it to 1e-5 in the ratio. An edge that
    reaches the end of ``span`` is reported there. A curve above the level at ratio 1
    has an empty band (low = high = 1).
    """
    if curve(np.array([1.0]))[0] > level:
        return Band(1.0, 1.0)

    def edge(outward):
        grid = np.linspace(1.0, outward, points // 2)
        values = curve(grid)
        above = np.nonzero(values > level)[0]
        if above.size == 0:
            return outward
        lo, hi = grid[above[0] - 1], grid[above[0]]
        while abs(hi - lo) > 1e-5:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if curve(np.array([mid]))[0] <= level else (lo, mid)
        return lo

    return Band(edge(span[0]), edge(span[1]))


def method_row(planner, move: Move, modes: Modes, rate: float, ratios) -> dict:
    """Return one method's figures for ``design --compare`` (see :func:`compare`)."""
    part = accelerate_part(planner)
    curve = sweep(part, modes.scaled, ratios)
    t = sample_times(move.duration, rate)
    b = band(lambda r: sweep(part, modes.scaled, r))
    return {
        'method': planner.method,
        'command_length': float(planner.command_length),
        'move_time': move.duration,
        'peak_acceleration': float(np.max(np.abs(move.sample(t)[2]))),
        'peak_jerk': peak_jerk(move),
        'residual_percent': 100.0 * float(np.max(move_residual(part, modes, part.end_velocity))),
        'band_low': b.low,
        'band_high': b.high,
        'curve': curve,
    }


def compare(planners: dict, moves: dict, modes: Modes, rate: float,
            ratios=None) -> list[dict]:
    """Return the figures of every method on the same move, with ``ratio_to_torb``.

    Parameters
    ----------
    planners : dict
        method name -> planner, or -> the error message of a design that failed.
    moves : dict
        method name -> the planner's move (the same start and goal for all).
    modes : Modes
        Design modes, scaled together for the sensitivity curve and the 5 % band.
    rate : float
        Sample rate [Hz] for the sampled peaks.
    ratios : array_like, optional
        Frequency ratios (true / design) of the curve, default 0.5 .. 1.5.

    """
    ratios = np.linspace(0.5, 1.5, 201) if ratios is None else np.asarray(ratios)
    rows = []
    for name, planner in planners.items():
        if isinstance(planner, str):
            rows.append({'method': name, 'error': planner})
            continue
        rows.append(method_row(planner, moves[name], modes, rate, ratios))
    return with_torb_ratio(rows)


def with_torb_ratio(rows: list[dict]) -> list[dict]:
    """Add ``ratio_to_torb`` (move time over TORB's, nan without it) to every row; return them.

    Rows with an ``error`` (a method that could not be designed) get none.
    """
    torb = next((r['move_time'] for r in rows if r['method'] == 'torb' and 'error' not in r),
                None)
    for r in rows:
        if 'error' not in r:
            r['ratio_to_torb'] = r['move_time'] / torb if torb else float('nan')
    return rows
