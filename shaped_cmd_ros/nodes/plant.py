"""``plant_node``: the simulated plant, a nonlinear multiple pendulum under a trolley.

The node only translates: parameters into a :class:`~shaped_cmd_ros.plant.pendulum.Pendulum`,
``setpoint`` messages into the trolley acceleration, and the integrated state into
``joint_states``. The numerics are :func:`~shaped_cmd_ros.plant.pendulum.step_rk4`.

Timing
    The plant advances by monotonic time (``time.monotonic``, or the clock given to the
    node), not by timer callbacks: every timer callback integrates as many fixed steps of
    1 / ``rate`` as have elapsed since the first one, so a late callback is caught up and
    the simulated time keeps pace with the clock. A callback never integrates more than
    :data:`MAX_CATCH_UP` seconds of steps: after a longer stall (an overloaded machine, a
    debugger) the simulation pauses for the excess instead of integrating a long burst on
    a stale input, and warns (at most once a second).

Input
    Zero-order hold: every step uses ``accelerations[0]`` of the latest setpoint received
    before the step is integrated (no interpolation, so no added delay). Setpoints with a
    NaN, an infinite or no acceleration are ignored (warning at most once a second). From
    the first step that starts :data:`SETPOINT_TIMEOUT` after the last valid setpoint the
    input is zero, so the trolley coasts at its current velocity: one warning, and one
    info when setpoints resume.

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
import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from ..config import PLANT_PARAMS, ConfigError, PlantConfig, parse_ros_args
from ..plant.pendulum import Pendulum, make_state, step_rk4
from .params import TableNode, Topic, asks_for_help, read_config, usage

NODE_NAME = 'plant'
SUMMARY = 'The simulated plant: a nonlinear multiple pendulum hanging from a trolley.'
TOPICS = (
    Topic('setpoint', 'trajectory_msgs/msg/JointTrajectoryPoint', 'subscribed',
          'accelerations[0] [m/s^2], held until the next one (0 after a timeout)'),
    Topic('joint_states', 'sensor_msgs/msg/JointState', 'published',
          'trolley [m], theta_1..N [rad], velocities, after every step at rate'),
)

#: Longest gap between valid setpoints [s] before the input drops to zero: 50 periods of
#: the default 500 Hz shaper, and still short against the slowest pendulum period (1.3 s
#: on the quintuple rig), so a dead shaper leaves the trolley coasting, not accelerating.
SETPOINT_TIMEOUT = 0.1
#: Most simulated time [s] that one callback integrates (50 steps at 1 kHz, about 15 ms of
#: computing on the quintuple rig). It absorbs the stalls of a busy shared machine (tens of
#: ms), so the trolley still integrates every setpoint for as long as it was current;
#: beyond it the simulation pauses rather than run a long burst on a stale input.
MAX_CATCH_UP = 0.05
#: Longest time [s] before the node notices SIGINT or SIGTERM.
SHUTDOWN_POLL = 0.1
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
    dropped_steps : int
        Steps not integrated because a callback was more than :data:`MAX_CATCH_UP` late.

    """

    def __init__(self, *, clock: Callable[[], float] = time.monotonic, **kwargs):
        super().__init__(NODE_NAME, PLANT_PARAMS, **kwargs)
        self._monotonic = clock
        cfg = read_config(self, PLANT_PARAMS, PlantConfig)
        self.pendulum = Pendulum(cfg.masses, cfg.lengths, cfg.gravity, cfg.joint_damping)
        self.rate = cfg.rate
        self._dt = 1.0 / cfg.rate
        self._max_steps = max(1, int(MAX_CATCH_UP * cfg.rate))
        self._state = make_state(self.pendulum, u=cfg.initial_position)
        self._input = 0.0  # trolley acceleration held over the next steps [m/s^2]
        self._last_setpoint = None  # clock time of the last valid setpoint [ns]
        self._timed_out = False
        self._ignored = 0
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
            f'input held from the latest setpoint, zero after {SETPOINT_TIMEOUT:g} s without')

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
        acceleration = msg.accelerations[0] if len(msg.accelerations) else None
        if acceleration is None or not math.isfinite(acceleration):
            self._ignored += 1
            reason = 'no accelerations' if acceleration is None else f'acceleration {acceleration}'
            self.get_logger().warning(f'ignoring setpoint with {reason} ({self._ignored} ignored '
                                      'so far)', throttle_duration_sec=WARN_PERIOD)
            return
        self._input = float(acceleration)
        self._last_setpoint = self._now()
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
        # The input drops at the first step that starts a timeout after the last setpoint,
        # also in the middle of a catch-up.
        expiry = (None if self._last_setpoint is None or self._timed_out
                  else self._last_setpoint + round(SETPOINT_TIMEOUT * 1e9))
        # Every step is published with the time it simulates, so the stream is the whole
        # trajectory at rate even when a callback comes late and catches up.
        for _ in range(due):
            if expiry is not None and self._origin + self._step_ns(self.steps) >= expiry:
                expiry = None
                self._timed_out = True
                self._input = 0.0
                self.get_logger().warning(f'no setpoint for {SETPOINT_TIMEOUT:g} s: trolley '
                                          'acceleration set to 0 until setpoints resume')
            self._state = step_rk4(self.pendulum, self._state, self._input, self._input,
                                   self._dt)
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


@contextmanager
def stop_on_signals():
    """Turn SIGINT and SIGTERM into an event that the spin loop checks, while in the block.

    rclpy's own handlers shut the context down from another thread, so a callback still
    running finds its publisher invalid and raises. With the event, the loop ends first
    and the node is destroyed after its last callback. Main thread only.

    Yields
    ------
    threading.Event
        Set by either signal.

    """
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _error(message: str) -> int:
    print(f'plant_node: error: {message}', file=sys.stderr)
    return 2


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit code (2 for bad parameters)."""
    argv = sys.argv if args is None else args
    if asks_for_help(argv[1:]):
        print(usage('plant_node', SUMMARY, NODE_NAME, PLANT_PARAMS, TOPICS))
        return 0
    with stop_on_signals() as stop:
        try:
            # Read the parameter files first: a missing or malformed one then gives one
            # clear line instead of rcl's generic "Failed to parse global arguments".
            parse_ros_args(argv[1:], NODE_NAME)
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except ConfigError as exc:
            return _error(str(exc))
        except RuntimeError as exc:  # rclpy's RCLError: rcl refused the arguments
            return _error(str(exc).split(', at ')[0])
        # The events executor dispatches a callback in a fraction of the time of the
        # single-threaded one, which at 1 kHz is much of the node's load.
        executor = EventsExecutor()
        node = None
        try:
            node = PlantNode()
            executor.add_node(node)
            while not stop.is_set():
                executor.spin_once(timeout_sec=SHUTDOWN_POLL)
        except ConfigError as exc:
            return _error(str(exc))
        finally:
            executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
