"""TORB moves, optionally convolved with an impulse shaper: the rest-to-rest baselines."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..commands import impulse
from ..commands.impulse import Shaper
from ..commands.torb import UNSHAPED, bang_coast_bang, staircase
from ..move import REST_VELOCITY, Cruise, Move
from . import assist
from .base import next_rest, retarget_at_rest


@dataclass(frozen=True)
class TorbPlanner(assist.VelocityChanges):
    """Rest-to-rest TORB moves, optionally convolved with an impulse shaper.

    Attributes
    ----------
    method : str
        ``torb``, ``zv``, ``zvd`` or ``ei``.
    max_velocity, max_acceleration : float
        Limits [m/s], [m/s^2].
    shaper : Shaper
        The (multi-mode) impulse shaper, or :data:`UNSHAPED`.

    """

    method: str
    max_velocity: float
    max_acceleration: float
    shaper: Shaper = UNSHAPED

    @property
    def command_length(self) -> float:
        """Return the accelerate part of a long move [s]: ramp plus shaper duration."""
        return self.max_velocity / self.max_acceleration + self.shaper.duration

    @property
    def cruise_velocity(self) -> float:
        """Return the cruise velocity of moves long enough to reach it [m/s]."""
        return self.max_velocity

    @property
    def min_speed(self) -> float:
        """Return the assist's slowest cruise [m/s]: 10 REST_VELOCITY over min A_i.

        A rest is told by a velocity within REST_VELOCITY at a staircase step; a change
        from rest to v passes steps at A_i v and more (A_i the shaper's amplitudes), so
        a slower v could pass for a rest mid-way. 1e-5 m/s for the rig's ZVD.
        """
        return 10.0 * REST_VELOCITY / float(np.min(self.shaper.amplitudes))

    def plan(self, position: float, goal: float, velocity: float = 0.0) -> Move:
        """Return the move from rest at ``position`` to rest at ``goal``."""
        if velocity != 0.0:
            raise ValueError(f'{self.method} plans from rest only')
        distance = goal - position
        if distance == 0.0:
            return Move.rest(position)
        times, sizes = bang_coast_bang(distance, self.max_velocity, self.max_acceleration)
        return Move.of(position, 0.0,
                       staircase(times, sizes, self.shaper, self.max_acceleration), goal)

    def retarget(self, move: Move, t: float, goal: float) -> Move:
        """Queue ``goal`` until the move has ended (see :func:`.base.retarget_at_rest`)."""
        return retarget_at_rest(self, move, t, goal)

    def switch_time(self, move: Move, t: float) -> float:
        """Return the first time >= t [s] at which the modes are at rest.

        In a :class:`~shaped_cmd_ros.move.Cruise` or past the end (at rest, or in the
        cruise that never ends) that is t. Before a velocity change of the assist has
        ended, its end: the start of the next cruise, or the end of a move that cruises
        on. Else, in a rest-to-rest motion, its next rest (:func:`.base.next_rest`). Not
        the next zero acceleration: a staircase pauses at zero while delayed copies of
        its ramps are still to come, the modes not at rest. Nor a rest within a change:
        from rest its first steps are slow enough to pass for one with a small request.
        So a stop lets the rest-to-rest motion in progress end (a queued goal dropped),
        and a cruise of the assist gets the shaped stop of :meth:`velocity_change`.
        """
        i = move.segment_at(t)
        segments = move.segments
        if i >= len(segments) or isinstance(segments[i], Cruise):
            return max(t, 0.0)
        cruise = next((float(move.starts[k]) for k in range(i + 1, len(segments))
                       if isinstance(segments[k], Cruise)), math.inf)
        if cruise < math.inf or move.cruising:
            return min(cruise, move.duration)
        return next_rest(move, t)

    def velocity_change(self, velocity: float, acceleration: float, target: float) -> tuple:
        """Return the staircase from ``velocity`` to ``target`` [m/s] (at rest: a = 0).

        A ramp at max_acceleration of the velocity change, convolved with the shaper (as
        TORB's ramps are): |a| <= max_acceleration for any change, and the modes at rest
        at its end. A reversal goes through rest, a stop then a start, so that the
        velocity is zero only where the modes rest (:meth:`switch_time` relies on it).
        ``acceleration`` is not used: the modes rest, and the step in acceleration is the
        method's. A change within :data:`~shaped_cmd_ros.move.REST_VELOCITY` is none (a
        stop's end is at rest to rounding; its change would be a staircase of nothing).
        """
        if abs(target - velocity) <= REST_VELOCITY:
            return ()
        if velocity * target < 0.0:
            return self.velocity_change(velocity, 0.0, 0.0) + self.velocity_change(0.0, 0.0,
                                                                                  target)
        dv = target - velocity
        a = math.copysign(self.max_acceleration, dv)
        return tuple(staircase(np.array([0.0, abs(dv) / self.max_acceleration]),
                               np.array([a, -a]), self.shaper, self.max_acceleration))


def build(cfg) -> TorbPlanner:
    """Return the unshaped TORB planner of a configuration."""
    return TorbPlanner('torb', cfg.max_velocity, cfg.max_acceleration)


def shaped_by(design):
    """Return a builder of TORB convolved with ``design(omega, zeta)`` for every mode.

    ``design`` is a single-mode shaper (:func:`~..commands.impulse.zv`, ...): one per mode,
    convolved, is the paper's MMZV, MMZVD, and the multi-mode EI.
    """
    def build_shaped(cfg) -> TorbPlanner:
        modes = cfg.modes
        shaper = impulse.multi_mode(design, modes.omega, modes.zeta)
        return TorbPlanner(cfg.method, cfg.max_velocity, cfg.max_acceleration, shaper)

    return build_shaped
