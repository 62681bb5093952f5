"""Jerk-limited time-optimal moves from the Ruckig library, as a baseline.

Ruckig's profile is a sequence of constant-jerk phases, each of which becomes one
:class:`~shaped_cmd_ros.move.PolySegment` with exact kinematics, so a Ruckig move is
sampled like every other move. Ruckig replans from any state, acceleration included,
so a new goal takes effect at once. A distance below Ruckig's resolution (about 1e-12 m)
gives a move of zero duration: a step of that size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..move import REST_VELOCITY, Move, PolySegment
from . import assist


class RuckigError(ValueError):
    """Ruckig refused the input; the message carries its result code."""


@dataclass(frozen=True)
class RuckigPlanner(assist.VelocityChanges):
    """Time-optimal moves within velocity, acceleration and (optionally) jerk limits.

    Attributes
    ----------
    max_velocity, max_acceleration : float
        [m/s], [m/s^2].
    max_jerk : float
        [m/s^3]; 0 for unlimited (a trapezoidal profile).

    """

    max_velocity: float
    max_acceleration: float
    max_jerk: float = 0.0
    method: str = 'ruckig'
    #: The assist's slowest cruise [m/s]: ten times rounding, beyond the dead band of a
    #: change (:data:`~shaped_cmd_ros.move.REST_VELOCITY`).
    min_speed = 10.0 * REST_VELOCITY

    @property
    def command_length(self) -> float:
        """Return the time to reach max_velocity from rest [s]."""
        ramp = self.max_velocity / self.max_acceleration
        return ramp + (self.max_acceleration / self.max_jerk if self.max_jerk else 0.0)

    @property
    def cruise_velocity(self) -> float:
        """Return the cruise velocity of moves long enough to reach it [m/s]."""
        return self.max_velocity

    def _solve(self, position, velocity, acceleration, goal=None,
               target_velocity=0.0) -> list[PolySegment]:
        """Return the phases to rest at ``goal``, or (``goal`` None) to ``target_velocity``.

        Without a goal, Ruckig's velocity interface: the time-optimal profile to the
        target velocity at zero acceleration, position free.
        """
        from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

        inp = InputParameter(1)
        inp.current_position, inp.current_velocity = [position], [velocity]
        inp.current_acceleration = [acceleration]
        if goal is None:
            inp.control_interface = ControlInterface.Velocity
        else:
            inp.target_position = [goal]
        inp.target_velocity, inp.target_acceleration = [target_velocity], [0.0]
        inp.max_velocity, inp.max_acceleration = [self.max_velocity], [self.max_acceleration]
        inp.max_jerk = [self.max_jerk if self.max_jerk > 0.0 else math.inf]
        trajectory = Trajectory(1)
        result = Ruckig(1).calculate(inp, trajectory)
        if result not in (Result.Working, Result.Finished):
            raise RuckigError(f'ruckig: {result.name} for {position} -> {goal}, '
                              f'{velocity} -> {target_velocity} m/s')
        profile = trajectory.profiles[0][0]
        phases = list(zip(profile.brake.t, profile.brake.a, profile.brake.j, strict=True))
        phases += list(zip(profile.t, profile.a, profile.j, strict=False))
        return [PolySegment(float(t), (float(a), float(j))) for t, a, j in phases if t > 0.0]

    def plan(self, position: float, goal: float, velocity: float = 0.0) -> Move:
        """Return the move from (position, velocity, zero acceleration) to rest at goal."""
        return Move.of(position, velocity, self._solve(position, velocity, 0.0, goal), goal)

    def retarget(self, move: Move, t: float, goal: float) -> Move:
        """Replan from the state at t, acceleration included: no jump in p, v or a."""
        return Move.of(move.position, move.velocity, self._from(move, t, goal), goal)

    def switch_time(self, move: Move, t: float) -> float:
        """Return t: Ruckig starts from any state, acceleration included.

        So a stop brakes to rest from the state at t as fast as the limits allow.
        """
        return max(t, 0.0)

    def velocity_change(self, velocity: float, acceleration: float, target: float) -> tuple:
        """Return Ruckig's velocity-interface phases from (velocity, acceleration) to target."""
        if abs(target - velocity) <= REST_VELOCITY and acceleration == 0.0:
            return ()
        return tuple(self._solve(0.0, velocity, acceleration, None, target))

    def _from(self, move: Move, t: float, goal) -> tuple:
        """Return the segments of ``move`` up to t, then Ruckig's from its state there."""
        p, v, a = move.at(t)
        return move.until(t) + tuple(self._solve(p, v, a, goal))


def build(cfg) -> RuckigPlanner:
    """Return the Ruckig planner of a configuration (``max_jerk`` 0: unlimited)."""
    return RuckigPlanner(cfg.max_velocity, cfg.max_acceleration, cfg.max_jerk)
