"""PIC and WIC moves: shaped velocity changes joined by cruise segments.

Builds the design that a configuration asks for (square, minimum time or frequency band;
with derivative constraints and virtual frequencies) and plans moves from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import optimal
from ..commands.shape import Family, Shape
from ..design import DesignError, design_shaped
from ..modes import Modes
from ..move import REST_VELOCITY, Move, PolySegment, ShapedSegment
from . import assist


@dataclass(frozen=True)
class ShapedPlanner(assist.VelocityChanges):
    """Plans PIC/WIC moves: shaped velocity changes joined by cruise segments.

    Every segment starts with the design modes at rest and leaves them at rest (zero
    residual, by superposition), so a move may be replanned wherever the modes are at
    rest: during cruise or rest at once, during a shaped segment at its end.

    Attributes
    ----------
    method : str
        The family that made the shape, for reports.
    shape : Shape
        Unit-integral shape of the accelerate segment.
    tau : float
        Its length [s]; every velocity change of every move takes tau.
    velocity : float
        Largest velocity change of one segment [m/s], the cruise velocity of long moves:
        any |dv| <= velocity keeps the segment within the design's acceleration.

    """

    method: str
    shape: Shape
    tau: float
    velocity: float

    @property
    def command_length(self) -> float:
        """Return tau [s], the length of each accelerate or decelerate segment."""
        return self.tau

    @property
    def cruise_velocity(self) -> float:
        """Return the cruise velocity of moves long enough to reach it [m/s]."""
        return self.velocity

    #: The assist's slowest cruise [m/s]: ten times rounding, beyond the dead band of a
    #: change (:data:`~shaped_cmd_ros.move.REST_VELOCITY`).
    min_speed = 10.0 * REST_VELOCITY

    def _segment(self, dv: float) -> ShapedSegment:
        return ShapedSegment(self.shape, self.tau, dv)

    def plan(self, position: float, goal: float, velocity: float = 0.0) -> Move:
        """Return the move from (position, velocity), modes at rest, to rest at ``goal``.

        From rest: accelerate to ``V = min(velocity, |d| / tau)``, cruise, decelerate (the
        two shaped segments alone cover V tau, so a short move lowers V and has no
        cruise). From a cruise at V0: change to a new V without reversing and stop at the
        goal; if the goal is closer than the stopping distance or behind, stop first and
        move back from rest.
        """
        distance = goal - position
        if velocity == 0.0 and distance == 0.0:
            return Move.rest(position)
        # Distance covered by the velocity change 0 -> dv: dv tau c, c = int int g.
        c = float(self.shape(np.array([1.0]), -2)[0])
        direction = np.sign(velocity) if velocity != 0.0 else np.sign(distance)
        ahead = direction * distance
        speed0 = abs(velocity)
        stop_distance = speed0 * self.tau * (1.0 - c)
        if ahead < stop_distance * (1.0 - 1e-12):
            stop = Move.of(position, velocity, [self._segment(-velocity)])
            rest = self.plan(stop.end_position, goal)
            return Move.of(position, velocity, stop.segments + rest.segments, goal)
        # Without cruise, V0 -> V -> 0 covers V0 tau (1 - c) + V tau.
        speed = min(self.velocity, (ahead - stop_distance) / self.tau)
        cruise = (ahead - stop_distance - speed * self.tau) / speed if speed > 0.0 else 0.0
        change = speed != speed0
        if not change:
            cruise += self.tau  # a velocity change of zero is a cruise of tau
        segments = [self._segment(direction * (speed - speed0)) if change else None,
                    PolySegment(cruise) if cruise > 0.0 else None,
                    self._segment(-direction * speed) if speed > 0.0 else None]
        return Move.of(position, velocity, [s for s in segments if s is not None], goal)

    def retarget(self, move: Move, t: float, goal: float) -> Move:
        """Return ``move`` replanned to ``goal`` from the first time >= t the modes are at rest.

        The result equals ``move`` up to that switch time, so position, velocity and
        acceleration stay continuous (the switch is where the acceleration and its
        derivative are zero).
        """
        switch = move.next_switch(t)
        kept = move.until(switch)
        p, v = move.state_at(switch)
        tail = self.plan(p, goal, v)
        return Move.of(move.position, move.velocity, kept + tail.segments, goal)

    def switch_time(self, move: Move, t: float) -> float:
        """Return the first time >= t [s] at which the modes are at rest (next_switch).

        A request or stop during a shaped segment waits for its end (a segment replaced
        mid-way would leave residual vibration): a stop is at rest, the modes too, at
        most the segment in progress and one segment of tau later.
        """
        return move.next_switch(t)

    def velocity_change(self, velocity: float, acceleration: float, target: float) -> tuple:
        """Return the shaped segments from ``velocity`` to ``target`` [m/s] (at rest: a = 0).

        One segment of dv = target - velocity when |dv| <= U (then |a| <= |dv| max|g| /
        tau <= max_acceleration, the design's bound); a larger change can only be a
        reversal (both ends within +-U), and goes through rest: a stop, then a start,
        2 tau in all. Through rest rather than in two equal halves, so the motion in the
        old direction is no longer than the stop's, which the limits already allowed.
        ``acceleration`` is zero where the modes rest and is not used. A change within
        :data:`~shaped_cmd_ros.move.REST_VELOCITY` is none (a stop's end is at rest to
        rounding).
        """
        dv = target - velocity
        if abs(dv) <= REST_VELOCITY:
            return ()
        if abs(dv) > self.velocity * (1.0 + 1e-12):
            return self._segment(-velocity), self._segment(target)
        return (self._segment(dv),)


def virtual_modes(cfg) -> Modes | None:
    """Return the virtual modes of ``extra_frequencies``, or None.

    A virtual frequency takes the damping ratio of the nearest physical mode: it stands
    for that mode shifted by a modelling error.
    """
    if not cfg.extra_frequencies:
        return None
    modes = cfg.modes
    near = [int(np.argmin(np.abs(modes.omega - w))) for w in cfg.extra_frequencies]
    return Modes(cfg.extra_frequencies, modes.zeta[near])


def builder(family: Family):
    """Return ``build(cfg) -> ShapedPlanner`` for the commands of ``family``."""
    def build_family(cfg) -> ShapedPlanner:
        return build(family, cfg)

    return build_family


def build(family: Family, cfg) -> ShapedPlanner:
    """Return the planner of a :class:`~shaped_cmd_ros.config.ShaperConfig` for ``family``.

    Raises
    ------
    DesignError
        When the request cannot be met.

    """
    modes = cfg.modes
    extra = virtual_modes(cfg)
    try:
        design_modes = modes + extra if extra is not None else modes
    except ValueError as exc:
        raise DesignError(f'extra_frequencies: {exc}') from None
    derivative = (Modes(modes.omega[[k - 1 for k in cfg.derivative_modes]],
                        modes.zeta[[k - 1 for k in cfg.derivative_modes]])
                  if cfg.derivative_modes else None)
    if cfg.minimum_time:
        d = optimal.minimum_time(family, design_modes, cfg.max_velocity,
                                 cfg.max_acceleration, derivative,
                                 max_command_length=cfg.max_command_length)
    elif cfg.frequency_tolerance > 0.0 or cfg.damping_tolerance > 0.0:
        d = optimal.robust(family, design_modes, cfg.max_velocity, cfg.max_acceleration,
                           cfg.frequency_tolerance, cfg.residual_tolerance, derivative,
                           max_command_length=cfg.max_command_length,
                           damping_tolerance=cfg.damping_tolerance)
    else:
        d = design_shaped(family, design_modes, cfg.max_velocity, cfg.max_acceleration,
                          cfg.command_length, derivative, cfg.max_command_length)
    return ShapedPlanner(family.name, d.shape, d.tau, d.velocity)
