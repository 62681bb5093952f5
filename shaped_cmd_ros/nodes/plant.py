"""``plant_node``: the simulated plant, a nonlinear multiple pendulum under a trolley.

The node only translates: parameters into a :class:`~shaped_cmd_ros.plant.xy.Gantry`
(the pendulum and its trolley drive, ``drive: ideal`` or ``servo``, on each axis),
``setpoint`` messages into its references, and the integrated states into
``joint_states``. The numerics are :meth:`~shaped_cmd_ros.plant.drive.Plant.step`.

Axes
    ``axes: 1`` (the default): a trolley on x, the planar pendulum (Eq. 22). ``axes: 2``:
    an x-y trolley, simulated as two planar pendulums, the swing phi in the x-z plane
    driven by the x axis and the swing psi in the y-z plane driven by y: exact to first
    order in the angles (the spherical pendulum's coupling terms are of third order, see
    :mod:`shaped_cmd_ros.plant.xy`, tested there by a numerical linearisation). Both axes
    have the same pendulum and the same drive parameters (``drive``, ``trolley_mass``,
    ``drive_bandwidth`` ...); a real gantry's bridge and trolley differ in mass and servo,
    which this plant does not model. Each axis is stepped with its own reference; the
    timing, the extrapolation, the timeout and the trajectory sampling below are one code
    for any number of axes, and with one axis the node is the one-axis plant exactly.

Timing
    The plant advances by monotonic time (``time.monotonic``, or the clock given to the
    node), or with ``use_sim_time`` (read at start-up) by the node's ROS clock, which
    then follows ``/clock``; not by timer callbacks: every timer callback integrates as
    many fixed steps of 1 / ``rate`` as have elapsed since the first one, so a late
    callback is caught up and the simulated time keeps pace with the clock. A callback
    never integrates more than :data:`MAX_CATCH_UP` seconds of steps (input
    ``setpoint``): after a longer stall (an overloaded machine, a debugger) the
    simulation pauses for the excess instead of integrating a long burst on a stale
    input. With input ``trajectory`` the input of every step is known, so a callback
    catches up exactly on up to :data:`MAX_TRAJECTORY_CATCH_UP` seconds, and a stall of
    the plant shorter than that changes nothing of the motion (a pause would skip that
    part of the trajectory: the trolley jumps ahead and the load swings). Such stalls
    are warned about at most once per :data:`STALL_REPORT_PERIOD` with their count,
    total and longest since the previous warning (a busy shared machine stalls a 1 kHz
    Python callback every few seconds, at rest too), and counted in ``/diagnostics``.

Input ``setpoint`` (the default)
    Every step takes the latest setpoint received before the step is integrated
    (``positions[0]``, ``velocities[0]``, ``accelerations[0]``; with ``axes: 2`` entries
    0 and 1, [x, y], each axis extrapolated on its own), extrapolated at its own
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
    value (with ``axes: 2``: fewer than two entries in a field) are ignored (warning at
    most once a second). From the first step that starts
    :data:`SETPOINT_TIMEOUT` after the last valid setpoint the reference's acceleration is
    zero, so it coasts at the velocity it had then: one warning, and one info when
    setpoints resume. Before the first setpoint the reference is at rest at
    ``initial_position`` (and ``initial_position_y``). The subscription is best effort,
    keep last 1: only the newest setpoint counts, so no retransmission may hold it back
    behind a lost one.

Input ``trajectory``
    The plant follows the latest ``joint_trajectory`` (trajectory_msgs/JointTrajectory,
    one joint whatever its name, every point with a finite position, velocity and
    acceleration, strictly increasing ``time_from_start``; with ``axes: 2`` two joints,
    the first x and the second y whatever their names, two entries in each field of
    every point), sampled on the plant's own clock: the reference of each axis at the
    start of every step is the trajectory's quintic spline of that joint
    (:func:`shaped_cmd_ros.trajectory.quintic_sample`, the interpolation of ros2_control's
    joint_trajectory_controller) at the step's own time, ``header.stamp`` being the
    trajectory's start on the node's ROS clock (0: its arrival), so no delivery delay or
    jitter turns into an error of the acceleration. Before the start the reference holds
    the first point, after the end the last one. A newer trajectory replaces the one
    before from its arrival; a retarget of the shaper keeps the start and the points up to
    its switch, so the reference continues without a seam. The subscription is reliable
    and transient local, keep last 1, so a plant that starts late gets the current move.
    An invalid trajectory is ignored (warning at most once a second).

Published state
    ``joint_states`` after every step, so at ``rate`` on average and as a complete record
    even when a late callback catches up several steps at once: name ``trolley``,
    ``theta_1`` ... ``theta_N`` (top to bottom), position [m, rad], velocity [m/s, rad/s].
    With ``axes: 2``: ``trolley_x``, ``trolley_y``, ``theta_x_1`` ... ``theta_x_N`` (cable
    k's swing in the x-z plane, positive towards +x), ``theta_y_1`` ... ``theta_y_N``
    (in the y-z plane, positive towards +y), top to bottom
    (:func:`shaped_cmd_ros.plant.xy.joint_names`).
    ``header.stamp`` is the node-clock time that the state simulates (the end of its step,
    on the grid of 1 / ``rate`` from the first callback), not the time of publication.
    The names are the plant's own, whatever the shaper's ``joint_name`` (or
    ``joint_names``), which names the joints for ros2_control: the plant's joint states
    keep the contract's names.

Diagnostics
    ``/diagnostics`` every second, the diagnostic_updater convention: one status named
    ``<node name>: simulation``, ``hardware_id`` the node's fully qualified name, with the
    real-time factor of the period (simulated time over clock time), the steps and stalls
    of the period and in all, the steps dropped, the input; WARN for a stall in the period
    (or a real-time factor below 0.99) and for setpoints that timed out
    (:func:`shaped_cmd_ros.health.simulation_report`).

QoS
    Every publisher and subscription takes rclpy's QoS overrides (history, depth,
    reliability), ``-p qos_overrides./setpoint.subscription.reliability:=reliable`` for
    one; ``joint_states`` is reliable, keep last twice a catch-up burst.

Debug
    ``--log-level plant:=debug`` logs each trajectory taken (points, duration, start).

Exit
    A bad parameter file or value gives one error line and exit code 2; SIGINT and
    SIGTERM end the node with exit code 0 after its last callback.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .. import health
from ..config import PLANT_PARAMS, PlantConfig
from ..plant.drive import Reference, plant_from_config
from ..plant.xy import Gantry
from ..trajectory import quintic_sample
from .params import TableNode, Topic, read_config, usage
from .runner import run_node

NODE_NAME = 'plant'
SUMMARY = 'The simulated plant: a nonlinear multiple pendulum hanging from a trolley.'
TOPICS = (
    Topic('setpoint', 'trajectory_msgs/msg/JointTrajectoryPoint', 'subscribed',
          'input setpoint: p, v, a ([x, y] with axes 2) at their own time (a = 0 after a '
          'timeout)'),
    Topic('joint_trajectory', 'trajectory_msgs/msg/JointTrajectory', 'subscribed',
          'input trajectory: the latest, sampled on the plant clock'),
    Topic('joint_states', 'sensor_msgs/msg/JointState', 'published',
          'trolley [m], theta_1..N [rad] (axes 2: trolley_x, trolley_y, theta_x_1..N, '
          'theta_y_1..N), velocities, after every step at rate'),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'published',
          'real-time factor, steps dropped, stalls; OK/WARN, 1 Hz'),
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
#: Most simulated time [s] that one callback integrates following a trajectory, whose
#: reference is known for every step: a second of steps takes about 20 ms on the
#: quintuple rig (the steps and their joint_states), and covers the stalls of a loaded
#: machine.
MAX_TRAJECTORY_CATCH_UP = 1.0
#: Shortest interval [s] between two warnings about ignored setpoints or trajectories.
WARN_PERIOD = 1.0
#: Shortest interval [s] between two warnings about stalls (each with a count).
STALL_REPORT_PERIOD = 10.0
#: Period of /diagnostics [s].
DIAGNOSTICS_PERIOD = 1.0
#: The default QoS of the inputs (see the module docstring); the overrides start here.
SETPOINT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
TRAJECTORY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class Trajectory:
    """A validated joint_trajectory: its start [ns] on the integration clock and points.

    One joint per axis (x, then y); ``p``, ``v`` and ``a`` are (K, axes).

    Raises
    ------
    ValueError
        Not one joint per axis, no point, a missing or non-finite value, or point times
        that do not increase.

    """

    def __init__(self, msg: JointTrajectory, start: int, axes: int = 1):
        if len(msg.joint_names) != axes:
            raise ValueError(f"expected {('one joint', 'two joints (x, y)')[axes - 1]}, got "
                             f'{list(msg.joint_names)}')
        if not msg.points:
            raise ValueError('no points')
        try:
            values = np.array([[p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec]
                               + [x[i] for x in (p.positions, p.velocities, p.accelerations)
                                  for i in range(axes)] for p in msg.points])
        except IndexError:
            raise ValueError('a point without position, velocity or acceleration'
                             + ('' if axes == 1 else ' of each joint')) from None
        if not np.all(np.isfinite(values)):
            raise ValueError('a value that is not finite')
        if np.any(np.diff(values[:, 0]) <= 0.0):
            raise ValueError('time_from_start does not increase')
        self.start = start
        self.t = values[:, 0]
        self.p, self.v, self.a = np.split(values[:, 1:], 3, axis=1)
        self.duration = float(self.t[-1])

    def references(self, times) -> list[tuple[Reference, ...]]:
        """Return the splines' references (one per axis) at integration-clock times [ns]."""
        t = (np.asarray(times, dtype=np.int64) - self.start) * 1e-9
        samples = np.array([quintic_sample(self.t, self.p[:, i], self.v[:, i], self.a[:, i], t)
                            for i in range(self.p.shape[1])])  # (axes, 3, len(t))
        return [tuple(Reference(*r) for r in step)
                for step in np.moveaxis(samples, -1, 0).tolist()]


class PlantNode(TableNode):
    """The simulated multiple pendulum on a trolley, node ``plant``.

    Parameters
    ----------
    clock : callable
        Monotonic seconds that the simulation follows (``time.monotonic``); injectable,
        so that nodes in one process can share a clock (the ``demo`` does). With
        ``use_sim_time`` the node's ROS clock takes its place.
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
        Steps not integrated because a callback was later than its catch-up bound
        (:data:`MAX_CATCH_UP`; :data:`MAX_TRAJECTORY_CATCH_UP` following a trajectory).
    stalls : int
        Callbacks that dropped steps.
    trajectories : int
        Valid trajectories received so far (input ``trajectory``).

    """

    def __init__(self, *, clock: Callable[[], float] = time.monotonic, **kwargs):
        super().__init__(NODE_NAME, PLANT_PARAMS, **kwargs)
        self._sim = self.uses_sim_time()
        self._monotonic = clock
        cfg = read_config(self, PLANT_PARAMS, PlantConfig)
        self.input = cfg.input
        self.axes = cfg.axes
        self.plant = plant_from_config(cfg)
        self.gantry = Gantry(self.plant, cfg.axes)
        self.pendulum = self.plant.pendulum
        self.rate = cfg.rate
        self._dt = 1.0 / cfg.rate
        catch_up = MAX_TRAJECTORY_CATCH_UP if self.input == 'trajectory' else MAX_CATCH_UP
        self._max_steps = max(1, int(catch_up * cfg.rate))
        self._states = self.gantry.rest(cfg.initial_positions)
        # The reference of each axis: the latest setpoint and the clock time [ns] it holds
        # for (one time for all axes: one message carries them).
        self._setpoint = tuple(Reference(u, 0.0, 0.0) for u in cfg.initial_positions)
        self._setpoint_time = 0
        self._move_start = 0  # clock time of the current move's start [ns]
        self._time_from_start = 0  # of the latest setpoint [ns]
        self._last_setpoint = None  # clock time of the last valid setpoint [ns]
        self._timed_out = False
        self._ignored = 0
        self.setpoints = 0
        self.steps = 0
        self.dropped_steps = 0
        self.stalls = 0
        self.trajectories = 0
        self._trajectory = None  # the latest valid Trajectory
        self._stall_log = health.Throttle(STALL_REPORT_PERIOD)
        # Deep enough for a whole catch-up burst, so no subscriber loses a step of it.
        self._publisher = self.publisher(JointState, 'joint_states', QoSProfile(
            depth=max(10, 2 * self._max_steps), reliability=ReliabilityPolicy.RELIABLE))
        self._diagnostics_pub = self.publisher(DiagnosticArray, '/diagnostics',
                                               DIAGNOSTICS_QOS)
        if self.input == 'trajectory':
            self.subscription(JointTrajectory, 'joint_trajectory', self._on_trajectory,
                              TRAJECTORY_QOS)
        else:
            self.subscription(JointTrajectoryPoint, 'setpoint', self._on_setpoint,
                              SETPOINT_QOS)
        self._origin = None  # clock time of simulated time 0 [ns], set by the first callback
        self._anchor = 0  # node-clock time minus clock time [ns], read with the origin
        self._clock_type = self.get_clock().clock_type
        self._deltas = health.Deltas(self._now() * 1e-9)
        # The timer only wakes the node up; the steps due come from the clock (the ROS
        # clock with simulated time: it wakes up as /clock advances).
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self._dt, self._on_timer, clock=self.get_clock() if self._sim
                          else steady)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics, clock=steady)
        follows = ('follows joint_trajectory on its own clock' if self.input == 'trajectory'
                   else f'setpoints extrapolated, coasting after {SETPOINT_TIMEOUT:g} s without')
        where = (f'trolley at {cfg.initial_position:g} m' if self.axes == 1 else
                 'x-y trolley at ({:g}, {:g}) m, a planar pendulum on each axis (exact to '
                 'first order), the same drive on both'.format(*cfg.initial_positions))
        self.get_logger().info(
            f'{self.pendulum.n}-pendulum plant at {cfg.rate:g} Hz, {where}; '
            f'{self.plant.drive.describe(self.pendulum)}; {follows}'
            + (' (simulated time)' if self._sim else ''))

    @property
    def state(self):
        """Return a copy of the x axis's state ``[u, u', theta_1..N, theta_1'..N']``.

        In [m, m/s, rad, rad/s]; the only axis with ``axes: 1``.
        """
        return self._states[0].copy()

    @property
    def states(self):
        """Return a copy of the states, (axes, 2 + 2N): one planar state per axis (x, y)."""
        return self._states.copy()

    @property
    def receiving(self) -> bool:
        """Return True once the input has come, unless setpoints have timed out since.

        A valid setpoint (input ``setpoint``), or a valid trajectory (``trajectory``).
        """
        if self.input == 'trajectory':
            return self._trajectory is not None
        return self._last_setpoint is not None and not self._timed_out

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        now = self._now()
        stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        # The stamp is on the node's ROS clock; its offset from the integration clock is
        # read now, as the sender read its own when it stamped the message.
        start = now if stamp == 0 else stamp - (self.get_clock().now().nanoseconds - now)
        try:
            self._trajectory = Trajectory(msg, start, self.axes)
        except ValueError as exc:
            self._ignored += 1
            self.get_logger().warning(f'ignoring trajectory: {exc} ({self._ignored} ignored '
                                      'so far)', throttle_duration_sec=WARN_PERIOD)
            return
        self.trajectories += 1
        self.debug('trajectory %d taken: %d points, %.6f s, to %s m, starting %.6f s from now',
                   self.trajectories, len(msg.points), self._trajectory.duration,
                   ', '.join(map(repr, self._trajectory.p[-1].tolist())), (start - now) * 1e-9)

    def _on_setpoint(self, msg: JointTrajectoryPoint) -> None:
        reason, axes = None, self.axes
        for name in ('positions', 'velocities', 'accelerations'):
            values = getattr(msg, name)[:axes]
            bad = [x for x in values if not math.isfinite(x)]
            if not len(values):
                reason = f'no {name}'
            elif len(values) < axes:
                reason = f'{name} {list(values)}, expected [x, y]'
            elif bad:
                reason = f'{name} {bad[0]}'
            if reason:
                self._ignored += 1
                self.get_logger().warning(f'ignoring setpoint with {reason} ({self._ignored} '
                                          'ignored so far)', throttle_duration_sec=WARN_PERIOD)
                return
        self._setpoint = tuple(Reference(float(p), float(v), float(a)) for p, v, a in zip(
            msg.positions[:axes], msg.velocities[:axes], msg.accelerations[:axes], strict=True))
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
            self.stalls += 1
            self._origin += self._step_ns(skipped)
            due = self._max_steps
            self._log_stalls(self._stall_log.add(now * 1e-9, skipped * self._dt))
        if self.input == 'trajectory':
            self._integrate_trajectory(due)
            return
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
                self._setpoint = tuple(r.advanced(timeout * 1e-9)._replace(acceleration=0.0)
                                       for r in self._setpoint)
                self._setpoint_time += timeout
                self.get_logger().warning(f'no setpoint for {SETPOINT_TIMEOUT:g} s: trolley '
                                          'acceleration set to 0 until setpoints resume')
            since = (start - self._setpoint_time) * 1e-9
            self._states = self.gantry.step(self._states, [r.advanced(since)
                                                           for r in self._setpoint], self._dt)
            self.steps += 1
            self._publish(self._anchor + self._origin + self._step_ns(self.steps))

    def _integrate_trajectory(self, due: int) -> None:
        starts = [self._origin + self._step_ns(self.steps + k) for k in range(due)]
        if self._trajectory is None:  # at rest at initial_position until the first one
            references = [self._setpoint] * due
        else:
            references = self._trajectory.references(starts)
        for step in references:
            self._states = self.gantry.step(self._states, step, self._dt)
            self.steps += 1
            self._publish(self._anchor + self._origin + self._step_ns(self.steps))

    def _log_stalls(self, report) -> None:
        """Warn of the stalls counted by the throttle, if it lets a report through."""
        if report is None:
            return
        count, total, longest = report
        if count == 1:
            what = f'fell {longest * 1e3:.0f} ms behind the clock: paused the simulation ' \
                'for that long'
        else:
            what = (f'fell behind the clock {count} times since the last report: paused the '
                    f'simulation for {total * 1e3:.0f} ms in all, the longest '
                    f'{longest * 1e3:.0f} ms')
        self.get_logger().warning(f'{what} ({self.dropped_steps} steps dropped so far; '
                                  f'reported at most every {STALL_REPORT_PERIOD:g} s)')

    def publish_diagnostics(self) -> DiagnosticArray:
        """Publish the report of the period since the previous one; return it."""
        now = self._now()
        self._log_stalls(self._stall_log.flush(now * 1e-9))
        elapsed, d = self._deltas(now * 1e-9, steps=self.steps, stalls=self.stalls,
                                  dropped=self.dropped_steps)
        rtf = health.per_second(d['steps'] * self._dt, elapsed)
        lost = self.input == 'setpoint' and self._timed_out
        report = health.simulation_report(rtf, d['stalls'], lost)
        values = {
            'rate': repr(self.rate),
            'real_time_factor': '' if rtf is None else f'{rtf:.4f}',
            'steps': str(d['steps']),
            'period': f'{elapsed:.6f}',
            'stalls': str(d['stalls']),
            'stalls_total': str(self.stalls),
            'dropped_steps': str(d['dropped']),
            'dropped_steps_total': str(self.dropped_steps),
            'input': self.input,
            'receiving': str(self.receiving).lower(),
        }
        msg = DiagnosticArray(status=[DiagnosticStatus(
            level=bytes([report.level]), name=f'{self.get_name()}: simulation',
            message=report.message, hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(msg)
        return msg

    def _now(self) -> int:
        if self._sim:
            return self.get_clock().now().nanoseconds
        return round(self._monotonic() * 1e9)

    def _step_ns(self, steps: int) -> int:
        return round(steps * self._dt * 1e9)

    def _publish(self, stamp: int) -> None:
        msg = JointState()
        msg.header.stamp = Time(nanoseconds=stamp, clock_type=self._clock_type).to_msg()
        msg.name = self.gantry.names
        msg.position, msg.velocity = self.gantry.joint_state(self._states)
        self._publisher.publish(msg)


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; return the exit code (2 for bad parameters)."""
    # The events executor dispatches a callback in a fraction of the time of the
    # single-threaded one, which at 1 kHz is much of the node's load.
    return run_node('plant_node', NODE_NAME, PlantNode, args, EventsExecutor,
                    usage('plant_node', SUMMARY, NODE_NAME, PLANT_PARAMS, TOPICS))


if __name__ == '__main__':
    sys.exit(main())
