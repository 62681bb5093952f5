"""``shaper_node``: goal positions in, shaped setpoints out, streamed at ``sample_rate``.

Topics (relative names, so namespaces and remapping apply)
-----------------------------------------------------------
``goal`` (std_msgs/Float64, subscribed)
    Absolute target position [m].
``setpoint`` (trajectory_msgs/JointTrajectoryPoint, published at ``sample_rate``)
    ``positions[0]`` [m], ``velocities[0]`` [m/s], ``accelerations[0]`` [m/s^2] and
    ``time_from_start``, the time since the current move began (0 at rest). At rest the
    node keeps streaming the held position with zero velocity and acceleration.
``joint_trajectory`` (trajectory_msgs/JointTrajectory, published per move)
    Every move as ros2_control's joint_trajectory_controller takes it: at start-up the
    rest at ``initial_position``, then each planned, retargeted or stopped move, and the
    current move again whenever a stall of the stream shifts its time base.
    ``header.stamp`` is the move's start (its t = 0) on the node's ROS clock,
    ``joint_names`` is ``[joint_name]``, the points are :func:`shaped_cmd_ros.trajectory.
    points` of the whole move at ``trajectory_rate`` (``sample_rate`` if 0): every
    segment end, points at that rate inside shaped segments only, each with position,
    velocity, acceleration and ``time_from_start``; the controller's quintic
    interpolation reproduces the move (to 1e-6 m at 20 Hz on the quintuple rig,
    test_trajectory.py). A retarget keeps the stamp: its points up to the switch are the
    old move's.
``status`` (diagnostic_msgs/DiagnosticStatus, published on every change and every second)
    ``values``: ``state`` (``idle`` or ``moving``), ``method``, ``command_length`` [s],
    ``move_time`` [s] (of the current move, or of the last one when idle), ``goal`` [m],
    ``position`` [m], ``time_from_start`` [s], ``sample_rate`` [Hz], ``stalls`` (of the
    stream so far), ``last_rejection`` (the reason the latest goal or parameter change
    was refused, empty if none).
``/diagnostics`` (diagnostic_msgs/DiagnosticArray, published every second)
    The diagnostic_updater convention: one status named ``<node name>: setpoint
    stream``, ``hardware_id`` the node's fully qualified name; ``values`` the achieved
    rate over the last second of the stream's clock against ``sample_rate``, the state,
    the stalls and the time the moves were shifted by for them, goals refused and design
    failures of the period. Level OK; WARN when the achieved rate fell below 99 % of
    ``sample_rate`` or a goal was refused during the period; ERROR when a design failed
    during it (a goal's planning, or a parameter change's design)
    (:func:`shaped_cmd_ros.health.stream_report`).

QoS
---
Every publisher and subscription takes rclpy's QoS overrides (history, depth,
reliability) at start-up, for instance ``--ros-args -p
qos_overrides./setpoint.publisher.reliability:=best_effort``; the overrides are read-only
parameters of the node (``ros2 param get``). The defaults:

* ``setpoint``: reliable, keep last 10. A reliable publisher serves reliable and
  best-effort subscribers alike, while a best-effort one leaves every reliable
  subscriber (rclpy's and rclcpp's default) without a single message, warned only as an
  incompatible QoS. A consumer of the stream that wants the freshest sample only
  subscribes best effort, keep last 1, as ``plant_node`` does: no retransmission holds
  newer samples back behind a lost one, and no queue of stale ones builds up.
* ``joint_trajectory``: reliable, transient local, keep last 1: every message is a whole
  move that replaces the one before, and a subscriber that starts late (a controller,
  the plant) still gets the current one.
* ``status``: reliable, transient local, keep last 1, for the same reason.
* ``goal``: reliable, keep last 10: a command must not be lost.
* ``/diagnostics``: reliable, keep last 10, as diagnostic_updater publishes.

Timing
------
The stream is a timer of period ``1 / sample_rate`` on the steady clock, or with
``use_sim_time`` (read at start-up) on the node's ROS clock, which then follows
``/clock``: the stream's timer and the moves' time are simulated time, and the stream
stands still while ``/clock`` does. Stamps (``joint_trajectory``, ``/diagnostics``) are
on the node's ROS clock in either case. Each tick
publishes the exact value of the move at the tick's own time, read from a monotonic clock:
``Move.at(now - move_start)``, with the time rounded to the nanoseconds that
``time_from_start`` carries. A late tick therefore publishes the sample for its own time,
never a stale one and never a burst, and timer jitter moves the sample instants but never
stretches or distorts the move. The rcl timer keeps its phase (its due times stay whole
periods from its start however late a callback runs), so lateness never accumulates into
a lower rate; only a tick more than a whole period late is lost. The timer sits on a
hidden node of its own (``_shaper_stream``) that ``main`` spins on a thread of its own, so
that planning a goal on the main thread never holds it up; a design (a parameter change,
seconds for a band design) runs in a design process of its own
(:class:`~shaped_cmd_ros.worker.DesignWorker`), where it cannot hold the interpreter lock
that the stream's thread needs. A stall of the stream itself (more than
:data:`~shaped_cmd_ros.timebase.STALL_PERIODS` periods between samples) pauses the move
instead of jumping: see :meth:`~shaped_cmd_ros.stream.Stream.sample`.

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

With ``--ros-args --log-level debug`` (or ``--log-level shaper:=debug``) the node logs its
decisions at debug level: each goal taken, the move planned (its method, duration and
end) or the retarget (the time it switches from the move in progress), each stop, each
accepted parameter change with its values, and each time the moves are re-sent after a
stall. The per-sample timer never logs.

Operator assist
---------------
``velocity_command`` (std_msgs/Float64, subscribed) asks for a cruise velocity [m/s],
clamped to +-``max_velocity`` (the design's cruise velocity for the PIC and WIC); 0 is a
stop. Each request is one velocity change of the configured method from the first
instant the design modes are at rest (PIC/WIC: at once in a cruise, else at the end of
the shaped segment in progress; the impulse shapers: at the end of their staircase, or
of the rest-to-rest move in progress; Ruckig: at once), then a cruise; the latest
request replaces any queued change. With ``position_limits`` the cruise ends where the
method's stop must begin to come to rest exactly at the limit ahead, so the machine stops
there by itself. A goal during the assist plans from the cruise (TORB-like methods stop
first); a request during a goal move takes over. With no request for
``velocity_timeout`` seconds (0: never) the assist gets a shaped stop (checked every
:data:`VELOCITY_CHECK_PERIOD`). See :mod:`shaped_cmd_ros.planners.assist`.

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
2. SIGINT and SIGTERM stop the machine before the node exits with code 0: goals are no
longer taken, the move in progress gets the earliest stop its method allows (PIC, WIC: a
shaped stop once the modes are at rest, at most two command lengths; Ruckig: braking
within the limits; TORB and the impulse shapers: the rest-to-rest move in progress ends,
any queued goal dropped), and the stream runs until the machine is at rest, at most
:data:`SHUTDOWN_TIMEOUT` seconds. A second signal ends the node at once.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Float64

from ..config import SHAPER_PARAMS, ShaperConfig
from ..move import Move
from ..planners import make_planner
from ..stream import VELOCITY_CHECK_PERIOD, Setpoint, Stream, switch_time
from .params import Topic, read_config, usage
from .runner import run_node
from .streaming import GOAL_QOS, SHUTDOWN_TIMEOUT, StreamingNode

NODE_NAME = 'shaper'
SUMMARY = 'Turns goal positions into shaped setpoints, streamed at sample_rate.'
TOPICS = (
    Topic('goal', 'std_msgs/msg/Float64', 'subscribed', 'absolute target position [m]'),
    Topic('velocity_command', 'std_msgs/msg/Float64', 'subscribed',
          'operator-assist velocity request [m/s]'),
    Topic('setpoint', 'trajectory_msgs/msg/JointTrajectoryPoint', 'published',
          'p [m], v [m/s], a [m/s^2], time_from_start, at sample_rate (at rest too)'),
    Topic('joint_trajectory', 'trajectory_msgs/msg/JointTrajectory', 'published',
          'each move: stamp = its start, [joint_name], points at trajectory_rate'),
    Topic('status', 'diagnostic_msgs/msg/DiagnosticStatus', 'published',
          'state, method, command_length, move_time, goal, stalls, last_rejection, ...'),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'published',
          'achieved rate, stalls, refusals, design failures; OK/WARN/ERROR, 1 Hz'),
)


class ShaperNode(StreamingNode):
    """The ``shaper`` node (see the module docstring for its interface).

    Spin the node and its :attr:`stream_node` in two executors on two threads, as
    :func:`main` does (:func:`.runner.run_node` spins the ``threaded_nodes``); the stream
    node only carries the setpoint timer.

    Parameters
    ----------
    clock : callable
        Monotonic seconds of the stream (``time.monotonic``); injectable for tests. With
        ``use_sim_time`` the node's ROS clock takes its place.
    planner : Planner, optional
        The planner of exactly these parameters, designed already (the harness designs
        each once); by default the node designs it.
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

    def __init__(self, *, clock: Callable[[], float] = time.monotonic, planner=None,
                 **kwargs):
        super().__init__(NODE_NAME, SHAPER_PARAMS, **kwargs)
        self._config = read_config(self, SHAPER_PARAMS, ShaperConfig)
        self._planner = make_planner(self._config) if planner is None else planner
        period, steady = self._start_streaming(
            clock, self._config.sample_rate,
            lambda clock, period: Stream(self._config.initial_position, clock, period))
        self._last_setpoint = Setpoint(0.0, self._config.initial_position, 0.0, 0.0)
        self.subscription(Float64, 'goal', self._on_goal, GOAL_QOS)
        self.subscription(Float64, 'velocity_command', self._on_velocity, GOAL_QOS)
        self._start_timers(period, steady)
        self.create_timer(VELOCITY_CHECK_PERIOD, self._on_velocity_check, clock=steady)
        self.publish_status()
        self.publish_trajectory(fresh=True)  # the rest at initial_position
        self.get_logger().info(
            f'{self._planner.method} with command_length {self._planner.command_length:.4f} s, '
            f'{self._config.sample_rate:g} Hz, holding {self._config.initial_position:g} m'
            + (' (simulated time)' if self._sim else ''))

    # -- stream -----------------------------------------------------------------------

    def trajectory_of(self, move: Move, moving: bool):
        """Return the joint_trajectory of the move (its rest when idle): moves, names, rate."""
        if not moving:
            move = Move.rest(move.end_position)
        return (move,), (self._config.joint_name,), self._config.points_rate

    # -- goals ------------------------------------------------------------------------

    def _on_goal(self, msg: Float64) -> None:
        goal, cfg = msg.data, self._config
        if self._refused_outright('goal', goal, 'm', 'position'):
            return
        if not cfg.within_limits(goal):
            self._refuse_goal(f'goal {goal!r} m refused: outside position_limits '
                              f'{list(cfg.position_limits)}')
            return
        old, _, was_moving = self.stream.current()
        move, taken = self._planned(
            f'goal {goal!r} m', lambda: self.stream.go(goal, self._planner, cfg.position_limits),
            was_moving)
        if not taken:
            return
        if move is None:
            self.debug('goal %r m taken: nothing to do', goal)
            return
        if was_moving:
            self.debug('goal %r m taken: retargeted, switching at t = %.6f s of the move '
                       'from the move in progress, at rest at %r m at t = %.6f s', goal,
                       switch_time(old, move), move.end_position, move.duration)
        else:
            self.debug('goal %r m taken: %s move from %r m to %r m, %.6f s', goal,
                       self.stream.planner.method, old.end_position, move.end_position,
                       move.duration)
        self.get_logger().info(
            f"{'retargeted' if was_moving else 'moving'} to {goal:g} m "
            f'(move time {move.duration:.4f} s from the start of the move)')
        self.publish_trajectory()
        self.publish_status()

    # -- operator assist --------------------------------------------------------------

    def _on_velocity(self, msg: Float64) -> None:
        velocity = msg.data
        if self._refused_outright('velocity_command', velocity, 'm/s', 'velocity'):
            return
        was_moving = self.stream.moving
        move, _ = self._planned(
            f'velocity_command {velocity!r} m/s',
            lambda: self.stream.velocity(velocity, self._planner, self._config.position_limits),
            was_moving)
        if move is None:
            return
        self.debug('velocity_command %r m/s taken: the move now ends at %r m, %r m/s, '
                   't = %.6f s', velocity, move.end_position, move.end_velocity, move.duration)
        self.publish_trajectory()
        if not was_moving:  # requests come often: log only a start
            self.get_logger().info(f'operator assist: {velocity:g} m/s')
            self.publish_status()

    def _on_velocity_check(self) -> None:
        if self.stream.expire(self._config.velocity_timeout) is not None:
            self.get_logger().info(f'no velocity_command for {self._config.velocity_timeout:g}'
                                   ' s: stopping')
            self.publish_trajectory()
            self.publish_status()

    # -- parameters -------------------------------------------------------------------

    def _design(self, values: dict):
        """Validate complete parameter values and design their planner (or raise)."""
        cfg = ShaperConfig.from_values(values, start_within_limits=False)
        return self._redesign(cfg, [('', cfg, self._config, self.stream.extent())],
                              make_planner)

    # -- shutdown ---------------------------------------------------------------------

    def wind_down(self) -> float:
        """Stop taking goals and bring the motion to rest; return the longest wait [s]."""
        self._closing = True
        old = self.stream.move
        move = self.stream.stop()
        if move is None:
            return 0.0
        self.debug('stop: switching at t = %.6f s of the move, at rest at %r m at t = %.6f s',
                   switch_time(old, move), move.end_position, move.duration)
        self.get_logger().info(f'shutting down: stopping at {move.end_position!r} m, at rest '
                               f'{move.duration:.3f} s after the start of the move')
        self.publish_trajectory()
        return SHUTDOWN_TIMEOUT

    # -- status -----------------------------------------------------------------------

    def publish_status(self, level: bytes = DiagnosticStatus.OK, message: str = '') -> None:
        """Publish the status now (it is also published on every change and every second)."""
        goal = self.stream.move.end_position
        self._publish_status_of(level, message, repr(goal), f'{goal:g}',
                                repr(self._last_setpoint.position))


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit code (2 for bad parameters)."""
    return run_node('shaper_node', NODE_NAME, ShaperNode, args,
                    help_text=usage('shaper_node', SUMMARY, NODE_NAME, SHAPER_PARAMS, TOPICS))


if __name__ == '__main__':
    sys.exit(main())
