"""``shaper_xy_node``: x-y goals in, shaped setpoints of both axes out, at ``sample_rate``.

The two-axis form of :mod:`shaped_cmd_ros.nodes.shaper` (a gantry: bridge x, trolley y).
Its stream, clocks, QoS, stalls, ``/diagnostics``, parameter changes and exit are the
one-axis shaper's (:mod:`.streaming`); what differs is below.

Topics (relative names)
-----------------------
``goal_xy`` (geometry_msgs/Point, subscribed, reliable, keep last 10)
    Absolute target (x, y) [m]; z is ignored.
``setpoint`` (trajectory_msgs/JointTrajectoryPoint, published at ``sample_rate``)
    ``positions`` [x, y] [m], ``velocities`` [m/s], ``accelerations`` [m/s^2] and
    ``time_from_start`` (time since the current move began, 0 at rest); at rest too.
``joint_trajectory`` (trajectory_msgs/JointTrajectory, transient local, keep last 1)
    Each move: ``joint_names`` = ``joint_names``, stamp = the move's start, two entries
    per point at the union of both axes' point times
    (:func:`shaped_cmd_ros.trajectory.joint_points`), so the controller's quintic
    interpolation reproduces each axis as it does one axis. With a goal queued, the move
    in progress followed by the queued one; the queued move alone again when it starts.
``status`` (diagnostic_msgs/DiagnosticStatus, transient local, on change and every second)
    ``values``: ``state``, ``method``, ``command_length`` [s], ``move_time`` [s],
    ``goal`` ("[x, y]"), ``position`` ("[x, y]"), ``straight`` (``true`` when the moves
    are straight lines), ``queued`` (the waiting goal, empty if none), ``sample_rate``,
    ``stalls``, ``last_rejection``.
``/diagnostics``
    As the one-axis shaper's.

Methods
-------
``pic`` and ``wic``: with the same modes on both axes (no ``natural_frequencies_y``, or
the same ones), one shape for both and every move a straight line; with different modes,
both axes in step (they finish together, the path is no line). Any other method plans
each axis on its own (:class:`~shaped_cmd_ros.planners.xy.PerAxisPlanner`). The node
logs which at start-up.

Goals
-----
* While idle, a goal starts a move at once.
* A goal during a move is queued: it starts when the move in progress ends at rest, at
  that very instant. At most one goal waits; the latest replaces an earlier one. Why not
  retarget, as the one-axis shaper does: a straight move retargeted mid-way to another
  direction leaves the line, while at the end of a move both axes' modes are at rest and
  the next move is straight again (:mod:`shaped_cmd_ros.stream_xy`).
* A goal equal to where the machine stands (idle) or will stand (the end of the move in
  progress) changes nothing, and drops a queued goal.
* A goal that is not finite, lies outside ``position_limits`` ([x_min, x_max, y_min,
  y_max]), or whose move would pass outside them on either axis (exact extrema,
  :meth:`Move.extent`) is refused: one warning, the reason in ``last_rejection``; the
  motion goes on.

Parameters
----------
``XY_SHAPER_PARAMS`` of :mod:`shaped_cmd_ros.config`: the one-axis shaper's design
options for both axes, ``max_acceleration`` and ``max_velocity`` as [x, y] or one for
both, ``natural_frequencies_y`` and ``damping_ratios_y`` ([] = those of x),
``initial_position`` [x, y], ``position_limits``, ``joint_names``. A change at run time
is validated and designed (in the design process) before it is accepted, and applies
from the next move planned: a move in progress, or one queued, keeps its planner.

Exit
----
SIGINT and SIGTERM: goals are no longer taken, a queued goal is dropped, and the move in
progress ends at rest (at most one move); then the node exits with code 0.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point

from ..config import AXES, XY_SHAPER_PARAMS, XYShaperConfig
from ..planners import xy
from ..stream_xy import XYSetpoint, XYStream, end_point, rest_xy
from .params import Topic, read_config, usage
from .runner import run_node
from .streaming import GOAL_QOS, SHUTDOWN_TIMEOUT, StreamingNode

NODE_NAME = 'shaper_xy'
SUMMARY = 'Turns x-y goals into shaped setpoints of both axes, streamed at sample_rate.'
TOPICS = (
    Topic('goal_xy', 'geometry_msgs/msg/Point', 'subscribed',
          'absolute target (x, y) [m], z ignored; queued during a move'),
    Topic('setpoint', 'trajectory_msgs/msg/JointTrajectoryPoint', 'published',
          '[x, y] of p [m], v [m/s], a [m/s^2], time_from_start, at sample_rate'),
    Topic('joint_trajectory', 'trajectory_msgs/msg/JointTrajectory', 'published',
          'each move: stamp = its start, joint_names, both axes at every point'),
    Topic('status', 'diagnostic_msgs/msg/DiagnosticStatus', 'published',
          'state, method, command_length, move_time, goal, straight, stalls, ...'),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'published',
          'achieved rate, stalls, refusals, design failures; OK/WARN/ERROR, 1 Hz'),
)


def _limits(cfg: XYShaperConfig) -> tuple:
    """Return ((x_min, x_max), (y_min, y_max)) of the configuration, () for none."""
    return tuple(axis.position_limits for axis in cfg.axes)


def _shown(point) -> str:
    return repr([float(c) for c in point])


class ShaperXYNode(StreamingNode):
    """The ``shaper_xy`` node (see the module docstring for its interface).

    Parameters
    ----------
    clock : callable
        Monotonic seconds of the stream (``time.monotonic``); injectable for tests. With
        ``use_sim_time`` the node's ROS clock takes its place.
    planner : XYPlanner or PerAxisPlanner, optional
        The two-axis planner of exactly these parameters
        (:func:`shaped_cmd_ros.planners.xy.build`), designed already; by default the
        node designs it.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Attributes
    ----------
    stream : XYStream
        The motion being streamed.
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
        super().__init__(NODE_NAME, XY_SHAPER_PARAMS, **kwargs)
        self._config = cfg = read_config(self, XY_SHAPER_PARAMS, XYShaperConfig)
        self._planner = xy.from_config(cfg) if planner is None else planner
        start = tuple(axis.initial_position for axis in cfg.axes)
        period, steady = self._start_streaming(
            clock, cfg.x.sample_rate, lambda clock, period: XYStream(start, clock, period))
        self._last_setpoint = XYSetpoint(0.0, start, (0.0, 0.0), (0.0, 0.0))
        self._started_sent = 0  # moves started that joint_trajectory has carried
        self.subscription(Point, 'goal_xy', self._on_goal, GOAL_QOS)
        self._start_timers(period, steady)
        self.publish_status()
        self.publish_trajectory(fresh=True)  # the rest at initial_position
        pl = self._planner
        self.get_logger().info(
            f'{pl.method}: {self._kind(pl)}, command_length {pl.command_length:.4f} s, '
            f'{cfg.x.sample_rate:g} Hz, holding {_shown(start)} m'
            + (' (simulated time)' if self._sim else ''))

    @staticmethod
    def _kind(planner) -> str:
        if planner.straight:
            return 'straight lines (the same modes on both axes)'
        if isinstance(planner, xy.XYPlanner):
            return 'both axes in step (different modes: the path is no line)'
        return 'each axis planned on its own'

    # -- stream -----------------------------------------------------------------------

    def _on_stall(self) -> None:
        super()._on_stall()
        started = self.stream.started
        if started != self._started_sent:  # a queued move began: it alone, from its start
            self._started_sent = started
            self.debug('queued move started: %s m', _shown(end_point(self.stream.move)))
            self.publish_trajectory()
            self.publish_status()

    def trajectory_of(self, move, moving: bool):
        """Return the joint_trajectory of the motion (its rest when idle): moves, names, rate."""
        if not moving:
            move = rest_xy(end_point(move))
        return (move.x, move.y), self._config.joint_names, self._config.x.points_rate

    # -- goals ------------------------------------------------------------------------

    def _on_goal(self, msg: Point) -> None:
        goal, cfg = (msg.x, msg.y), self._config
        shown = _shown(goal)
        if self._refused_outright('goal_xy', list(goal), 'm', 'point'):
            return
        outside = [axis for axis, c, g in zip(AXES, cfg.axes, goal, strict=True)
                   if not c.within_limits(g)]
        if outside:
            self._refuse_goal(f'goal_xy {shown} m refused: outside position_limits '
                              f'{[x for c in cfg.axes for x in c.position_limits]} '
                              f'(axis {outside[0]})')
            return
        was_moving = self.stream.moving
        move, taken = self._planned(
            f'goal_xy {shown} m', lambda: self.stream.go(goal, self._planner, _limits(cfg)),
            was_moving)
        if not taken:
            return
        if move is None:
            self.debug('goal_xy %s m taken: nothing to do', shown)
            if was_moving:
                self.publish_trajectory()  # a queued goal may have been dropped
                self.publish_status()
            return
        queued = move is self.stream.queued
        if not queued:
            self._started_sent = self.stream.started
        self.get_logger().info(
            f"{'queued' if queued else 'moving'}: to {shown} m in {move.duration:.4f} s"
            + (' after the move in progress' if queued else ''))
        self.publish_trajectory()
        self.publish_status()

    # -- parameters -------------------------------------------------------------------

    def _design(self, values: dict):
        """Validate complete parameter values and design their planner (or raise).

        The motion from now on is the move in progress and the queued one.
        """
        cfg = XYShaperConfig.from_values(values, start_within_limits=False)
        return self._redesign(cfg, list(zip((f' on axis {a}' for a in AXES), cfg.axes,
                                            self._config.axes, self.stream.extent(),
                                            strict=True)), xy.from_config)

    # -- shutdown ---------------------------------------------------------------------

    def wind_down(self) -> float:
        """Stop taking goals, drop a queued one; return the longest wait [s] for rest."""
        self._closing = True
        dropped = self.stream.queued is not None
        move = self.stream.stop()
        if move is None:
            return 0.0
        self.get_logger().info(f'shutting down: the move to {_shown(end_point(move))} m ends'
                               f' at rest {move.duration:.3f} s after its start'
                               + (', the queued goal dropped' if dropped else ''))
        if dropped:
            self.publish_trajectory()
        return SHUTDOWN_TIMEOUT

    # -- status -----------------------------------------------------------------------

    def publish_status(self, level: bytes = DiagnosticStatus.OK, message: str = '') -> None:
        """Publish the status now (it is also published on every change and every second)."""
        queued = self.stream.queued
        goal = _shown(end_point(self.stream.move))
        self._publish_status_of(
            level, message, goal, goal, _shown(self._last_setpoint.position),
            queued='' if queued is None else _shown(end_point(queued)),
            straight='true' if (self.stream.planner or self._planner).straight else 'false')


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit code (2 for bad parameters)."""
    return run_node('shaper_xy_node', NODE_NAME, ShaperXYNode, args,
                    help_text=usage('shaper_xy_node', SUMMARY, NODE_NAME, XY_SHAPER_PARAMS,
                                    TOPICS))


if __name__ == '__main__':
    sys.exit(main())
