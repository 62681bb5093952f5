"""TORB moves, optionally convolved with an impulse shaper: the rest-to-rest baselines."""

from __future__ import annotations

from dataclasses import dataclass

from ..commands import impulse
from ..commands.impulse import Shaper
from ..commands.torb import UNSHAPED, bang_coast_bang, staircase
from ..move import Move
from .base import retarget_at_rest, stop_at_rest


@dataclass(frozen=True)
class TorbPlanner:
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

    def stop(self, move: Move, t: float) -> Move:
        """Let the rest-to-rest motion in progress end; drop a queued goal."""
        return stop_at_rest(move, t)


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
