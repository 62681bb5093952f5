"""The setpoint stream: the current move on a monotonic clock, sampled at the present.

ROS-free, so that the sample-at-time logic, goals, retargeting and the limit checks are
tested with an injected clock; :mod:`shaped_cmd_ros.nodes.shaper` only translates its
setpoints into messages.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .move import Move, PolySegment
from .timebase import StreamState, TimeBase

#: Slack on ``position_limits`` for rounding in the closed-form integrals [m].
LIMIT_TOLERANCE = 1e-9
#: Replanning attempts for one goal before it is refused (each doubles the lead time).
RETARGET_ATTEMPTS = 6
#: Period of the node's check of ``velocity_timeout`` (:meth:`Stream.expire`) [s]: the
#: stop is decided at most this late.
VELOCITY_CHECK_PERIOD = 0.05
#: The stream's guess of a retarget's computing time [s] until it has measured one (a PIC
#: of several modes on a slow machine): the first change of a motion in progress switches
#: twice this after it is asked for, later ones twice the measured time.
FIRST_RETARGET_COST = 0.05


class GoalRejected(ValueError):
    """A goal that the node refuses; ``str()`` is the reason."""


@dataclass(frozen=True)
class Setpoint:
    """One sample of the stream: time since the move began [s], p [m], v [m/s], a [m/s^2]."""

    time_from_start: float
    position: float
    velocity: float
    acceleration: float


class Stream(StreamState):
    """The current move on a monotonic clock, sampled at the clock's present.

    One thread samples (the stream's) while one other thread starts or retargets moves
    (the goals'). Free of ROS, so that the sample-at-time logic can be tested with an
    injected clock.

    Parameters
    ----------
    position : float
        Held position at start [m].
    clock : callable
        Returns monotonic seconds (``time.monotonic`` by default).
    period : float
        Sample period [s]: the least lead time of a retarget.

    """

    def __init__(self, position: float, clock: Callable[[], float] = time.monotonic,
                 period: float = 0.002):
        self._clock = clock
        self._period = period
        self._lock = threading.Lock()
        self._move = Move.rest(position)
        self._moving = False
        self._time = TimeBase(clock(), period)
        self._planner = None
        # time_from_start of the latest sample of the current move: a retarget may only
        # switch after it.
        self._last_t = -math.inf
        # Duration of the latest retarget computation on the clock [s].
        self._retarget_cost = FIRST_RETARGET_COST
        self.last_move: Move | None = None
        # Operator assist: (velocity, limits) of the latest accepted request and its
        # clock time, while the motion is the assist's; None otherwise.
        self._request = None
        self._request_time = -math.inf

    @property
    def _start(self) -> float:
        """Return the clock time [s] of the current move's t = 0."""
        return self._time.start

    def sample(self) -> tuple[Setpoint, bool]:
        """Return the setpoint for the present, and True if it ended the move.

        The time is rounded to whole nanoseconds, and a stall of the stream pauses the
        move instead of letting it jump (:meth:`.TimeBase.time`); :attr:`stalls` and
        :attr:`stalled_time` count them.
        """
        with self._lock:
            move = self._move
            now = self._clock()
            if not self._moving:
                self._time.rest()
                return Setpoint(0.0, move.end_position, 0.0, 0.0), False
            t = self._time.time(now)
            if t >= move.duration and not move.cruising:
                self._move = Move.rest(move.end_position)
                self._moving = False
                self._planner = None
                self._request = None
                return Setpoint(0.0, move.end_position, 0.0, 0.0), True
            self._last_t = t
        # Moves are immutable: sampling outside the lock keeps a goal from waiting on it.
        return Setpoint(t, *move.at(t)), False

    def current(self) -> tuple[Move, float, bool]:
        """Return the current move, the clock time of its t = 0 [s], and whether it moves.

        Read together, so that the start belongs to the move (a stall shifts it).
        """
        with self._lock:
            return self._move, self._start, self._moving

    def extent(self) -> tuple[float, float]:
        """Return the lowest and highest position [m] of the motion from now on."""
        with self._lock:
            move, moving, t = self._move, self._moving, self._clock() - self._start
        if not moving:
            return move.end_position, move.end_position
        return move.extent(t)

    def go(self, goal: float, planner, limits: tuple = ()) -> Move | None:
        """Start a move to ``goal`` [m], or retarget the one in progress.

        Parameters
        ----------
        goal : float
            Finite target position [m].
        planner
            Plans a move from rest (an idle stream); a move in progress is retargeted by
            its own planner.
        limits : tuple
            ``(min, max)`` [m] that the new motion must stay within, or empty.

        Returns
        -------
        Move or None
            The move now streamed, or None if the goal asked for no change.

        Raises
        ------
        GoalRejected
            The new motion would leave ``limits``, or replanning kept falling behind.
        DesignError, ValueError
            From the planner.

        """
        def compute(move, moving, own, t):
            if goal == move.end_position:
                return None
            return own.retarget(move, t, goal) if moving else planner.plan(move.end_position, goal)

        return self._install(compute, planner, limits, f'replanning to {goal!r} m')

    def velocity(self, velocity: float, planner, limits: tuple = ()) -> Move | None:
        """Operator assist: change the cruise velocity to ``velocity`` [m/s].

        The move in progress (a goal's or the assist's) is continued by its own planner's
        ``change_velocity`` (from the first instant its modes are at rest, then one
        velocity change and a cruise: see :mod:`.planners.assist`); when idle,
        ``planner`` starts from rest. The velocity is clamped to +-cruise_velocity, a
        request of zero is a stop, and with ``limits`` the motion stops at the limit
        ahead by itself. A request equal to the latest accepted one (same velocity and
        limits) during its motion changes nothing: it only counts for :meth:`expire`.

        Returns
        -------
        Move or None
            The move now streamed, or None if the request asked for no change.

        Raises
        ------
        GoalRejected
            The new motion would leave ``limits`` (a planner defect), or replanning
            kept falling behind.
        ValueError
            A velocity that is not finite, or from the planner.

        """
        request = (velocity, tuple(limits))
        with self._lock:
            if self._moving and self._request == request:
                self._request_time = self._clock()
                return None

        def compute(move, moving, own, t):
            if moving:
                return own.change_velocity(move, t, velocity, limits)
            new = planner.change_velocity(move, 0.0, velocity, limits)
            return new if new.duration > 0.0 else None

        return self._install(compute, planner, limits,
                             f'changing the velocity to {velocity!r} m/s',
                             request if velocity != 0.0 else None)

    def expire(self, timeout: float) -> Move | None:
        """Stop the assist's motion if no request came for ``timeout`` [s] (0: never).

        Returns
        -------
        Move or None
            The stop now streamed, or None.

        """
        with self._lock:
            due = (timeout > 0.0 and self._request is not None
                   and self._clock() - self._request_time >= timeout)
        return self.stop() if due else None

    def stop(self) -> Move | None:
        """Bring the move in progress to rest as early as its planner allows.

        ``planner.stop`` from the first instant a switch can be installed (the modes at
        rest, for the shaped methods). Queued goals are dropped. A stop is never refused
        for ``position_limits``: it ends inside the motion already accepted.

        Returns
        -------
        Move or None
            The move now streamed, or None when idle.

        """
        def compute(move, moving, own, t):
            return own.stop(move, t) if moving else None

        return self._install(compute, None, (), 'stopping')

    def _install(self, compute, planner, limits: tuple, what: str,
                 request=None) -> Move | None:
        """Install ``compute(move, moving, own planner, t)`` as the move streamed.

        t is the earliest switch time on the move's own time (now plus a lead); the new
        move is installed only if no sample past t has gone out, else computed again
        further ahead, at most :data:`RETARGET_ATTEMPTS` times. ``request`` is the
        assist's request that the move serves, None for anything else (a goal, a stop).
        """
        lead = max(2.0 * self._period, 2.0 * self._retarget_cost)
        for _ in range(RETARGET_ATTEMPTS):
            with self._lock:
                move, start, moving, own = self._move, self._start, self._moving, self._planner
                now = self._clock()
            t = now - start + lead if moving else 0.0
            new = compute(move, moving, own, t)
            if new is None:
                return None
            if moving:
                self._retarget_cost = self._clock() - now
            check_limits(new, t, limits, new.end_position)
            with self._lock:
                if self._move is not move:
                    continue  # the move ended (or changed) meanwhile: plan again from now
                if moving and self._last_t > t:
                    # A sample went out past the requested switch: ask again, further ahead.
                    lead = max(2.0 * lead, 2.0 * self._retarget_cost)
                    continue
                if not moving:
                    self._time.restart(self._clock())
                    self._planner = planner
                    self._last_t = -math.inf
                self._move = new
                self._moving = True
                self.last_move = new
                self._request, self._request_time = request, now
                return new
        raise GoalRejected(f'{what} kept falling behind the stream')


def switch_time(old: Move, new: Move) -> float:
    """Return the time [s] on the move's clock at which ``new`` leaves ``old``.

    A retarget or stop keeps the old move's segments up to its switch, the last one cut
    there (:meth:`Move.until`): the switch is the end of the part they share, the cut
    piece included; the end of ``old`` if ``new`` only adds to it.
    """
    i, common = 0, min(len(old.segments), len(new.segments))
    while i < common and new.segments[i] is old.segments[i]:
        i += 1
    if i < common:
        a, b = old.segments[i], new.segments[i]
        if isinstance(a, PolySegment) and isinstance(b, PolySegment) and \
                a.coeffs == b.coeffs and b.duration < a.duration:
            i += 1  # the cut piece of old's segment i
    return float(new.starts[i])


def check_limits(move: Move, t0: float, limits: tuple, goal: float) -> None:
    """Raise :class:`GoalRejected` if the move is not finite or leaves ``limits`` after t0.

    From the move's exact extrema (:meth:`Move.extent`), so the cost of the check does
    not grow with the distance.
    """
    if not np.all(np.isfinite(move.state)):
        raise GoalRejected(f'the move to {goal!r} m is not finite (design failure)')
    if not limits:
        return
    # A shape whose velocity overshoots reverses briefly before the goal: check the path,
    # not only the goal.
    low, high = move.extent(t0)
    if low < limits[0] - LIMIT_TOLERANCE or high > limits[1] + LIMIT_TOLERANCE:
        raise GoalRejected(f'the move to {goal!r} m would pass [{low!r}, {high!r}] m, '
                           f'outside position_limits {list(limits)}')
