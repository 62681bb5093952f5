"""The planner protocol: what every method's planner offers the node, the tools and tests.

A planner turns a start state and a goal into a :class:`~shaped_cmd_ros.move.Move`, and a
move in progress plus a new goal into the move that continues it. Nothing downstream asks
which method made a move.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..move import REST_VELOCITY, Move


class Planner(Protocol):
    """Plans moves of one method with limits and modes fixed at construction.

    Attributes
    ----------
    method : str
        The registry name of the method, for reports.
    command_length : float
        Length of the accelerate (and decelerate) part of a long move [s].
    cruise_velocity : float
        Cruise velocity of moves long enough to reach it [m/s].

    """

    method: str

    @property
    def command_length(self) -> float:
        """Return the length of the accelerate part of a long move [s]."""

    @property
    def cruise_velocity(self) -> float:
        """Return the cruise velocity of moves long enough to reach it [m/s]."""

    def plan(self, position: float, goal: float, velocity: float = 0.0) -> Move:
        """Return the move from (position [m], velocity [m/s]) to rest at ``goal`` [m]."""

    def retarget(self, move: Move, t: float, goal: float) -> Move:
        """Return ``move`` replanned to ``goal`` [m] from time t [s] on (or later).

        The result equals ``move`` up to its switch time, so the stream stays continuous.
        """

    def stop(self, move: Move, t: float) -> Move:
        """Return ``move`` brought to rest as early as the method allows from t [s] on.

        Equal to ``move`` up to its switch time; any goal queued after the motion in
        progress is dropped. The velocity change to zero: ``change_velocity(move, t, 0)``.
        """

    def change_velocity(self, move: Move, t: float, velocity: float,
                        limits: tuple = ()) -> Move:
        """Return ``move`` continued from its switch time by a change to ``velocity`` [m/s].

        The operator assist (:func:`.assist.change_velocity`): equal to ``move`` up to
        :meth:`switch_time` of t, then one velocity change of the method, then a cruise
        that never ends, or with ``limits`` one that ends where the stop at the limit
        ahead must begin.
        """

    @property
    def min_speed(self) -> float:
        """Return the slowest cruise of the assist [m/s]: a slower request is a stop."""

    def switch_time(self, move: Move, t: float) -> float:
        """Return the first time >= t [s] at which a velocity change may start."""

    def velocity_change(self, velocity: float, acceleration: float, target: float) -> tuple:
        """Return the segments that take (velocity [m/s], acceleration) to ``target`` [m/s].

        They end at zero acceleration with the design modes at rest, within the limits.
        """


def next_rest(move: Move, t: float) -> float:
    """Return the first time >= t [s] at which ``move`` is at rest.

    At rest means a velocity within :data:`REST_VELOCITY` at a segment boundary (or in a
    segment of zero acceleration): the end of the rest-to-rest motion in progress, before
    anything queued after it; the move's end if it never rests before.
    """
    i = move.segment_at(t)
    if i >= len(move.segments):
        return max(t, move.duration)
    if move.segments[i].quiescent and abs(move.state[i, 1]) <= REST_VELOCITY:
        return max(t, 0.0)
    rests = np.flatnonzero(np.abs(move.state[i + 1:, 1]) <= REST_VELOCITY)
    return float(move.starts[i + 1 + rests[0]]) if rests.size else move.duration


def retarget_at_rest(planner, move: Move, t: float, goal: float) -> Move:
    """Return ``planner.stop(move, t)``, then the planner's move from that rest to ``goal``.

    The policy of the rest-to-rest baselines (TORB and impulse-shaped TORB): a goal during
    a move takes effect when the motion in progress has come to rest (a cruise of the
    operator assist is stopped first). A goal queued earlier (the motion after that
    rest) is replaced, never appended to: at most one goal waits, so a flood of goals
    builds no backlog.
    """
    kept = planner.stop(move, t)
    tail = planner.plan(kept.end_position, goal)
    return Move.of(move.position, move.velocity, kept.segments + tail.segments, goal)
