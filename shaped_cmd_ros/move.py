"""Moves: piecewise acceleration commands with exact velocity and position.

Every method produces a :class:`Move`, a sequence of segments that each know the
closed-form integrals of their acceleration. The node, the ``design`` tool, the demo, the
analysis and the tests sample moves and never ask which method made them.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from .commands.shape import Shape

#: Points per basis term on which a shaped segment's velocity is scanned for sign changes
#: (:meth:`ShapedSegment.stationary`): between two of them the velocity can dip through
#: zero and back unseen only by at most max|a'| h^2 / 8 in velocity, so the position
#: extremum missed is below max|a'| h^3 / 8 (h = tau / (points * terms); 1e-12 m and less
#: for the shapes here).
STATIONARY_POINTS_PER_TERM = 32
#: Largest |velocity| [m/s] at a segment boundary that counts as rest: the closed-form
#: sums of a move meet zero to rounding (Move.of accepts 1e-9 at a goal).
REST_VELOCITY = 1e-9


class PlanningError(ValueError):
    """A planned move that does not end where it was planned to (a planner defect)."""


@dataclass(frozen=True)
class PolySegment:
    """Acceleration ``a(t) = sum_k coeffs[k] t^k`` for 0 <= t <= duration (low degree).

    Cruise and rest are ``coeffs = (0,)``, a TORB bang is ``(a,)``, a Ruckig phase of
    constant jerk j is ``(a0, j)``.
    """

    duration: float
    coeffs: tuple[float, ...] = (0.0,)

    def kinematics(self, t: np.ndarray):
        """Return (a, dv, dp) at local times t [s]: dv, dp integrated from t = 0."""
        c = np.asarray(self.coeffs, dtype=float)
        k = np.arange(c.size)
        a = np.polynomial.polynomial.polyval(t, c)
        dv = np.polynomial.polynomial.polyval(t, np.concatenate([[0.0], c / (k + 1)]))
        dp = np.polynomial.polynomial.polyval(
            t, np.concatenate([[0.0, 0.0], c / ((k + 1) * (k + 2))]))
        return a, dv, dp

    def split(self, t: float) -> tuple[PolySegment, PolySegment]:
        """Return the parts before and after local time t [s]."""
        c = np.polynomial.polynomial.Polynomial(self.coeffs)
        shifted = c(np.polynomial.polynomial.Polynomial([t, 1.0])).coef
        return (PolySegment(t, self.coeffs),
                PolySegment(self.duration - t, tuple(float(x) for x in shifted)))

    @property
    def quiescent(self) -> bool:
        """Return True for zero acceleration: design modes stay at rest, a move may switch."""
        return all(x == 0.0 for x in self.coeffs)

    @property
    def start_acceleration(self) -> float:
        """Return the acceleration at local time 0 [m/s^2], the right limit there."""
        return float(self.coeffs[0])

    def stationary(self, v0: float) -> np.ndarray:
        """Return the local times in (0, duration) [s] where the velocity ``v0 + dv`` is zero.

        The velocity is a polynomial of low degree: its real roots, exactly.
        """
        c = np.asarray(self.coeffs, dtype=float)
        v = np.concatenate([[v0], c / np.arange(1, c.size + 1)])
        v = np.trim_zeros(v, 'b')
        if v.size < 2:
            return np.zeros(0)
        roots = np.polynomial.polynomial.polyroots(v)
        real = roots.real[np.abs(roots.imag) <= 1e-12 * np.maximum(1.0, np.abs(roots.real))]
        return np.sort(real[(real > 0.0) & (real < self.duration)])


@dataclass(frozen=True)
class Cruise(PolySegment):
    """A cruise that follows a velocity change of the operator assist: the modes at rest.

    The same motion as ``PolySegment(duration)``; the type tells the planners whose moves
    also hold zero acceleration where the modes are not at rest (the pauses inside an
    impulse-shaped staircase) that a new velocity change may start anywhere in it.
    """


@dataclass(frozen=True)
class ShapedSegment:
    """``a(t) = (dv / tau) g(t / tau)``: a unit-integral shape scaled to change v by dv.

    The decelerate segment of a move is the accelerate one with the opposite dv (the
    inverted profile of the paper's Sec. 4.1.1).
    """

    shape: Shape
    duration: float
    dv: float

    def kinematics(self, t: np.ndarray):
        """Return (a, dv, dp) at local times t [s] from the shape's exact integrals."""
        s = np.clip(np.asarray(t, dtype=float) / self.duration, 0.0, 1.0)
        return (self.dv / self.duration * self.shape(s), self.dv * self.shape(s, -1),
                self.dv * self.duration * self.shape(s, -2))

    quiescent = False
    #: f(0) = 0 is one of the design conditions of every shape (met to 1e-11 of its
    #: scale): the segment starts at zero acceleration exactly.
    start_acceleration = 0.0

    def stationary(self, v0: float) -> np.ndarray:
        """Return the local times in (0, duration) [s] where ``v0 + dv G(t / tau)`` changes sign.

        Sign changes on a grid of :data:`STATIONARY_POINTS_PER_TERM` points per basis term,
        each refined by Brent's method to 1e-15 in s.
        """
        from scipy.optimize import brentq

        s = _scan_grid(self.shape.basis.size)
        v = v0 + self.dv * self.shape(s, -1)
        change = np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0.0)
        def velocity(x):
            return v0 + self.dv * float(self.shape(x, -1))
        roots = [brentq(velocity, s[i], s[i + 1], xtol=1e-15) for i in change]
        return np.array(roots) * self.duration


def _scan_grid(terms: int) -> np.ndarray:
    return np.linspace(0.0, 1.0, STATIONARY_POINTS_PER_TERM * terms + 1)


@dataclass(frozen=True)
class Move:
    """A move from (position, velocity) through its segments, with exact kinematics.

    A move that ends at rest holds its end position from then on; one that ends at a
    velocity (beyond :data:`REST_VELOCITY`: :attr:`cruising`) goes on cruising at it for
    ever, as :meth:`sample` and :meth:`at` extrapolate it: the open-ended cruise of the
    operator assist.

    Attributes
    ----------
    position, velocity : float
        Start state [m], [m/s].
    segments : tuple
        :class:`PolySegment` and :class:`ShapedSegment` in time order.
    starts : numpy.ndarray
        Start time of each segment and, last, the end of the move [s].
    state : numpy.ndarray
        (position, velocity) at each entry of ``starts``.
    poly : numpy.ndarray
        Acceleration coefficients of each polynomial segment, zero-padded (rows of other
        segments are zero): a staircase of thousands of steps samples in one pass.

    """

    position: float
    velocity: float
    segments: tuple
    starts: np.ndarray
    state: np.ndarray
    poly: np.ndarray

    @classmethod
    def of(cls, position: float, velocity: float, segments, goal: float | None = None) -> Move:
        """Assemble a move, integrating each segment's end state in closed form.

        With ``goal``, the move is meant to end at rest there: the end state is set to
        exactly (goal, 0) once the integrated one agrees to 1e-9 (rounding of the sum).

        Raises
        ------
        PlanningError
            With ``goal``, when the segments end elsewhere.

        """
        segments = tuple(seg for seg in segments if seg.duration > 0.0)
        degree = max([len(seg.coeffs) for seg in segments if isinstance(seg, PolySegment)],
                     default=1)
        poly = np.zeros((len(segments), degree))
        for i, seg in enumerate(segments):
            if isinstance(seg, PolySegment):
                poly[i, :len(seg.coeffs)] = seg.coeffs
        durations = np.array([seg.duration for seg in segments], dtype=float)
        # The change of v and p over each segment: the polynomial ones all at once (a
        # staircase has thousands), the others from their own closed form.
        k = np.arange(degree)
        rise = poly * durations[:, None] ** (k + 1) / (k + 1)
        dv = np.sum(rise, axis=1)
        dp = np.sum(rise * durations[:, None] / (k + 2), axis=1)
        for i, seg in enumerate(segments):
            if not isinstance(seg, PolySegment):
                _, dv_i, dp_i = seg.kinematics(np.array([seg.duration]))
                dv[i], dp[i] = dv_i[0], dp_i[0]
        # Sequential sums (cumsum adds in order): the states of a common prefix of
        # segments are the same in every move that has it.
        v = np.cumsum(np.concatenate([[velocity], dv]))
        p = np.cumsum(np.concatenate([[position], v[:-1] * durations + dp]))
        starts = np.cumsum(np.concatenate([[0.0], durations]))
        state = np.column_stack([p, v])
        if goal is not None:
            scale = max(1.0, abs(goal), abs(position))
            if abs(state[-1, 0] - goal) > 1e-9 * scale or abs(state[-1, 1]) > 1e-9:
                raise PlanningError(f'the plan ends at {state[-1, 0]!r} m, {state[-1, 1]!r} m/s, '
                                    f'not at rest at {goal!r} m')
            state[-1] = goal, 0.0
        return cls(float(position), float(velocity), segments, starts, state, poly)

    @classmethod
    def rest(cls, position: float) -> Move:
        """Return the empty move that holds ``position``."""
        return cls.of(position, 0.0, ())

    @property
    def duration(self) -> float:
        """Return the move time [s]."""
        return float(self.starts[-1])

    @property
    def end_position(self) -> float:
        """Return the final position [m]."""
        return float(self.state[-1, 0])

    @property
    def end_velocity(self) -> float:
        """Return the final velocity [m/s]."""
        return float(self.state[-1, 1])

    @property
    def cruising(self) -> bool:
        """Return True if the move ends in a cruise that never ends (not at rest)."""
        return abs(self.end_velocity) > REST_VELOCITY

    def sample(self, t):
        """Return (position, velocity, acceleration) at times t [s] from the move's start.

        Vectorised over t. Before 0 the start state holds, from the end on the end state
        with zero acceleration. At a segment boundary the value is the right limit (the
        next segment's): a move that starts with a step in acceleration has it at t = 0,
        as a sampled actuator must see it from the first sample on.
        """
        t = np.asarray(t, dtype=float)
        flat = t.ravel()
        p = np.empty_like(flat)
        v = np.empty_like(flat)
        a = np.zeros_like(flat)
        idx = np.searchsorted(self.starts, flat, side='right') - 1
        before = flat < 0.0
        after = (idx >= len(self.segments)) & ~before
        p[before], v[before] = self.position, self.velocity
        end_p, end_v = self.state[-1]
        dt_end = flat[after] - self.duration
        p[after], v[after] = end_p + end_v * dt_end, end_v
        inside = ~before & ~after
        seg_idx = idx[inside]
        tl = flat[inside] - self.starts[seg_idx]
        # Polynomial segments, all at once: a = sum c_k t^k and its exact integrals.
        c = self.poly[seg_idx]
        k = np.arange(c.shape[1])
        powers = tl[:, None] ** k
        ai = np.sum(c * powers, axis=1)
        dv = np.sum(c * powers * tl[:, None] / (k + 1), axis=1)
        dp = np.sum(c * powers * tl[:, None] ** 2 / ((k + 1) * (k + 2)), axis=1)
        for i, seg in enumerate(self.segments):
            if isinstance(seg, PolySegment):
                continue
            m = seg_idx == i
            if np.any(m):
                ai[m], dv[m], dp[m] = seg.kinematics(tl[m])
        # At a segment's start the state is its exact boundary state, not rounding of it.
        edge = tl == 0.0
        if np.any(edge):
            dv[edge] = dp[edge] = 0.0
            ai[edge] = [self.segments[i].start_acceleration for i in seg_idx[edge]]
        p0, v0 = self.state[seg_idx, 0], self.state[seg_idx, 1]
        p[inside], v[inside], a[inside] = p0 + v0 * tl + dp, v0 + dv, ai
        return p.reshape(t.shape), v.reshape(t.shape), a.reshape(t.shape)

    def at(self, t: float) -> tuple[float, float, float]:
        """Return (position, velocity, acceleration) at one time t [s], as :meth:`sample`.

        The streaming path: the same formulas without the array bookkeeping, for one
        sample per timer tick.
        """
        if t < 0.0:
            return self.position, self.velocity, 0.0
        i = bisect.bisect_right(self.starts, t) - 1
        p0, v0 = self.state[min(i, len(self.segments))]
        if i >= len(self.segments):
            return float(p0 + v0 * (t - self.duration)), float(v0), 0.0
        tl = t - float(self.starts[i])
        if tl == 0.0:
            return float(p0), float(v0), self.segments[i].start_acceleration
        a, dv, dp = self.segments[i].kinematics(tl)
        return float(p0 + v0 * tl + dp), float(v0 + dv), float(a)

    def segment_at(self, t: float) -> int:
        """Return the index of the segment active at t, or len(segments) once ended."""
        return int(min(max(np.searchsorted(self.starts, t, side='right') - 1, 0),
                       len(self.segments)))

    def until(self, t: float) -> tuple:
        """Return the segments up to time t [s], cutting the one active at t.

        Only a :class:`PolySegment` can be cut (exactly); past the end, a rest segment
        fills the time up to t, so that a continuation starts at t.
        """
        i = self.segment_at(t)
        if i >= len(self.segments):
            idle = t - self.duration
            return self.segments + ((PolySegment(idle),) if idle > 0.0 else ())
        local = t - self.starts[i]
        if local <= 0.0:
            return self.segments[:i]
        seg = self.segments[i]
        if not isinstance(seg, PolySegment):
            raise ValueError('a move can only be cut in a polynomial (cruise) segment')
        return self.segments[:i] + (seg.split(local)[0],)

    def next_switch(self, t: float) -> float:
        """Return the first time >= t [s] at which the design modes are at rest.

        That is t itself during a quiescent segment (cruise) or after the end, else the
        end of the active segment.
        """
        i = self.segment_at(t)
        if i >= len(self.segments) or self.segments[i].quiescent:
            return max(t, 0.0)
        return float(self.starts[i + 1])

    def extent(self, t0: float = 0.0) -> tuple[float, float]:
        """Return the lowest and highest position [m] of the move from t0 [s] on.

        Exact to rounding (a shaped segment's to the bound of
        :data:`STATIONARY_POINTS_PER_TERM`): the extrema lie at segment ends, at t0, or
        where the velocity changes sign inside a segment, which each segment finds from
        its own closed form. The cost depends on the number of segments, never on the
        distance or the duration. A :attr:`cruising` move is unbounded in the direction
        of its end velocity.
        """
        t0 = min(max(t0, 0.0), self.duration) if not self.cruising else max(t0, 0.0)
        first = self.segment_at(t0)
        times = [t0, max(t0, self.duration)]
        for i in range(first, len(self.segments)):
            times.extend(self.starts[i] + self.segments[i].stationary(self.state[i, 1]))
            times.append(self.starts[i + 1])
        t = np.array(times)
        p = self.sample(t[t >= t0])[0]
        low, high = float(p.min()), float(p.max())
        if self.cruising:
            return (low, math.inf) if self.end_velocity > 0.0 else (-math.inf, high)
        return low, high

    def state_at(self, t: float) -> tuple[float, float]:
        """Return (position, velocity) at t [s]."""
        p, v, _ = self.sample(np.array([t]))
        return float(p[0]), float(v[0])
