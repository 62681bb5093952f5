"""What the one-axis and the two-axis shaper nodes share: a setpoint stream as a node.

The clocks (steady, or the ROS clock with ``use_sim_time``), the stream's timer on a
hidden node of its own, the default QoS of the topics, ``joint_trajectory`` messages
with their stamps on the ROS clock, ``status`` and ``/diagnostics``, refusals, the
design of a parameter change in the design process and its acceptance. The interface
they make is described in :mod:`shaped_cmd_ros.nodes.shaper`; the two-axis node differs
in its goals and messages only (:mod:`shaped_cmd_ros.nodes.shaper_xy`).
"""

from __future__ import annotations

import math
import threading

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .. import health, trajectory
from ..config import ConfigError
from ..design import DesignError
from ..move import PlanningError
from ..stream import GoalRejected
from ..worker import DesignWorker
from .params import TableNode, validate_changes

#: Longest time [s] that a signal leaves the stream running to bring the machine to rest.
SHUTDOWN_TIMEOUT = 30.0
#: Period of the status published when nothing changes, and of /diagnostics [s].
STATUS_PERIOD = 1.0
#: Longest time [s] from a stall of the stream to the move re-sent with its new start.
STALL_POLL = 0.05
#: The default QoS of each topic (see :mod:`.shaper`); the overrides start here.
SETPOINT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
TRAJECTORY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
STATUS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
GOAL_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def duration_msg(seconds: float) -> Duration:
    """Return ``seconds`` as a Duration, rounded to the nanosecond."""
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    return Duration(sec=int(sec), nanosec=int(nanosec))


def trajectory_message(moves, stamp_ns: int, joint_names, rate: float,
                       clock_type=ClockType.ROS_TIME) -> JointTrajectory:
    """Return one move per joint as a JointTrajectory that starts at ``stamp_ns`` [ns].

    The points are :func:`shaped_cmd_ros.trajectory.joint_points` at ``rate`` [Hz]:
    each point has one entry per joint, in the order of ``joint_names``.
    """
    t, p, v, a = (x.tolist() for x in trajectory.joint_points(moves, rate))
    msg = JointTrajectory(joint_names=list(joint_names))
    msg.header.stamp = Time(nanoseconds=stamp_ns, clock_type=clock_type).to_msg()
    msg.points = [JointTrajectoryPoint(positions=pk, velocities=vk, accelerations=ak,
                                       time_from_start=duration_msg(tk))
                  for tk, pk, vk, ak in zip(t, p, v, a, strict=True)]
    return msg


class StreamingNode(TableNode):
    """A :class:`.TableNode` that streams setpoints of a stream object at a sample rate.

    A subclass calls :meth:`_start_streaming` with its stream's factory, then
    :meth:`_start_timers` once its publishers and subscriptions exist, and provides
    ``_config``, ``_planner``, ``_design(values)``, :meth:`publish_status`,
    ``trajectory_of(move, moving)`` (the moves of the joints, their names and the points'
    rate [Hz] of a ``joint_trajectory``) and ``_last_setpoint``. The stream has ``moving``,
    ``move``, ``planner``, ``last_move``, ``stalls``, ``stalled_time``, ``current()`` (move,
    start, moving) and ``sample()`` (a setpoint whose values are numbers, or tuples of one
    per axis, and whether it ended the motion).
    """

    def _start_streaming(self, clock, sample_rate: float, make_stream):
        """Set up the clocks, the bookkeeping and the stream ``make_stream(clock, period)``.

        Returns
        -------
        tuple
            (period [s], the steady clock of the node's own timers).
        """
        self._pending = None  # (config, planner) validated, waiting for rclpy to store it
        self._last_rejection = ''
        self._closing = False  # a signal came: no more goals
        #: Set by a signal (:mod:`.runner`): a design in progress gives up.
        self.interrupt = threading.Event()
        # Run-time designs go to a process of their own: none can stall the stream.
        self._worker = DesignWorker(self.interrupt)
        self._sample_rate = sample_rate
        period = 1.0 / sample_rate
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._sim = self.uses_sim_time()
        if self._sim:
            # Simulated seconds from the ROS time at start-up, so that the float keeps
            # nanoseconds whatever the epoch of /clock.
            ros, self._epoch = self.get_clock(), self.get_clock().now().nanoseconds
            clock = lambda: (ros.now().nanoseconds - self._epoch) * 1e-9  # noqa: E731
        self._stream_clock = clock
        self.stream = make_stream(clock, period)
        # Bookkeeping of /diagnostics: samples published (the stream thread adds), goals
        # refused and designs failed (the main thread).
        self._ticks = 0
        self._refused_goals = 0
        self._design_failures = 0
        self._design_failure = ''
        self._deltas = health.Deltas(clock())
        self._setpoint_pub = self.publisher(JointTrajectoryPoint, 'setpoint', SETPOINT_QOS)
        self._trajectory_pub = self.publisher(JointTrajectory, 'joint_trajectory',
                                              TRAJECTORY_QOS)
        # Transient local: a monitor that starts late still gets the latest status.
        self._status_pub = self.publisher(DiagnosticStatus, 'status', STATUS_QOS)
        self._diagnostics_pub = self.publisher(DiagnosticArray, '/diagnostics',
                                               DIAGNOSTICS_QOS)
        self._offset = None  # ROS clock minus stream clock [ns] of the current moves
        return period, steady

    def _start_timers(self, period: float, steady) -> None:
        """Start the stream's timer on its own node, the status and stall timers."""
        # A stall of the stream (its stalls grew) shifts the move's start: the move is
        # sent again from the main thread, which looks for one every STALL_POLL (a guard
        # condition would be immediate, but the events executor takes none).
        self._stalls_sent = 0
        # The stream's timer lives on a hidden node of its own, spun by an executor on a
        # thread of its own (see main), so that a design in a parameter or goal callback
        # never holds it up. It publishes through this node's publisher: topic names,
        # namespace and remapping are this node's. Global arguments are not applied to it,
        # so that a node-name remap (-r __node:=...) renames this node only.
        self.stream_node = Node(f'_{self.get_name()}_stream', namespace=self.get_namespace(),
                                context=self.context, use_global_arguments=False,
                                start_parameter_services=False, enable_rosout=False)
        self.stream_node.create_timer(period, self._on_tick,
                                      clock=self.get_clock() if self._sim else steady)
        self.threaded_nodes = (self.stream_node,)
        self.create_timer(STATUS_PERIOD, self._on_status_timer, clock=steady)
        self.create_timer(STALL_POLL, self._on_stall, clock=steady)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

    @property
    def config(self):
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

    def _on_stall(self) -> None:
        if self.stream.stalls == self._stalls_sent:
            return
        self._stalls_sent = self.stream.stalls
        move, start, moving = self.stream.current()
        if moving:
            self.debug('stall of the stream (%d so far, %.3f s in all): move re-sent from '
                       '%.6f s', self.stream.stalls, self.stream.stalled_time, start)
            self.publish_trajectory()

    def _read_offset(self) -> None:
        """Read the ROS clock against the stream clock [ns], for the stamps."""
        self._offset = self.get_clock().now().nanoseconds - round(self._stream_clock() * 1e9)

    def publish_trajectory(self, fresh: bool = False) -> None:
        """Publish the current move (the rest held when idle) on ``joint_trajectory``.

        The stream clock's times go to the ROS clock by an offset read when a move
        starts from rest (or here, when ``fresh``), so that a retarget, a stop or a stall
        of that move keeps its stamp or shifts it by exactly the stall.
        """
        move, start, moving = self.stream.current()
        if not moving:
            start = self._stream_clock()
        moves, names, rate = self.trajectory_of(move, moving)
        msg = trajectory_message(moves, 0, names, rate, self.get_clock().clock_type)
        if fresh:
            self._read_offset()
        offset = self._epoch if self._sim else self._offset
        msg.header.stamp = Time(nanoseconds=offset + round(start * 1e9),
                                clock_type=self.get_clock().clock_type).to_msg()
        self._trajectory_pub.publish(msg)

    # -- parameters -------------------------------------------------------------------

    def _on_set_parameters(self, changes):
        checked = validate_changes(self, self._table, changes, self._design,
                                   errors=(ValueError, ArithmeticError))
        self._pending = checked.built
        return checked.result

    def _on_parameters_set(self, changes) -> None:
        if self._pending is None:
            return
        (self._config, self._planner), self._pending = self._pending, None
        names = ', '.join(p.name for p in changes)
        self.debug('parameters set: %s', ', '.join(f'{p.name} = {p.value!r}' for p in changes))
        self.get_logger().info(
            f'parameters changed ({names}): the next move uses {self._planner.method} with '
            f'command_length {self._planner.command_length:.4f} s')
        self.publish_status()

    def parameter_refused(self, reason: str) -> None:
        """Log a refused parameter change, and report it in the status."""
        self._reject(reason)

    # -- shutdown ---------------------------------------------------------------------

    @property
    def at_rest(self) -> bool:
        """Return True when no move is in progress."""
        return not self.stream.moving

    def destroy_node(self) -> None:
        """Destroy the node and its stream node, and end the design process."""
        self._worker.close()
        self.stream_node.destroy_node()
        super().destroy_node()

    # -- status -----------------------------------------------------------------------

    def _reject(self, reason: str) -> None:
        self.get_logger().warn(reason)
        self._last_rejection = reason
        self.publish_status(DiagnosticStatus.WARN, reason)

    def _refused_outright(self, what: str, value, unit: str, quantity: str) -> bool:
        """Refuse a goal or request while closing, or not finite; True if so.

        ``value`` is a number, or a sequence of numbers (a point) that must all be finite.
        """
        numbers = value if isinstance(value, (list, tuple)) else (value,)
        if self._closing:
            self._refuse_goal(f'{what} {value!r} {unit} refused: shutting down')
        elif not all(math.isfinite(x) for x in numbers):
            self._refuse_goal(f'{what} {value} refused: not a finite {quantity}')
        else:
            return False
        return True

    def _planned(self, what: str, plan, was_moving: bool):
        """Return ``plan()``, the stream's new move (None: no change), and True; or refuse.

        The refusal of ``what`` (``goal 0.5 m``) names the reason: a design that cannot
        be met, a motion that would leave the limits, or a planner's error (a defect:
        the motion in progress goes on); the pair is then (None, False). A move started
        from rest reads the clocks' offset at once, before anything takes time.
        """
        try:
            move = plan()
        except DesignError as exc:
            self._refuse_goal(f'{what} refused: {exc}', design=True)
        except GoalRejected as exc:
            self._refuse_goal(f'{what} refused: {exc}', design='design failure' in str(exc))
        except (PlanningError, ValueError, ArithmeticError) as exc:
            self._refuse_goal(f'{what} refused: planning failed: {exc}', design=True)
        else:
            if not was_moving and move is not None:
                self._read_offset()
            return move, True
        return None, False

    def _redesign(self, cfg, axes, build):
        """Return ``(cfg, planner)`` for a validated configuration, or raise.

        ``axes`` pairs each axis's new and accepted one-axis configurations with a label
        (`` on axis x``, or empty) and the extent (low, high) [m] of the motion from now
        on: new position limits must hold it, not ``initial_position`` (the node may
        long have left it). A change of what no design depends on keeps the planner;
        anything else is designed by ``build`` in the design process.
        """
        if cfg == self._config:
            return cfg, self._planner
        for label, new, old, (low, high) in axes:
            if new.position_limits and new.position_limits != old.position_limits and \
                    not (new.within_limits(low) and new.within_limits(high)):
                raise ConfigError('position_limits', f'the motion in progress spans '
                                  f'[{low!r}, {high!r}] m{label}, outside '
                                  f'{list(new.position_limits)}')
        if all(old.same_planner(new) for _, new, old, _ in axes):
            return cfg, self._planner  # joint names, trajectory_rate: no design needed
        try:
            return cfg, self._worker.design(cfg, build=build)
        except DesignError as exc:
            self._design_failed(str(exc))
            raise

    def _refuse_goal(self, reason: str, design: bool = False) -> None:
        self._refused_goals += 1
        if design:
            self._design_failed(reason)
        self._reject(reason)

    def _design_failed(self, reason: str) -> None:
        self._design_failures += 1
        self._design_failure = reason

    def _on_status_timer(self) -> None:
        self.publish_status()
        self.publish_diagnostics()

    def publish_diagnostics(self) -> DiagnosticArray:
        """Publish the report of the period since the previous one; return it."""
        stream = self.stream
        elapsed, d = self._deltas(self._stream_clock(), ticks=self._ticks,
                                  refused=self._refused_goals, failed=self._design_failures)
        rate = health.per_second(d['ticks'], elapsed)
        report = health.stream_report(rate, self._sample_rate, d['refused'],
                                      self._design_failure if d['failed'] else '')
        values = {
            'state': 'moving' if stream.moving else 'idle',
            'sample_rate': repr(self._sample_rate),
            'achieved_rate': '' if rate is None else f'{rate:.3f}',
            'samples': str(d['ticks']),
            'period': f'{elapsed:.6f}',
            'stalls': str(stream.stalls),
            'stalled_time': repr(stream.stalled_time),
            'goals_refused': str(d['refused']),
            'design_failures': str(d['failed']),
            'method': (stream.planner or self._planner).method,
        }
        msg = DiagnosticArray(status=[DiagnosticStatus(
            level=bytes([report.level]), name=f'{self.get_name()}: setpoint stream',
            message=report.message, hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(msg)
        return msg

    def _publish_status_of(self, level: bytes, message: str, goal: str, shown: str,
                           position: str, **extra: str) -> None:
        """Publish the status: the values every shaper reports, then ``extra``.

        ``goal`` and ``position`` are the values' texts, ``shown`` the goal as the
        default message (``moving to ...``, ``idle at ...``) writes it.
        """
        stream = self.stream
        planner = stream.planner or self._planner
        last = stream.last_move
        if not message:
            message = f'moving to {shown} m' if stream.moving else f'idle at {shown} m'
        values = {
            'state': 'moving' if stream.moving else 'idle',
            'method': planner.method,
            'command_length': repr(float(planner.command_length)),
            'move_time': repr(last.duration if last is not None else 0.0),
            'goal': goal,
            'position': position,
            'time_from_start': repr(self._last_setpoint.time_from_start),
            **extra,
            'sample_rate': repr(self._sample_rate),
            'stalls': str(stream.stalls),
            'last_rejection': self._last_rejection,
        }
        self._status_pub.publish(DiagnosticStatus(
            level=level, name=self.get_fully_qualified_name(), message=message,
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))

    def _on_tick(self) -> None:
        sp, ended = self.stream.sample()
        self._last_setpoint = sp
        self._setpoint_pub.publish(JointTrajectoryPoint(
            positions=_entries(sp.position), velocities=_entries(sp.velocity),
            accelerations=_entries(sp.acceleration),
            time_from_start=duration_msg(sp.time_from_start)))
        self._ticks += 1
        if ended:
            self.publish_status()


def _entries(value) -> list:
    """Return a setpoint's value as the message's list: one entry per axis."""
    return list(value) if isinstance(value, tuple) else [value]
