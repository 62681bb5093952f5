"""Shaper and plant in one process, in closed loop over the topics: the demo's and tests' rig.

For one move a fresh ``shaper`` (:class:`~shaped_cmd_ros.nodes.shaper.ShaperNode`) and a
fresh ``plant`` (:class:`~shaped_cmd_ros.nodes.plant.PlantNode`, at rest at its
``initial_position``) spin in one executor with a recorder, under a namespace of their
own, and talk over the topics as separate processes would: the recorder sends the
``goal``, the shaper streams ``setpoint``, the plant integrates it and publishes
``joint_states``, which the recorder keeps (with the plant's ``input: trajectory`` the
plant follows the shaper's ``joint_trajectory`` instead of ``setpoint``). The swing left
after the stop is max |theta_i| over every cable and over a window from the end of the
planned move, the move's start being the last rest state before the trolley moves.

:func:`run_joystick` runs the same rig on the operator assist: the recorder plays a
joystick script on ``velocity_command`` (:mod:`shaped_cmd_ros.joystick`) and records the
setpoints and joint_states on the nodes' shared clock. Both runs start their nodes with
one :func:`_rig`.

:func:`run_move_xy` is the two-axis form of :func:`run_move`: the same rig with a
``shaper_xy`` (:class:`~shaped_cmd_ros.nodes.shaper_xy.ShaperXYNode`) and the plant on
two axes (``axes: 2``); the recorder sends ``goal_xy``.

Time is real time, on a clock that both nodes share (:class:`StallFreeClock`): when the
machine starves the process for more than one setpoint period, the clock leaves the
stall out, so shaper and plant pause together instead of the plant missing setpoints.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np
from geometry_msgs.msg import Point
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from . import joystick
from .analysis_xy import XYRun, measure_xy
from .config import PlantConfig, ShaperConfig, XYShaperConfig
from .nodes.plant import MAX_TRAJECTORY_CATCH_UP, TRAJECTORY_QOS, PlantNode
from .nodes.shaper import ShaperNode
from .nodes.shaper_xy import ShaperXYNode
from .plant.drive import plant_from_config
from .plant.xy import Gantry, load_position
from .runs import Run, swing_after

#: Default swing window after the move [s]: 1.5 periods of the slowest mode of the
#: quintuple rig (4.71 rad/s), so every mode shows its amplitude, and seven methods
#: still run in about a minute of real time.
SWING_WINDOW = 2.0
#: Longest wait for the nodes to connect, and for the trolley to start after the goal [s].
CONNECT_TIMEOUT = 10.0
#: Longest wait [s] beyond the script and the window for the last request's motion to end.
RUN_TIMEOUT = 60.0
#: Period of the recorder's timer that sends a joystick script's requests [s].
PLAY_TICK = 0.01
# Every joint_states message is one plant step, and a plant following a trajectory
# catches up on up to MAX_TRAJECTORY_CATCH_UP (1 s) of them in one burst: twice that at
# up to 2 kHz, so that no burst pushes out a step the recorder has not taken yet.
RECORD_QOS = QoSProfile(depth=round(4000 * MAX_TRAJECTORY_CATCH_UP),
                        reliability=ReliabilityPolicy.RELIABLE)


class Recorder(Node):
    """Publishes the goal or the joystick's requests; keeps joint_states and the peak |a|.

    The input is the setpoint stream, or the trajectories with ``trajectory`` True. With
    a ``clock`` (the nodes' shared one) it also keeps the time each joint_states message
    came (:attr:`arrivals`) and every setpoint with the time it came (:attr:`setpoints`),
    and :meth:`play` sends a joystick script on ``velocity_command``. With ``axes`` 2 it
    sends ``goal_xy`` (geometry_msgs/Point) instead, no joystick, and the peak |a| is
    that of either axis.
    """

    def __init__(self, trajectory: bool = False, clock=None, axes: int = 1, **kwargs):
        super().__init__('demo_recorder', **kwargs)
        self.states = []
        self.arrivals = []  # clock time of each joint_states message [s], with a clock
        self.setpoints = []  # (clock time [s], p, v, a), with a clock
        self.requests = []  # (clock time [s], velocity [m/s]) of each request sent
        self.resting = True  # the latest setpoint holds a rest (time_from_start 0)
        self.moved = -math.inf  # clock time of the latest setpoint of a move [s]
        self.peak_acceleration = 0.0
        self._clock = clock
        self._axes = axes
        self._script = ()
        self._sent = (-1, -math.inf)  # step and script time of the latest request
        if axes == 1:
            self.goal = self.create_publisher(Float64, 'goal', 10)
            self.velocity = self.create_publisher(Float64, 'velocity_command', 10)
        else:
            self.goal = self.create_publisher(Point, 'goal_xy', 10)
            self.velocity = None
        self.create_subscription(JointState, 'joint_states', self._on_state, RECORD_QOS)
        if trajectory:
            self.create_subscription(JointTrajectory, 'joint_trajectory', self._on_trajectory,
                                     TRAJECTORY_QOS)
        else:
            self.create_subscription(JointTrajectoryPoint, 'setpoint', self._on_setpoint,
                                     RECORD_QOS)

    def play(self, script, start: float) -> None:
        """Send the joystick ``script`` from clock time ``start`` [s] on.

        Each step's velocity goes out when its time comes, then again every
        :data:`~.joystick.REPEAT` while it is held; a silence sends nothing
        (:func:`~.joystick.due`). Timed by a timer of period :data:`PLAY_TICK` that reads
        the clock.
        """
        self._script, self._start = tuple(script), start
        self.create_timer(PLAY_TICK, self._on_play,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def connected(self) -> bool:
        """Return True once the shaper subscribes to what this node publishes."""
        return all(p.get_subscription_count() > 0 for p in (self.goal, self.velocity)
                   if p is not None)

    def _on_play(self) -> None:
        now = self._clock()
        request = joystick.due(self._script, now - self._start, self._sent)
        if request is None:
            return
        self.velocity.publish(Float64(data=request[1]))
        self.requests.append((now, request[1]))
        self._sent = request[0], now - self._start

    def _on_state(self, msg: JointState) -> None:
        self.states.append(msg)
        if self._clock is not None:
            self.arrivals.append(self._clock())

    def _peak(self, point: JointTrajectoryPoint) -> None:
        if point.accelerations:
            self.peak_acceleration = max(self.peak_acceleration,
                                         *(abs(a) for a in point.accelerations[:self._axes]))

    def _on_setpoint(self, msg: JointTrajectoryPoint) -> None:
        self._peak(msg)
        if self._clock is not None:
            now = self._clock()
            self.setpoints.append((now, msg.positions[0], msg.velocities[0],
                                   msg.accelerations[0]))
            self.resting = msg.time_from_start.sec == 0 and msg.time_from_start.nanosec == 0
            if not self.resting:
                self.moved = now

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        for point in msg.points:
            self._peak(point)


class StallFreeClock:
    """Monotonic seconds that leave out the stalls of the process, for nodes to share.

    It follows ``time.monotonic`` but advances by at most ``max_gap`` between two
    readings. The nodes read it at every callback, so the gaps are normally well under a
    millisecond; when a busy machine starves the process for longer, every node that
    shares the clock sees the same short pause instead of a jump, and the shaper's samples
    and the plant's steps stay in step. One thread only.

    Parameters
    ----------
    max_gap : float
        Largest advance between two readings [s].

    """

    def __init__(self, max_gap: float):
        self.max_gap = max_gap
        self.left_out = 0.0  # stall time taken out so far [s]
        self._real = time.monotonic()
        self._now = self._real

    def __call__(self) -> float:
        """Return the current time [s]."""
        real = time.monotonic()
        gap = real - self._real
        self._real = real
        if gap > self.max_gap:
            self.left_out += gap - self.max_gap
            gap = self.max_gap
        self._now += gap
        return self._now


@dataclasses.dataclass(frozen=True)
class _Rig:
    """The nodes of one closed-loop run, connected, and the executor's spin."""

    recorder: Recorder
    clock: StallFreeClock
    plant_clock: StallFreeClock
    spin_until: Callable


@contextlib.contextmanager
def _rig(context, shaper: ShaperConfig | XYShaperConfig, plant: PlantConfig, planner,
         namespace: str, stop, record_clock: bool = False):
    """Start fresh shaper, plant and recorder nodes; yield the connected :class:`_Rig`.

    With an :class:`~shaped_cmd_ros.config.XYShaperConfig` the shaper is a ``shaper_xy``
    and the plant must have two axes. Shaper and plant share a :class:`StallFreeClock`
    with a gap of one setpoint period, so that a stall of the process pauses both rather
    than making the plant miss setpoints
    (with the plant's input ``trajectory``, the plant has one of its own with a gap of
    :data:`~.nodes.plant.MAX_TRAJECTORY_CATCH_UP`, what it catches up on exactly). With
    ``record_clock`` the recorder reads the shared clock too (:class:`Recorder`).
    Everything is destroyed on the way out.

    Raises
    ------
    ValueError
        A plant of another number of axes than the shaper's.

    """
    two = isinstance(shaper, XYShaperConfig)
    axes = 2 if two else 1
    if plant.axes != axes:
        raise ValueError(f'the {"shaper_xy" if two else "shaper"} needs a plant of {axes} '
                         f'axes, got axes {plant.axes}')
    clock = StallFreeClock(1.0 / (shaper.x if two else shaper).sample_rate)
    # Following setpoints, the plant must pause with the stream: one clock for both.
    # Following the trajectory on its own clock, the plant catches up by itself, and only
    # a longer stall may be left out of its clock (the trajectory's start goes from the
    # shaper's clock to the plant's over the ROS clock, which a stall left out while it
    # travels would shift); the stream keeps a clock that never stalls it (a stall of the
    # stream re-sends the move shifted, which the plant would follow).
    trajectory = plant.input == 'trajectory'
    plant_clock = StallFreeClock(MAX_TRAJECTORY_CATCH_UP) if trajectory else clock
    shaper_node = ShaperXYNode if two else ShaperNode
    nodes = [
        shaper_node(clock=clock, planner=planner, context=context, namespace=namespace,
                    parameter_overrides=_overrides(shaper.values() if two
                                                   else dataclasses.asdict(shaper))),
        PlantNode(clock=plant_clock, context=context, namespace=namespace,
                  parameter_overrides=_overrides(dataclasses.asdict(plant))),
        Recorder(trajectory, clock if record_clock else None, axes, context=context,
                 namespace=namespace),
    ]
    plant_node, recorder = nodes[1], nodes[2]
    # The shaper's setpoint timer lives on a node of its own; in this one executor a goal
    # callback delays the plant by the design time too, which its catch-up absorbs.
    nodes.append(nodes[0].stream_node)
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)

    def spin_until(done, timeout, what):
        deadline = time.monotonic() + timeout
        while not done():
            if stop is not None and stop.is_set():
                raise KeyboardInterrupt
            if time.monotonic() > deadline:
                raise RuntimeError(f'{what} within {timeout:g} s')
            executor.spin_once(timeout_sec=0.05)

    try:
        spin_until(lambda: recorder.connected() and plant_node.receiving and recorder.states,
                   CONNECT_TIMEOUT, 'the shaper and the plant did not connect')
        yield _Rig(recorder, clock, plant_clock, spin_until)
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()


def run_move(context, shaper: ShaperConfig, plant: PlantConfig, planner, goal: float,
             window: float = SWING_WINDOW, namespace: str = '/demo', stop=None) -> Run:
    """Run one move of the real nodes in closed loop, in real time, and measure it.

    The nodes run as :func:`_rig` starts them, on a shared :class:`StallFreeClock`.

    Parameters
    ----------
    context : rclpy.context.Context
        An initialised context.
    shaper : ShaperConfig
        Parameters of the ``shaper`` node.
    plant : PlantConfig
        Parameters of the ``plant`` node.
    planner : Planner
        The planner of ``shaper``, designed once by the caller: the shaper node takes it
        instead of designing its own.
    goal : float
        Target position [m], not the shaper's ``initial_position``.
    window : float
        Time after the end of the move over which the swing is measured [s].
    namespace : str
        Namespace of the nodes and so of their topics.
    stop : threading.Event, optional
        Ends the run early when set (see :func:`~shaped_cmd_ros.nodes.runner.stop_on_signals`).

    Returns
    -------
    Run
        The record and its figures of merit.

    Raises
    ------
    RuntimeError
        If the nodes do not connect or the trolley does not start moving in time.
    KeyboardInterrupt
        When ``stop`` is set.

    """
    planned = planner.plan(shaper.initial_position, goal)
    with _rig(context, shaper, plant, planner, namespace, stop) as rig:
        t, q, _ = _record_move(rig, Float64(data=float(goal)), 1, planned.duration, window)
    return Run(shaper.method, planned.duration, t, q[:, 0], q[:, 1:],
               rig.recorder.peak_acceleration, swing_after(t, q[:, 1:], planned.duration,
                                                           window), window,
               rig.plant_clock.left_out, plant.input)


def run_move_xy(context, shaper: XYShaperConfig, plant: PlantConfig, planner, goal,
                window: float = SWING_WINDOW, namespace: str = '/demo', stop=None) -> XYRun:
    """Run one two-axis move of the real nodes in closed loop, in real time, and measure it.

    The two-axis form of :func:`run_move`: a ``shaper_xy`` and a plant of two axes
    (:func:`_rig`); the recorder sends ``goal_xy`` and keeps ``joint_states``, from which
    the trolley's path, the load's (the lowest mass, :func:`~.plant.xy.load_position`)
    and both planes' cable angles are measured (:func:`~.analysis_xy.measure_xy`).

    Parameters
    ----------
    context : rclpy.context.Context
        An initialised context.
    shaper : XYShaperConfig
        Parameters of the ``shaper_xy`` node.
    plant : PlantConfig
        Parameters of the ``plant`` node: ``axes`` 2, its initial positions the shaper's.
    planner : XYPlanner or PerAxisPlanner
        The planner of ``shaper`` (:func:`~.planners.xy.build`), designed by the caller.
    goal : array_like
        Target (x, y) [m], not the shaper's ``initial_position``.
    window : float
        Time after the end of the move over which the swing is measured [s].
    namespace : str
        Namespace of the nodes and so of their topics.
    stop : threading.Event, optional
        Ends the run early when set.

    Returns
    -------
    XYRun
        The record from the move's start through the window, and its figures; the
        trolley's deviation over the recorded samples.

    Raises
    ------
    ValueError
        A plant that does not have two axes.
    RuntimeError
        If the nodes do not connect or the trolley does not start moving in time.
    KeyboardInterrupt
        When ``stop`` is set.

    """
    start = tuple(axis.initial_position for axis in shaper.axes)
    planned = planner.plan(start, goal)
    with _rig(context, shaper, plant, planner, namespace, stop) as rig:
        t, q, v = _record_move(rig, Point(x=float(goal[0]), y=float(goal[1])), 2,
                               planned.duration, window)
    gantry = Gantry(plant_from_config(plant), 2)
    states = gantry.states_of(q, v)  # (K, 2, 2 + 2N): the planar states of x and y
    pendulum = gantry.plant.pendulum
    n = pendulum.n
    return measure_xy(planner, planned.duration, t, states[:, :, 0],
                      load_position(pendulum, states[:, 0], states[:, 1]),
                      states[:, 0, 2:2 + n], states[:, 1, 2:2 + n], start, goal, window,
                      left_out=rig.plant_clock.left_out, input=plant.input)


def _moving(msg: JointState, axes: int) -> bool:
    return any(v != 0.0 for v in msg.velocity[:axes])


def _record_move(rig: _Rig, goal, axes: int, duration: float, window: float):
    """Send ``goal``; return t [s], positions and velocities of joint_states (K, names).

    The move starts with the last state at rest before any trolley velocity, and the
    record runs ``duration + window`` from there, on the plant's clock.
    """
    recorder, spin_until = rig.recorder, rig.spin_until
    del recorder.states[:-1]  # the last rest state before the goal
    recorder.goal.publish(goal)
    spin_until(lambda: _moving(recorder.states[-1], axes),
               CONNECT_TIMEOUT, 'the trolley did not start moving')
    first = next(i for i, m in enumerate(recorder.states) if _moving(m, axes))
    start = _stamp(recorder.states[first - 1])
    end = start + duration + window
    spin_until(lambda: _stamp(recorder.states[-1]) >= end,
               duration + window + CONNECT_TIMEOUT, 'the move did not end')
    t = np.array([_stamp(m) for m in recorder.states]) - start
    return (t, np.array([m.position for m in recorder.states]),
            np.array([m.velocity for m in recorder.states]))


def run_joystick(context, shaper: ShaperConfig, plant: PlantConfig, planner,
                 script=joystick.SCRIPT, window: float = joystick.FINAL_WINDOW,
                 namespace: str = '/demo', stop=None) -> joystick.JoystickRun:
    """Run a joystick script on the real nodes in closed loop, in real time, and record it.

    The nodes run as :func:`_rig` starts them; the recorder sends the script's requests
    on ``velocity_command`` at their times on the shared clock (:meth:`Recorder.play`)
    and records the setpoints and joint_states on it. The run ends ``window`` after the
    motion that the last request started has come to rest (at the limit ahead: the
    shaper stops there by itself).

    Parameters
    ----------
    context : rclpy.context.Context
        An initialised context.
    shaper : ShaperConfig
        Parameters of the ``shaper`` node: ``position_limits`` set (the last request
        drives into one), ``velocity_timeout`` that the script's silences outlast.
    plant : PlantConfig
        Parameters of the ``plant`` node; input ``setpoint``.
    planner : Planner
        The planner of ``shaper``, designed once by the caller.
    script : tuple of Request
        The joystick's steps (:data:`~.joystick.SCRIPT` by default).
    window : float
        Time recorded after the last motion has come to rest [s].
    namespace : str
        Namespace of the nodes and so of their topics.
    stop : threading.Event, optional
        Ends the run early when set.

    Returns
    -------
    JoystickRun
        The record, every time from the script's start on the shared clock.

    Raises
    ------
    ValueError
        A script that cannot run (:func:`~.joystick.check_script`), no position_limits, or
        the plant's input not ``setpoint``.
    RuntimeError
        If the nodes do not connect or the last request's motion does not end in time.
    KeyboardInterrupt
        When ``stop`` is set.

    """
    joystick.check_script(script, shaper.velocity_timeout)
    if not shaper.position_limits:
        raise ValueError('run_joystick: the shaper needs position_limits (the last request '
                         'drives into one)')
    if plant.input != 'setpoint':
        raise ValueError(f'run_joystick: the plant follows the setpoint stream, not '
                         f'{plant.input!r}')
    with _rig(context, shaper, plant, planner, namespace, stop, record_clock=True) as rig:
        recorder, clock = rig.recorder, rig.clock
        start = clock()
        recorder.play(script, start)
        last = start + script[-1].time
        # The last request's motion: setpoints of a move after it, then a rest held for
        # the window.
        rig.spin_until(lambda: (recorder.moved > last and recorder.resting
                                and clock() >= recorder.moved + window),
                       script[-1].time + window + RUN_TIMEOUT,
                       "the last request's motion did not end")
    stamps = np.array([_stamp(m) for m in recorder.states])
    # joint_states are stamped with the time they simulate on the plant's ROS time, which
    # is the shared clock plus an offset read once; a state comes after the time it
    # simulates, so the offset is the largest stamp less arrival (to the least delivery
    # delay, well under a plant step in one process).
    offset = np.max(stamps - np.array(recorder.arrivals))
    q = np.array([m.position for m in recorder.states])
    v = np.array([m.velocity[0] for m in recorder.states])
    requests = np.array(recorder.requests).reshape(-1, 2)
    setpoints = np.array(recorder.setpoints).reshape(-1, 4)
    requests[:, 0] -= start
    setpoints[:, 0] -= start
    return joystick.JoystickRun(shaper.method, tuple(script), shaper.velocity_timeout,
                                tuple(shaper.position_limits), requests, setpoints,
                                stamps - offset - start, q[:, 0], v, q[:, 1:],
                                rig.clock.left_out)


def _overrides(values: dict) -> list[Parameter]:
    # The nodes declare with dynamic typing and check the values themselves, so rclpy's
    # inference of the type is enough; the tuples of a config become lists.
    return [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
            for k, v in values.items()]


def _stamp(msg: JointState) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
