"""``plant_node``: the simulated plant, a nonlinear multiple pendulum under a trolley.

The node only translates: parameters into a :class:`~shaped_cmd_ros.plant.drive.Plant`
(the pendulum and its trolley drive, ``drive: ideal`` or ``servo``), ``setpoint`` messages
into its reference, and the integrated state into ``joint_states``. The numerics are
:meth:`~shaped_cmd_ros.plant.drive.Plant.step`.

Timing
    The plant advances by monotonic time (``time.monotonic``, or the clock given to the
    node), not by timer callbacks: every timer callback integrates as many fixed steps of
    1 / ``rate`` as have elapsed since the first one, so a late callback is caught up and
    the simulated time keeps pace with the clock. A callback never integrates more than
    :data:`MAX_CATCH_UP` seconds of steps: after a longer stall (an overloaded machine, a
    debugger) the simulation pauses for the excess instead of integrating a long burst on
    a stale input, and warns (at most once a second).

Input
    Every step takes the latest setpoint received before the step is integrated
    (``positions[0]``, ``velocities[0]``, ``accelerations[0]``), extrapolated at its own
    acceleration from its own time to the start of the step (no interpolation, so no
    added delay), and holds that acceleration over the step. A setpoint's own time is
    the start of its move on the node's clock plus its ``time_from_start``; the start is
    the earliest ``arrival - time_from_start`` over the move's setpoints so far, the one
    least delayed in delivery, so the jitter of the delivery does not move the setpoints
    against each other. A ``time_from_start`` that does not increase (0 at rest, a new
    move) starts a new move. The ideal drive puts the
    trolley on the extrapolated position and velocity before every step; the servo
    drive's loop pulls it there. Either way the trolley ends every move at the goal, also
    after stalls or lost setpoints (the swing only sees the acceleration, see
    :mod:`~shaped_cmd_ros.plant.drive`). Setpoints with a NaN, an infinite or a missing
    value are ignored (warning at most once a second). From the first step that starts
    :data:`SETPOINT_TIMEOUT` after the last valid setpoint the reference's acceleration is
    zero, so it coasts at the velocity it had then: one warning, and one info when
    setpoints resume. Before the first setpoint the reference is at rest at
    ``initial_position``.

Published state
    ``joint_states`` after every step, so at ``rate`` on average and as a complete record
    even when a late callback catches up several steps at once: name ``trolley``,
    ``theta_1`` ... ``theta_N`` (top to bottom), position [m, rad], velocity [m/s, rad/s].
    ``header.stamp`` is the node-clock time that the state simulates (the end of its step,
    on the grid of 1 / ``rate`` from the first callback), not the time of publication.

Exit
    A bad parameter file or value gives one error line and exit code 2; SIGINT and
    SIGTERM end the node with exit code 0 after its last callback.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.time import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from ..config import PLANT_PARAMS, PlantConfig
from ..plant.drive import Reference, plant_from_config
from ..plant.pendulum import make_state
from .params import TableNode, Topic, read_config, usage
from .runner import run_node

NODE_NAME = 'plant'
SUMMARY = 'The simulated plant: a nonlinear multiple pendulum hanging from a trolley.'
TOPICS = (
    Topic('setpoint', 'trajectory_msgs/msg/JointTrajectoryPoint', 'subscribed',
          'accelerations[0] [m/s^2], held until the next one (0 after a timeout)'),
    Topic('joint_states', 'sensor_msgs/msg/JointState', 'published',
          'trolley [m], theta_1..N [rad], velocities, after every step at rate'),
)

#: Longest gap between valid setpoints [s] before the reference's acceleration drops to
#: zero: 50 periods of the default 500 Hz shaper, and still short against the slowest
#: pendulum period (1.3 s on the quintuple rig), so a dead shaper leaves the trolley
#: coasting, not accelerating.
SETPOINT_TIMEOUT = 0.1
#: Most simulated time [s] that one callback integrates (50 steps at 1 kHz, about 15 ms of
#: computing on the quintuple rig). It absorbs the stalls of a busy shared machine (tens of
#: ms), so the trolley still integrates every setpoint for as long as it was current;
#: beyond it the simulation pauses rather than run a long burst on a stale input.
MAX_CATCH_UP = 0.05
#: Shortest interval [s] between two warnings about ignored setpoints or a lagging clock.
WARN_PERIOD = 1.0


class PlantNode(TableNode):
    """The simulated multiple pendulum on a trolley, node ``plant``.

    Parameters
    ----------
    clock : callable
        Monotonic seconds that the simulation follows (``time.monotonic``); injectable,
        so that nodes in one process can share a clock (the ``demo`` does).
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``namespace``,
        ``parameter_overrides``, ...).

    Raises
    ------
    ConfigError
        For a missing or invalid parameter.

    Attributes
    ----------
    steps : int
        Fixed steps integrated so far.
    setpoints : int
        Valid setpoints received so far.
    dropped_steps : int
        Steps not integrated because a callback was more than :data:`MAX_CATCH_UP` late.

    """

    def __init__(self, *, clock: Callable[[], float] = time.monotonic, **kwargs):
        super().__init__(NODE_NAME, PLANT_PARAMS, **kwargs)
        self._monotonic = clock
        cfg = read_config(self, PLANT_PARAMS, PlantConfig)
        self.plant = plant_from_config(cfg)
        self.pendulum = self.plant.pendulum
        self.rate = cfg.rate
        self._dt = 1.0 / cfg.rate
        self._max_steps = max(1, int(MAX_CATCH_UP * cfg.rate))
        self._state = make_state(self.pendulum, u=cfg.initial_position)
        # The reference: the latest setpoint and the clock time [ns] it holds for.
        self._setpoint = Reference(cfg.initial_position, 0.0, 0.0)
        self._setpoint_time = 0
        self._move_start = 0  # clock time of the current move's start [ns]
        self._time_from_start = 0  # of the latest setpoint [ns]
        self._last_setpoint = None  # clock time of the last valid setpoint [ns]
        self._timed_out = False
        self._ignored = 0
        self.setpoints = 0
        self.steps = 0
        self.dropped_steps = 0
        n = self.pendulum.n
        self._names = ['trolley'] + [f'theta_{i}' for i in range(1, n + 1)]
        # The state is [u, u', theta_1..N, theta_1'..N']; the message lists u first.
        self._positions = [0] + list(range(2, 2 + n))
        self._velocities = [1] + list(range(2 + n, 2 + 2 * n))
        # Deep enough for a whole catch-up burst, so no subscriber loses a step of it.
        self._publisher = self.create_publisher(JointState, 'joint_states',
                                                max(10, 2 * self._max_steps))
        self.create_subscription(JointTrajectoryPoint, 'setpoint', self._on_setpoint, 10)
        self._origin = None  # clock time of simulated time 0 [ns], set by the first callback
        self._anchor = 0  # node-clock time minus clock time [ns], read with the origin
        self._clock_type = self.get_clock().clock_type
        # The timer only wakes the node up; the steps due come from the clock.
        self.create_timer(self._dt, self._on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'{n}-pendulum plant at {cfg.rate:g} Hz, trolley at {cfg.initial_position:g} m; '
            f'{self.plant.drive.describe(self.pendulum)}; setpoints extrapolated, coasting '
            f'after {SETPOINT_TIMEOUT:g} s without')

    @property
    def state(self):
        """Return a copy of the state ``[u, u', theta_1..N, theta_1'..N']``.

        In [m, m/s, rad, rad/s].
        """
        return self._state.copy()

    @property
    def receiving(self) -> bool:
        """Return True once a valid setpoint has arrived, unless they have timed out since."""
        return self._last_setpoint is not None and not self._timed_out

    def _on_setpoint(self, msg: JointTrajectoryPoint) -> None:
        reason = None
        for name in ('positions', 'velocities', 'accelerations'):
            values = getattr(msg, name)
            if not len(values):
                reason = f'no {name}'
            elif not math.isfinite(values[0]):
                reason = f'{name} {values[0]}'
            if reason:
                self._ignored += 1
                self.get_logger().warning(f'ignoring setpoint with {reason} ({self._ignored} '
                                          'ignored so far)', throttle_duration_sec=WARN_PERIOD)
                return
        self._setpoint = Reference(float(msg.positions[0]), float(msg.velocities[0]),
                                   float(msg.accelerations[0]))
        self._last_setpoint = self._now()
        since = msg.time_from_start.sec * 10 ** 9 + msg.time_from_start.nanosec
        start = self._last_setpoint - since
        if since <= self._time_from_start or self._time_from_start == 0:
            self._move_start = start  # a new move, or at rest
        else:
            self._move_start = min(self._move_start, start)
        self._time_from_start = since
        self._setpoint_time = self._move_start + since
        self.setpoints += 1
        if self._timed_out:
            self._timed_out = False
            self.get_logger().info('setpoints resumed')

    def _on_timer(self) -> None:
        now = self._now()
        if self._origin is None:
            # Time starts at the first callback, so the set-up before spinning is no stall.
            self._origin = now - self._step_ns(1)
            self._anchor = self.get_clock().now().nanoseconds - now
        # The tolerance keeps a clock reading of exactly k steps from counting k - 1.
        due = int((now - self._origin) * self.rate / 1e9 + 1e-6) - self.steps
        if due <= 0:
            return
        if due > self._max_steps:
            # Shift the origin so the simulation resumes in step with the clock from here.
            skipped = due - self._max_steps
            self.dropped_steps += skipped
            self._origin += self._step_ns(skipped)
            due = self._max_steps
            self.get_logger().warning(
                f'fell {skipped * self._dt * 1e3:.0f} ms behind real time: paused the '
                f'simulation for that long ({self.dropped_steps} steps dropped so far)',
                throttle_duration_sec=WARN_PERIOD)
        # The acceleration drops at the first step that starts a timeout after the last
        # setpoint, also in the middle of a catch-up.
        expiry = (None if self._last_setpoint is None or self._timed_out
                  else self._last_setpoint + round(SETPOINT_TIMEOUT * 1e9))
        # Every step is published with the time it simulates, so the stream is the whole
        # trajectory at rate even when a callback comes late and catches up.
        for _ in range(due):
            start = self._origin + self._step_ns(self.steps)
            if expiry is not None and start >= expiry:
                expiry = None
                self._timed_out = True
                # Coast from the moment of the timeout at the velocity reached by then.
                timeout = round(SETPOINT_TIMEOUT * 1e9)
                self._setpoint = self._setpoint.advanced(timeout * 1e-9)._replace(
                    acceleration=0.0)
                self._setpoint_time += timeout
                self.get_logger().warning(f'no setpoint for {SETPOINT_TIMEOUT:g} s: trolley '
                                          'acceleration set to 0 until setpoints resume')
            reference = self._setpoint.advanced((start - self._setpoint_time) * 1e-9)
            self._state = self.plant.step(self._state, reference, self._dt)
            self.steps += 1
            self._publish(self._anchor + self._origin + self._step_ns(self.steps))

    def _now(self) -> int:
        return round(self._monotonic() * 1e9)

    def _step_ns(self, steps: int) -> int:
        return round(steps * self._dt * 1e9)

    def _publish(self, stamp: int) -> None:
        msg = JointState()
        msg.header.stamp = Time(nanoseconds=stamp, clock_type=self._clock_type).to_msg()
        msg.name = self._names
        msg.position = self._state[self._positions].tolist()
        msg.velocity = self._state[self._velocities].tolist()
        self._publisher.publish(msg)


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit code (2 for bad parameters)."""
    # The events executor dispatches a callback in a fraction of the time of the
    # single-threaded one, which at 1 kHz is much of the node's load.
    return run_node('plant_node', NODE_NAME, PlantNode, args, EventsExecutor,
                    usage('plant_node', SUMMARY, NODE_NAME, PLANT_PARAMS, TOPICS))


if __name__ == '__main__':
    sys.exit(main())
