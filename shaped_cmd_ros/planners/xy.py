"""Two-axis (x, y) moves of a gantry trolley: a straight line, in step, or per axis.

Three cases, by the method and the axes' designs:

* The same modes (and options) on both axes: one shape and command length for both. The
  move is a single shaped move of the path coordinate s along the straight line from
  start to goal, and each axis is that move scaled by its direction cosine u_i
  (``x_i(t) = start_i + u_i s(t)``): the trolley, and to first order the load (the planar
  modes of each axis see the same shaped input, scaled), keeps to the line, and every
  segment leaves both axes' modes at rest. The path's velocity change U is the largest
  that keeps each axis within its own limits: ``|u_i| U max|G| <= max_velocity_i`` and
  ``|u_i| U max|g| / tau <= max_acceleration_i``.
* Different modes: each axis its own design, both finishing together. The slower axis
  (the longer move) is planned as alone; the faster one's cruise velocity is lowered to
  ``|d| / (T - tau)`` so that its move (two shaped segments of tau around the cruise)
  lasts exactly T. The path is then no straight line.
* Any other method (``torb``, the impulse shapers, ``ruckig``): each axis is planned on
  its own, as the one-axis shaper would, both starting together and each ending at its
  own time (:class:`PerAxisPlanner`): the baseline of a controller that shapes each axis
  independently. The path bends wherever one axis is still accelerating while the other
  cruises or has stopped.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..move import Move, PolySegment, ShapedSegment
from .registry import REGISTRY, make_planner
from .shaped import ShapedPlanner


@dataclass(frozen=True)
class AxisLimits:
    """Limits of one axis: max_velocity [m/s], max_acceleration [m/s^2], both > 0."""

    max_velocity: float
    max_acceleration: float


@dataclass(frozen=True)
class XYMove:
    """A move of both axes on one time base, both starting at t = 0.

    ``x`` and ``y`` end together (straight and in-step moves), or each at its own time
    (:class:`PerAxisPlanner`, the queued legs of a stream), the one that ended at rest.
    """

    x: Move
    y: Move

    @property
    def duration(self) -> float:
        """Return the move time [s]: both axes end together."""
        return max(self.x.duration, self.y.duration)

    def sample(self, t):
        """Return (position, velocity, acceleration) at times t [s], each (..., 2): x, y."""
        x, y = self.x.sample(t), self.y.sample(t)
        return tuple(np.stack([a, b], axis=-1) for a, b in zip(x, y, strict=True))


class _TwoAxes:
    """What the two-axis planners report of their axes' planners ``x`` and ``y``."""

    @property
    def method(self) -> str:
        """Return the registry name of the method (the same on both axes)."""
        return self.x.method

    @property
    def command_length(self) -> float:
        """Return the longer of the axes' command lengths [s]."""
        return max(self.x.command_length, self.y.command_length)


@dataclass(frozen=True)
class XYPlanner(_TwoAxes):
    """Plans two-axis moves from the two axes' PIC/WIC designs and limits.

    Attributes
    ----------
    x, y : ShapedPlanner
        The designs of the axes; the same object for both when their modes are the same
        (:func:`build`), which makes the moves straight lines.
    limits : tuple of AxisLimits
        (x, y) limits.

    """

    x: ShapedPlanner
    y: ShapedPlanner
    limits: tuple

    @property
    def straight(self) -> bool:
        """Return True when both axes share one design: the moves are straight lines."""
        return self.x is self.y

    def plan(self, start, goal) -> XYMove:
        """Return the move from rest at ``start`` (x, y) [m] to rest at ``goal`` (x, y) [m].

        Raises
        ------
        ValueError
            A start or goal that is not two finite numbers.

        """
        start, goal = _point(start, 'start'), _point(goal, 'goal')
        if self.straight:
            return self._straight(start, goal)
        return self._in_step(start, goal)

    def _straight(self, start, goal) -> XYMove:
        d = goal - start
        distance = math.hypot(*d)
        if distance == 0.0:
            return XYMove(Move.rest(start[0]), Move.rest(start[1]))
        u = d / distance
        shape = self.x.shape
        g_peak, overshoot = shape.peak(), max(1.0, shape.peak(-1))
        speed = min(min(lim.max_velocity / overshoot,
                        lim.max_acceleration * self.x.tau / g_peak) / abs(ui)
                    for lim, ui in zip(self.limits, u, strict=True) if ui != 0.0)
        path = dataclasses.replace(self.x, velocity=speed).plan(0.0, distance)
        return XYMove(*(scaled(path, ui, s, g) for ui, s, g in zip(u, start, goal,
                                                                    strict=True)))

    def _in_step(self, start, goal) -> XYMove:
        planners = (self.x, self.y)
        alone = [pl.plan(s, g) for pl, s, g in zip(planners, start, goal, strict=True)]
        end = max(m.duration for m in alone)
        moves = []
        for pl, move, s, g in zip(planners, alone, start, goal, strict=True):
            if 0.0 < move.duration < end:
                # Two segments of tau around a cruise at V cover V tau plus V times the
                # cruise: V = |d| / (T - tau) lasts T. T >= this axis's own time >= 2 tau,
                # so V <= |d| / tau and the move does cruise (for T - 2 tau).
                move = dataclasses.replace(pl, velocity=abs(g - s) / (end - pl.tau)).plan(s, g)
            moves.append(move)
        return XYMove(*moves)


@dataclass(frozen=True)
class PerAxisPlanner(_TwoAxes):
    """Plans each axis on its own with its one-axis planner: the per-axis baseline.

    Both axes start together; each ends at its own time, the shorter one then at rest.
    """

    x: object
    y: object
    straight = False

    def plan(self, start, goal) -> XYMove:
        """Return each axis's own move from rest at ``start`` to rest at ``goal`` (x, y) [m].

        Raises
        ------
        ValueError
            A start or goal that is not two finite numbers.

        """
        start, goal = _point(start, 'start'), _point(goal, 'goal')
        return XYMove(self.x.plan(start[0], goal[0]), self.y.plan(start[1], goal[1]))


def scaled(path: Move, factor: float, start: float, goal: float) -> Move:
    """Return ``start + factor * s(t)`` for a path move s from rest at 0, ending at ``goal``.

    Every segment's acceleration scaled by ``factor``; the end is set exactly to
    ``goal`` (it agrees to rounding).
    """
    segments = [ShapedSegment(seg.shape, seg.duration, factor * seg.dv)
                if isinstance(seg, ShapedSegment) else
                PolySegment(seg.duration, tuple(factor * c for c in seg.coeffs))
                for seg in path.segments]
    return Move.of(start, 0.0, segments, goal)


def _point(value, name: str) -> np.ndarray:
    point = np.asarray(value, dtype=float)
    if point.shape != (2,) or not np.all(np.isfinite(point)):
        raise ValueError(f'{name}: expected two finite numbers (x, y) [m], got {value!r}')
    return point


def same_design(cfg_x, cfg_y) -> bool:
    """Return True if the two axes' configurations ask for the same design.

    The same method, modes and the method's own options (the registry's), and the same
    longest command length: the limits may differ (the path's speed keeps both).
    """
    mx, my = cfg_x.modes, cfg_y.modes
    return (np.array_equal(mx.omega, my.omega) and np.array_equal(mx.zeta, my.zeta)
            and all(getattr(cfg_x, n) == getattr(cfg_y, n) for n in (
                'method', 'max_command_length', *sorted(REGISTRY[cfg_x.method].options))))


def build(cfg_x, cfg_y) -> XYPlanner | PerAxisPlanner:
    """Return the two-axis planner of two one-axis configurations (x, then y).

    A shaped method (a :class:`ShapedPlanner`: PIC, WIC, any family of the registry):
    when the axes ask for the same design (:func:`same_design`), the x axis's design
    serves both (its shape and command length; the y axis's limits may differ):
    straight-line moves; else moves in step. Any other method: a
    :class:`PerAxisPlanner`.

    Raises
    ------
    ValueError
        Axes with different methods.
    DesignError
        A design that cannot be met.

    """
    if cfg_x.method != cfg_y.method:
        raise ValueError(f'the axes have different methods: {cfg_x.method!r} and '
                         f'{cfg_y.method!r}')
    x = make_planner(cfg_x)
    if not isinstance(x, ShapedPlanner):
        return PerAxisPlanner(x, make_planner(cfg_y))
    limits = tuple(AxisLimits(c.max_velocity, c.max_acceleration) for c in (cfg_x, cfg_y))
    return XYPlanner(x, x if same_design(cfg_x, cfg_y) else make_planner(cfg_y), limits)


def from_config(cfg) -> XYPlanner | PerAxisPlanner:
    """Return :func:`build` of an :class:`~shaped_cmd_ros.config.XYShaperConfig`'s axes.

    A module-level function of one argument, for the design process
    (:class:`~shaped_cmd_ros.worker.DesignWorker`).
    """
    return build(cfg.x, cfg.y)
