"""Operator assist: a velocity request as one velocity change of the planner's method.

A request for velocity v [m/s] continues the move in progress unchanged up to the
planner's switch time (the first instant not before the request at which the design modes
are at rest: :meth:`switch_time` of each planner), then changes the velocity to v by the
method's own velocity change (:meth:`velocity_change`: a PIC/WIC segment, an
impulse-shaped ramp, a Ruckig velocity profile) and cruises at v:

* without ``position_limits`` the cruise never ends (a :attr:`Move.cruising` move), until
  the next request, a goal or a stop;
* with them, the cruise ends exactly where the method's stop from v must begin to come to
  rest at the limit ahead, and the stop follows: the move itself stops at the limit,
  unless a newer request replaces it first, with no check per sample. If even an
  immediate stop after the change would pass the limit, v is lowered (to the largest
  speed whose change and stop end at the limit, found by Brent's method, since the end
  position grows with the speed for every method).

Whatever follows the switch in the move in progress (a queued change, a goal, a stop) is
replaced: the latest request wins and nothing builds up.
"""

from __future__ import annotations

import math

from scipy.optimize import brentq

from ..move import Cruise, Move

#: Relative resolution of a speed lowered for a position limit; the end of the stop then
#: meets the limit to about this times tau times the speed [m] (far below 1e-9 m).
SPEED_RTOL = 1e-13


class VelocityChanges:
    """The assist's ``stop`` and ``change_velocity`` of a planner, from its own parts.

    A planner that inherits them supplies :meth:`switch_time` (when a change may start:
    that is where the methods differ) and :meth:`velocity_change` (the change itself).
    """

    def stop(self, move: Move, t: float) -> Move:
        """Return ``move`` brought to rest by one velocity change from its switch after t."""
        return self.change_velocity(move, t, 0.0)

    def change_velocity(self, move: Move, t: float, velocity: float,
                        limits: tuple = ()) -> Move:
        """Return ``move`` changed to ``velocity`` [m/s] from its switch after t [s].

        See :func:`change_velocity`.
        """
        return change_velocity(self, move, t, velocity, limits)


def change_velocity(planner, move: Move, t: float, velocity: float, limits: tuple = ()) -> Move:
    """Return ``move`` continued by a change to ``velocity`` [m/s] from its switch after t.

    Parameters
    ----------
    planner
        Offers ``cruise_velocity``, ``min_speed``, ``switch_time(move, t)`` and
        ``velocity_change(velocity, acceleration, target)`` (the segments of one change).
    move : Move
        The move in progress (``Move.rest`` when idle, with t = 0).
    t : float
        Earliest time of the change on the move's time [s].
    velocity : float
        Requested velocity [m/s], clamped to +-``planner.cruise_velocity``; below
        ``planner.min_speed`` it is a stop.
    limits : tuple
        ``(min, max)`` [m] or empty; with limits the result ends at rest at most at the
        limit ahead (exactly at it, unless v is zero).

    Raises
    ------
    ValueError
        A velocity that is not a finite number.

    """
    if not math.isfinite(velocity):
        raise ValueError(f'velocity {velocity!r} m/s is not a finite number')
    switch = planner.switch_time(move, t)
    kept = move.until(switch)
    position, v0, a0 = move.at(switch)
    top = planner.cruise_velocity
    v = min(max(velocity, -top), top)
    slowest = planner.min_speed
    if abs(v) < slowest or not limits:
        change = planner.velocity_change(v0, a0, 0.0 if abs(v) < slowest else v)
        return Move.of(move.position, move.velocity, kept + change)
    direction = 1.0 if v > 0.0 else -1.0
    bound = limits[1] if v > 0.0 else limits[0]

    def overrun(speed):
        """Return how far past the bound [m] a stop right after the change ends."""
        change = planner.velocity_change(v0, a0, direction * speed)
        reached = Move.of(position, v0, change)
        stop = planner.velocity_change(reached.end_velocity, 0.0, 0.0)
        return direction * (Move.of(reached.end_position, reached.end_velocity,
                                    stop).end_position - bound)

    speed = abs(v)
    if overrun(speed) > 0.0:
        speed = (brentq(overrun, 0.0, speed, xtol=SPEED_RTOL * speed, rtol=1e-15)
                 if overrun(0.0) < 0.0 else 0.0)
    if speed < slowest:  # a creep to the limit: stop short of it instead (by < 1e-4 m)
        return Move.of(move.position, move.velocity, kept + planner.velocity_change(v0, a0, 0.0))
    # The cruise from the state where this move's own sums end the change: a slow cruise
    # of a long way multiplies any rounding of its velocity by its length.
    changed = kept + planner.velocity_change(v0, a0, direction * speed)
    reached = Move.of(move.position, move.velocity, changed)
    stop = planner.velocity_change(reached.end_velocity, 0.0, 0.0)
    distance = Move.of(0.0, reached.end_velocity, stop).end_position
    # The stop covers the same distance wherever it starts: cruise up to where it must.
    cruise = (max(direction * (bound - distance - reached.end_position), 0.0)
              / abs(reached.end_velocity))
    return Move.of(move.position, move.velocity, changed + (Cruise(cruise),) + stop,
                   goal=bound)
