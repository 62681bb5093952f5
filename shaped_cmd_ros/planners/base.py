"""The planner protocol: what every method's planner offers the node, the tools and tests.

A planner turns a start state and a goal into a :class:`~shaped_cmd_ros.move.Move`, and a
move in progress plus a new goal into the move that continues it. Nothing downstream asks
which method made a move.
"""

from __future__ import annotations

from typing import Protocol

from ..move import Move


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


def retarget_at_rest(planner, move: Move, t: float, goal: float) -> Move:
    """Return ``move`` followed, once it has ended, by the planner's move to ``goal``.

    The policy of the rest-to-rest baselines (TORB and impulse-shaped TORB): a goal during
    a move takes effect when the move has come to rest.
    """
    kept = move.until(max(t, move.duration))
    tail = planner.plan(move.end_position, goal)
    return Move.of(move.position, move.velocity, kept + tail.segments, goal)
