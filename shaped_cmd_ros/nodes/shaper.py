"""``shaper_node``: goal positions in, shaped setpoints out, streamed at ``sample_rate``.

Topics (relative names, so namespaces and remapping apply)
-----------------------------------------------------------
``goal`` (std_msgs/Float64, subscribed)
    Absolute target position [m].
``setpoint`` (trajectory_msgs/JointTrajectoryPoint, published at ``sample_rate``)
    ``positions[0]`` [m], ``velocities[0]`` [m/s], ``accelerations[0]`` [m/s^2] and
    ``time_from_start``, the time since the current move began (0 at rest). At rest the
    node keeps streaming the held position with zero velocity and acceleration.
``status`` (diagnostic_msgs/DiagnosticStatus, published on every change and every second)
    ``values``: ``state`` (``idle`` or ``moving``), ``method``, ``command_length`` [s],
    ``move_time`` [s] (of the current move, or of the last one when idle), ``goal`` [m],
    ``position`` [m], ``time_from_start`` [s], ``sample_rate`` [Hz], ``last_rejection``
    (the reason the latest goal or parameter change was refused, empty if none).

Timing
------
The stream is a timer of period ``1 / sample_rate`` on the steady clock. Each tick
publishes the exact value of the move at the tick's own time, read from a monotonic clock:
``Move.at(now - move_start)``, with the time rounded to the nanoseconds that
``time_from_start`` carries. A late tick therefore publishes the sample for its own time,
never a stale one and never a burst, and timer jitter moves the sample instants but never
stretches or distorts the move. The rcl timer keeps its phase (its due times stay whole
periods from its start however late a callback runs), so lateness never accumulates into
a lower rate; only a tick more than a whole period late is lost. The timer sits on a
hidden node of its own (``_shaper_stream``) that ``main`` spins on a thread of its own, so
that a design on the main thread (a goal, or a parameter change: up to a second for a
five-mode PIC) never stalls the stream.

Goals
-----
* While idle, a goal starts a move at once.
* A goal equal to the current position (idle), or to the current goal (moving), is
  accepted and changes nothing.
* A goal during a move is handed to the planner of that move:
  ``planner.retarget(move, t, goal)``. For the PIC and WIC the move then continues
  unchanged up to the first instant not before t at which the design modes are at rest
  (at once during a cruise, else at the end of the shaped segment in progress) and goes
  on from there to the new goal, without a discontinuity in position, velocity or
  acceleration: every segment leaves the modes at rest, so the final stop leaves no more
  residual vibration than a single move. t is now plus the time the replanning needs
  (measured, at least two sample periods): a switch is only installed if no setpoint has
  been published past t, so the stream is, sample for sample, the final move.
* A goal that is not finite, lies outside ``position_limits``, or whose move would pass
  outside them is refused: one warning in the log, the reason in ``last_rejection``; the
  current move goes on.

ROS parameters
--------------
Those of ``SHAPER_PARAMS`` in :mod:`shaped_cmd_ros.config` (``ros2 param describe``
shows types, descriptions, units and ranges); the types never change, an integer for a
double is taken as that double. ``sample_rate`` and ``initial_position`` are read only.
A change at run time is validated and designed before it is accepted; a refused change
(a bad value, an unknown name, a request rclpy cannot read) keeps the old values, is
logged once and reported in ``last_rejection`` (:class:`~.params.TableNode`). An
accepted change applies from the next move that starts from rest: a move in progress,
retargets included, keeps the planner it started with. A change of ``position_limits``
that would exclude the motion in progress is refused.

Exit
----
A bad parameter file or value, or an infeasible design, gives one error line and exit code
2; SIGINT and SIGTERM end the node with exit code 0.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectoryPoint

from ..config import SHAPER_PARAMS, ConfigError, ShaperConfig, parse_ros_args
from ..design import DesignError, make_planner
from ..move import Move
from .params import TableNode, Topic, asks_for_help, read_config, usage, validate_changes

NODE_NAME = 'shaper'
SUMMARY = 'Turns goal positions into shaped setpoints, streamed at sample_rate.'
TOPICS = (
    Topic('goal', 'std_msgs/msg/Float64', 'subscribed', 'absolute target position [m]'),
    Topic('setpoint', 'trajectory_msgs/msg/JointTrajectoryPoint', 'published',
          'p [m], v [m/s], a [m/s^2], time_from_start, at sample_rate (at rest too)'),
    Topic('status', 'diagnostic_msgs/msg/DiagnosticStatus', 'published',
          'state, method, command_length, move_time, goal, last_rejection, ...'),
)
#: Period of the status published when nothing changes [s].
STATUS_PERIOD = 1.0
#: Slack on ``position_limits`` for rounding in the closed-form integrals [m].
LIMIT_TOLERANCE = 1e-9
#: Rate at which a planned move is sampled to check it against ``position_limits`` [Hz]:
#: between samples a move passes an extremum by at most max_acceleration / (8 rate^2).
EXTENT_RATE = 1000.0
#: Replanning attempts for one goal before it is refused (each doubles the lead time).
RETARGET_ATTEMPTS = 6


class GoalRejected(ValueError):
    """A goal that the node refuses; ``str()`` is the reason."""


@dataclass(frozen=True)
class Setpoint:
    """One sample of the stream: time since the move began [s], p [m], v [m/s], a [m/s^2]."""

    time_from_start: float
    position: float
    velocity: float
    acceleration: float


class Stream:
    """The current move on a monotonic clock, sampled at the clock's present.

    One thread samples (the stream's) while one other thread starts or retargets moves
    (the goals'). Free of ROS, so that the sample-at-time logic can be tested with an
    injected clock.

    Parameters
    ----------
    position : float
        Held position at start [m].
    clock : callable
        Returns monotonic seconds (``time.monotonic`` by default).
    period : float
        Sample period [s]: the least lead time of a retarget.

    """

    def __init__(self, position: float, clock: Callable[[], float] = time.monotonic,
                 period: float = 0.002):
        self._clock = clock
        self._period = period
        self._lock = threading.Lock()
        self._move = Move.rest(position)
        self._moving = False
        self._start = clock()
        self._planner = None
        # time_from_start of the latest sample of the current move: a retarget may only
        # switch after it.
        self._last_t = -math.inf
        # Duration of the latest retarget computation on the clock [s]; the first guess
        # covers a PIC of several modes on a slow machine.
        self._retarget_cost = 0.05
        self.last_move: Move | None = None

    @property
    def moving(self) -> bool:
        """Return True while a move is in progress."""
        return self._moving

    @property
    def move(self) -> Move:
        """Return the current move (``Move.rest`` of the held position when idle)."""
        return self._move

    @property
    def planner(self):
        """Return the planner of the current move, None when idle."""
        return self._planner if self._moving else None

    def sample(self) -> tuple[Setpoint, bool]:
        """Return the setpoint for the present, and True if it ended the move.

        The time is rounded to whole nanoseconds before sampling, as
        ``time_from_start`` carries it, so that the published message is the move's
        exact value at the published time.
        """
        with self._lock:
            move = self._move
            if not self._moving:
                return Setpoint(0.0, move.end_position, 0.0, 0.0), False
            t = round((self._clock() - self._start) * 1e9) / 1e9
            if t >= move.duration:
                self._move = Move.rest(move.end_position)
                self._moving = False
                self._planner = None
                return Setpoint(0.0, move.end_position, 0.0, 0.0), True
            self._last_t = t
        # Moves are immutable: sampling outside the lock keeps a goal from waiting on it.
        return Setpoint(t, *move.at(t)), False

    def extent(self) -> tuple[float, float]:
        """Return the lowest and highest position [m] of the motion from now on."""
        with self._lock:
            move, moving, t = self._move, self._moving, self._clock() - self._start
        if not moving:
            return move.end_position, move.end_position
        return _extent(move, t)

    def go(self, goal: float, planner, limits: tuple = ()) -> Move | None:
        """Start a move to ``goal`` [m], or retarget the one in progress.

        Parameters
        ----------
        goal : float
            Finite target position [m].
        planner
            Plans a move from rest (an idle stream); a move in progress is retargeted by
            its own planner.
        limits : tuple
            ``(min, max)`` [m] that the new motion must stay within, or empty.

        Returns
        -------
        Move or None
            The move now streamed, or None if the goal asked for no change.

        Raises
        ------
        GoalRejected
            The new motion would leave ``limits``, or replanning kept falling behind.
        DesignError, ValueError
            From the planner.

        """
        lead = max(2.0 * self._period, 2.0 * self._retarget_cost)
        for _ in range(RETARGET_ATTEMPTS):
            with self._lock:
                move, start, moving, own = self._move, self._start, self._moving, self._planner
                now = self._clock()
            if goal == move.end_position:
                return None
            if moving:
                t = now - start + lead
                new = own.retarget(move, t, goal)
                self._retarget_cost = self._clock() - now
            else:
                new, t = planner.plan(move.end_position, goal), 0.0
            _check_limits(new, t, limits, goal)
            with self._lock:
                if self._move is not move:
                    continue  # the move ended (or changed) meanwhile: plan again from now
                if moving and self._last_t > t:
                    # A sample went out past the requested switch: ask again, further ahead.
                    lead = max(2.0 * lead, 2.0 * self._retarget_cost)
                    continue
                if not moving:
                    self._start = self._clock()
                    self._planner = planner
                    self._last_t = -math.inf
                self._move = new
                self._moving = True
                self.last_move = new
                return new
        raise GoalRejected(f'replanning to {goal:g} m kept falling behind the stream')


def _extent(move: Move, t0: float) -> tuple[float, float]:
    """Return min and max of the move's position from t0 [s] to its end [m].

    Sampled at :data:`EXTENT_RATE` and at both ends.
    """
    t0 = min(max(t0, 0.0), move.duration)
    n = max(2, int(math.ceil((move.duration - t0) * EXTENT_RATE)) + 1)
    p = move.sample(np.linspace(t0, move.duration, n))[0]
    return float(p.min()), float(p.max())


def _check_limits(move: Move, t0: float, limits: tuple, goal: float) -> None:
    """Raise :class:`GoalRejected` if the move is not finite or leaves ``limits`` after t0."""
    if not np.all(np.isfinite(move.state)):
        raise GoalRejected(f'the move to {goal:g} m is not finite (design failure)')
    if not limits:
        return
    # A shape whose velocity overshoots reverses briefly before the goal: check the path,
    # not only the goal.
    low, high = _extent(move, t0)
    if low < limits[0] - LIMIT_TOLERANCE or high > limits[1] + LIMIT_TOLERANCE:
        raise GoalRejected(f'the move to {goal:g} m would pass [{low:.6g}, {high:.6g}] m, '
                           f'outside position_limits {list(limits)}')


def _duration(seconds: float) -> Duration:
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    return Duration(sec=int(sec), nanosec=int(nanosec))


class ShaperNode(TableNode):
    """The ``shaper`` node (see the module docstring for its interface).

    Spin the node and its :attr:`stream_node` in two executors on two threads, as
    :func:`main` does; the stream node only carries the setpoint timer.

    Parameters
    ----------
    clock : callable
        Monotonic seconds of the stream (``time.monotonic``); injectable for tests.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Attributes
    ----------
    stream : Stream
        The move being streamed (``stream.last_move`` is the latest one started).
    stream_node : rclpy.node.Node
        The hidden node of the setpoint timer.

    Raises
    ------
    ConfigError
        A parameter value is invalid.
    DesignError
        The parameters ask for a move that cannot be designed.

    """

    def __init__(self, *, clock: Callable[[], float] = time.monotonic, **kwargs):
        super().__init__(NODE_NAME, SHAPER_PARAMS, **kwargs)
        self._config = read_config(self, SHAPER_PARAMS, ShaperConfig)
        self._planner = make_planner(self._config)
        self._pending = None  # (config, planner) validated, waiting for rclpy to store it
        self._last_rejection = ''
        period = 1.0 / self._config.sample_rate
        self.stream = Stream(self._config.initial_position, clock, period)
        self._last_setpoint = Setpoint(0.0, self._config.initial_position, 0.0, 0.0)

        self._setpoint_pub = self.create_publisher(JointTrajectoryPoint, 'setpoint', 10)
        # Transient local: a monitor that starts late still gets the latest status.
        self._status_pub = self.create_publisher(
            DiagnosticStatus, 'status',
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_subscription(Float64, 'goal', self._on_goal, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # The stream's timer lives on a hidden node of its own, spun by an executor on a
        # thread of its own (see main), so that a design in a parameter or goal callback
        # never holds it up. It publishes through this node's publisher: topic names,
        # namespace and remapping are this node's. Global arguments are not applied to it,
        # so that a node-name remap (-r __node:=...) renames this node only.
        self.stream_node = Node(f'_{self.get_name()}_stream', namespace=self.get_namespace(),
                                context=self.context, use_global_arguments=False,
                                start_parameter_services=False, enable_rosout=False)
        self.stream_node.create_timer(period, self._on_tick, clock=steady)
        self.create_timer(STATUS_PERIOD, self.publish_status, clock=steady)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.publish_status()
        self.get_logger().info(
            f'{self._planner.method} with command_length {self._planner.command_length:.4f} s, '
            f'{self._config.sample_rate:g} Hz, holding {self._config.initial_position:g} m')

    @property
    def config(self) -> ShaperConfig:
        """Return the accepted configuration (the one the next move uses)."""
        return self._config

    @property
    def planner(self):
        """Return the planner of the next move from rest."""
        return self._planner

    @property
    def last_rejection(self) -> str:
        """Return why the latest goal or parameter change was refused ('' if none)."""
        return self._last_rejection

    # -- stream -----------------------------------------------------------------------

    def _on_tick(self) -> None:
        sp, ended = self.stream.sample()
        self._last_setpoint = sp
        self._setpoint_pub.publish(JointTrajectoryPoint(
            positions=[sp.position], velocities=[sp.velocity],
            accelerations=[sp.acceleration], time_from_start=_duration(sp.time_from_start)))
        if ended:
            self.publish_status()

    # -- goals ------------------------------------------------------------------------

    def _on_goal(self, msg: Float64) -> None:
        goal, cfg = msg.data, self._config
        if not math.isfinite(goal):
            self._reject(f'goal {goal} refused: not a finite position')
            return
        if not cfg.within_limits(goal):
            self._reject(f'goal {goal!r} m refused: outside position_limits '
                         f'{list(cfg.position_limits)}')
            return
        was_moving = self.stream.moving
        try:
            move = self.stream.go(goal, self._planner, cfg.position_limits)
        except (GoalRejected, DesignError) as exc:
            self._reject(f'goal {goal!r} m refused: {exc}')
            return
        except (ValueError, ArithmeticError) as exc:  # a planner failure must not stop us
            self._reject(f'goal {goal!r} m refused: planning failed: {exc}')
            return
        if move is None:
            return
        self.get_logger().info(
            f"{'retargeted' if was_moving else 'moving'} to {goal:g} m "
            f'(move time {move.duration:.4f} s from the start of the move)')
        self.publish_status()

    # -- parameters -------------------------------------------------------------------

    def _design(self, values: dict):
        """Validate complete parameter values and design their planner (or raise).

        New position limits are checked against the motion from now on, not against
        ``initial_position``: the node may long have left it.
        """
        cfg = ShaperConfig.from_values(values, start_within_limits=False)
        if cfg == self._config:
            return cfg, self._planner
        if cfg.position_limits and cfg.position_limits != self._config.position_limits:
            low, high = self.stream.extent()
            if not (cfg.within_limits(low) and cfg.within_limits(high)):
                raise ConfigError('position_limits', f'the motion in progress spans '
                                  f'[{low!r}, {high!r}] m, outside {list(cfg.position_limits)}')
        return cfg, make_planner(cfg)

    def _on_set_parameters(self, changes):
        checked = validate_changes(self, SHAPER_PARAMS, changes, self._design,
                                   errors=(ValueError, ArithmeticError))
        self._pending = checked.built
        return checked.result

    def _on_parameters_set(self, changes) -> None:
        if self._pending is None:
            return
        (self._config, self._planner), self._pending = self._pending, None
        names = ', '.join(p.name for p in changes)
        self.get_logger().info(
            f'parameters changed ({names}): the next move uses {self._planner.method} with '
            f'command_length {self._planner.command_length:.4f} s')
        self.publish_status()

    def parameter_refused(self, reason: str) -> None:
        """Log a refused parameter change, and report it in the status."""
        self._reject(reason)

    def destroy_node(self) -> None:
        """Destroy the node and its stream node."""
        self.stream_node.destroy_node()
        super().destroy_node()

    # -- status -----------------------------------------------------------------------

    def _reject(self, reason: str) -> None:
        self.get_logger().warn(reason)
        self._last_rejection = reason
        self.publish_status(DiagnosticStatus.WARN, reason)

    def publish_status(self, level: bytes = DiagnosticStatus.OK, message: str = '') -> None:
        """Publish the status now (it is also published on every change and every second)."""
        stream = self.stream
        moving, move, last = stream.moving, stream.move, stream.last_move
        planner = stream.planner or self._planner
        state = 'moving' if moving else 'idle'
        if not message:
            message = (f'moving to {move.end_position:g} m' if moving
                       else f'idle at {move.end_position:g} m')
        sp = self._last_setpoint
        values = {
            'state': state,
            'method': planner.method,
            'command_length': repr(float(planner.command_length)),
            'move_time': repr(last.duration if last is not None else 0.0),
            'goal': repr(move.end_position),
            'position': repr(sp.position),
            'time_from_start': repr(sp.time_from_start),
            'sample_rate': repr(self._config.sample_rate),
            'last_rejection': self._last_rejection,
        }
        self._status_pub.publish(DiagnosticStatus(
            level=level, name=self.get_fully_qualified_name(), message=message,
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))


def _error(message: str) -> int:
    # One line, whatever the message: a YAML error, for one, spans several.
    print('shaper_node: error: ' + ' '.join(line.strip() for line in message.splitlines()),
          file=sys.stderr)
    return 2


def _spin(executor) -> None:
    """Spin until shutdown; a signal's shutdown of the context is the normal end."""
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException, ShutdownException):
        pass
    except RuntimeError:
        # rclpy's RCLError from a callback that was publishing as a signal shut the
        # context down; anything else is a real failure.
        if executor.context.ok():
            raise


def _run() -> int:
    # The executors come first: one made after a signal has shut the context down fails
    # half-built, and its destructor then prints a traceback.
    stream_executor, executor = SingleThreadedExecutor(), SingleThreadedExecutor()
    stream_thread = threading.Thread(target=_spin, args=(stream_executor,),
                                     name='setpoint stream', daemon=True)
    node = None
    try:
        node = ShaperNode()
        # A design holds the GIL for up to a second; by default the stream's thread would
        # get it back only every 5 ms, a stall of several periods: switch within one.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.25 / node.config.sample_rate))
        # Two single-threaded executors, the stream's on a thread of its own: measured
        # faster than one multi-threaded executor with a callback group per side
        # (bench/bench_stream.py).
        stream_executor.add_node(node.stream_node)
        executor.add_node(node)
        stream_thread.start()
        _spin(executor)
    finally:
        stream_executor.shutdown()
        executor.shutdown()
        if stream_thread.is_alive():
            stream_thread.join()
        if node is not None:
            node.destroy_node()
    return 0


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit code (2 for bad parameters)."""
    argv = sys.argv if args is None else args
    if asks_for_help(argv[1:]):
        print(usage('shaper_node', SUMMARY, NODE_NAME, SHAPER_PARAMS, TOPICS))
        return 0
    try:
        # Read the parameter files first: a missing or malformed one then gives one
        # clear line instead of rcl's own "Failed to parse global arguments" as well.
        parse_ros_args(argv[1:], NODE_NAME)
        rclpy.init(args=argv)
    except ConfigError as exc:
        return _error(str(exc))
    except RuntimeError as exc:  # rclpy's RCLError: rcl refused the arguments
        return _error(str(exc).split(', at ')[0])
    try:
        return _run()
    except (ConfigError, DesignError) as exc:
        return _error(str(exc))
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0  # a signal before the executors spun
    except RuntimeError:
        # rclpy's RCLError from publishing (the first status, say) just as a signal shut
        # the context down; anything else is a real failure.
        if rclpy.ok():
            raise
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
