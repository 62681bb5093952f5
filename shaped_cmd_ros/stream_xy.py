"""The two-axis setpoint stream: rest-to-rest x-y moves on a monotonic clock, and a queue.

ROS-free, as :mod:`shaped_cmd_ros.stream` is for one axis, so that sampling, the queue and
the limit checks are tested with an injected clock; :mod:`shaped_cmd_ros.nodes.shaper_xy`
only translates its setpoints into messages. The time base and its stall policy are the
one-axis stream's (:class:`~shaped_cmd_ros.timebase.TimeBase`).

Goals during a move are queued, not retargeted: a straight-line move
(:class:`~shaped_cmd_ros.planners.xy.XYPlanner`) keeps the load on the line only because
both axes see one shaped path from rest to rest; a move retargeted mid-way to another
direction would leave the line (the old direction's path is still under way while the
new one starts). At the end of a move both axes' modes are at rest, so the next move
starts from there and is straight again. At most one goal waits: the latest replaces an
earlier one.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from .config import AXES
from .move import Move, PolySegment
from .planners.xy import XYMove
from .stream import RETARGET_ATTEMPTS, GoalRejected, check_limits
from .timebase import StreamState, TimeBase


@dataclass(frozen=True)
class XYSetpoint:
    """One sample of both axes: time since the move began [s], then (x, y) of each.

    ``position`` [m], ``velocity`` [m/s], ``acceleration`` [m/s^2].
    """

    time_from_start: float
    position: tuple[float, float]
    velocity: tuple[float, float]
    acceleration: tuple[float, float]


def rest_xy(position) -> XYMove:
    """Return the empty move that holds ``position`` (x, y) [m]."""
    return XYMove(Move.rest(float(position[0])), Move.rest(float(position[1])))


def end_point(move: XYMove) -> tuple[float, float]:
    """Return where ``move`` ends (x, y) [m]."""
    return move.x.end_position, move.y.end_position


def chain(first: XYMove, then: XYMove) -> XYMove:
    """Return ``first`` followed by ``then`` from the end of ``first``, as one move.

    An axis that ends before ``first`` does rests until then. Exact: the segments are
    the two moves' own, the end set to ``then``'s (:meth:`Move.of`).
    """
    end = first.duration
    axes = []
    for a, b in zip((first.x, first.y), (then.x, then.y), strict=True):
        wait = (PolySegment(end - a.duration),) if a.duration < end else ()
        axes.append(Move.of(a.position, 0.0, a.segments + wait + b.segments, b.end_position))
    return XYMove(*axes)


def check_limits_xy(move: XYMove, limits, goal) -> None:
    """Raise :class:`GoalRejected` if an axis of ``move`` is not finite or leaves its limits.

    ``limits`` is ((x_min, x_max), (y_min, y_max)), an axis's empty for none; each axis
    from its exact extrema (:func:`~shaped_cmd_ros.stream.check_limits`).
    """
    for axis, own, lim in zip(AXES, (move.x, move.y), limits, strict=True):
        try:
            check_limits(own, 0.0, tuple(lim), list(goal))
        except GoalRejected as exc:
            raise GoalRejected(f'{exc} (axis {axis})') from None


class XYStream(StreamState):
    """The current x-y move on a monotonic clock, sampled at the clock's present.

    One thread samples (the stream's) while one other thread starts or queues moves
    (the goals'). Every move is rest to rest; a goal during a move waits for its end
    (see the module docstring).

    Parameters
    ----------
    position : sequence of float
        Held position (x, y) at start [m].
    clock : callable
        Returns monotonic seconds (``time.monotonic`` by default).
    period : float
        Sample period [s].

    """

    def __init__(self, position, clock: Callable[[], float] = time.monotonic,
                 period: float = 0.002):
        self._clock = clock
        self._lock = threading.Lock()
        self._time = TimeBase(clock(), period)
        self._move = rest_xy(position)  # the move in progress, or the rest when idle
        self._moving = False
        self._planner = None
        # The queued move (from the end of the move in progress) and its planner.
        self._next = None
        self._next_planner = None
        self._motion = self._move  # what is streamed from t = 0: the move, then the queued
        #: The latest move started (a queued one once it starts), None before any.
        self.last_move: XYMove | None = None
        #: Moves started so far, a queued one's included when it starts.
        self.started = 0

    @property
    def queued(self) -> XYMove | None:
        """Return the move that waits for the end of the one in progress, or None."""
        return self._next

    def sample(self) -> tuple[XYSetpoint, bool]:
        """Return the setpoint for the present, and True if it ended the motion.

        The time as :meth:`.TimeBase.time` gives it (nanoseconds, stalls paused). When
        the move in progress ends and a move is queued, the queued move starts at that
        instant (its t = 0 is the end of the other): the motion passes through rest
        without a gap, and the sample is the queued move's.
        """
        with self._lock:
            now = self._clock()
            if not self._moving:
                self._time.rest()
                return _rest_setpoint(self._move), False
            t = self._time.time(now)
            while t >= self._move.duration and self._next is not None:
                self._time.advance(self._move.duration)
                t = self._time.time(now)
                self._move, self._planner = self._next, self._next_planner
                self._next = self._next_planner = None
                self._motion = self.last_move = self._move
                self.started += 1
            move = self._move
            if t >= move.duration:
                self._move = self._motion = rest_xy(end_point(move))
                self._moving = False
                self._planner = None
                return _rest_setpoint(self._move), True
        # Moves are immutable: sampling outside the lock keeps a goal from waiting on it.
        x, y = move.x.at(t), move.y.at(t)
        return XYSetpoint(t, (x[0], y[0]), (x[1], y[1]), (x[2], y[2])), False

    def current(self) -> tuple[XYMove, float, bool]:
        """Return the motion streamed, the clock time of its t = 0 [s], and whether it moves.

        The motion is the move in progress followed by the queued one, if any
        (:func:`chain`), as one move; read together, so that the start belongs to it.
        """
        with self._lock:
            return self._motion, self._time.start, self._moving

    def extent(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Return ((x_low, x_high), (y_low, y_high)) [m] of the motion from now on."""
        with self._lock:
            motion, moving, t = self._motion, self._moving, self._clock() - self._time.start
        if not moving:
            return tuple((p, p) for p in end_point(motion))
        return motion.x.extent(t), motion.y.extent(t)

    def go(self, goal, planner, limits=((), ())) -> XYMove | None:
        """Start a move to ``goal`` (x, y) [m], or queue it after the move in progress.

        Parameters
        ----------
        goal : sequence of float
            Finite target (x, y) [m].
        planner
            A two-axis planner (:func:`~shaped_cmd_ros.planners.xy.build`): plans from
            rest at the held position, or at the end of the move in progress.
        limits : tuple
            ((x_min, x_max), (y_min, y_max)) [m] that the new move must stay within, an
            axis's empty for none.

        Returns
        -------
        XYMove or None
            The move started or queued (see :attr:`queued`); None if the goal asked for
            no change: it is where the machine stands or will stand, which drops a
            queued goal.

        Raises
        ------
        GoalRejected
            The new move would leave ``limits``, or the move in progress kept ending
            while the new one was planned.
        DesignError, ValueError
            From the planner.

        """
        goal = (float(goal[0]), float(goal[1]))
        for _ in range(RETARGET_ATTEMPTS):
            with self._lock:
                move, moving = self._move, self._moving
            if goal == end_point(move):
                with self._lock:
                    if self._move is not move:
                        continue  # the move ended (or the queued one began) meanwhile
                    self._next = self._next_planner = None
                    self._motion = move
                return None
            new = planner.plan(end_point(move), goal)
            check_limits_xy(new, limits, goal)
            motion = chain(move, new) if moving else new
            with self._lock:
                if self._move is not move:
                    continue  # planned from the end of a move that has ended: again
                if moving:
                    self._next, self._next_planner = new, planner
                else:
                    self._time.restart(self._clock())
                    self._move, self._planner, self._moving = new, planner, True
                    self.last_move = new
                    self.started += 1
                self._motion = motion
                return new
        raise GoalRejected(f'queueing the move to {list(goal)} m kept missing the end of '
                           'the move in progress')

    def stop(self) -> XYMove | None:
        """Drop the queued move; return the move in progress (it ends at rest), or None."""
        with self._lock:
            self._next = self._next_planner = None
            self._motion = self._move
            return self._move if self._moving else None


def _rest_setpoint(move: XYMove) -> XYSetpoint:
    return XYSetpoint(0.0, end_point(move), (0.0, 0.0), (0.0, 0.0))
