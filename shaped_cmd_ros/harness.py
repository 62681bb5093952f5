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

Time is real time, on a clock that both nodes share (:class:`StallFreeClock`): when the
machine starves the process for more than one setpoint period, the clock leaves the
stall out, so shaper and plant pause together instead of the plant missing setpoints.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .config import PlantConfig, ShaperConfig
from .nodes.plant import MAX_CATCH_UP, TRAJECTORY_QOS, PlantNode
from .nodes.shaper import ShaperNode
from .runs import Run, swing_after

#: Default swing window after the move [s]: 1.5 periods of the slowest mode of the
#: quintuple rig (4.71 rad/s), so every mode shows its amplitude, and seven methods
#: still run in about a minute of real time.
SWING_WINDOW = 2.0
#: Longest wait for the nodes to connect, and for the trolley to start after the goal [s].
CONNECT_TIMEOUT = 10.0
# Every joint_states message is one plant step: a queue of a few hundred milliseconds of
# them survives a stalled callback without losing any.
RECORD_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class Recorder(Node):
    """Publishes the goal; keeps every joint_states message and the peak input |a|.

    The input is the setpoint stream, or the trajectories with ``trajectory`` True.
    """

    def __init__(self, trajectory: bool = False, **kwargs):
        super().__init__('demo_recorder', **kwargs)
        self.states = []
        self.peak_acceleration = 0.0
        self.goal = self.create_publisher(Float64, 'goal', 10)
        self.create_subscription(JointState, 'joint_states', self.states.append, RECORD_QOS)
        if trajectory:
            self.create_subscription(JointTrajectory, 'joint_trajectory', self._on_trajectory,
                                     TRAJECTORY_QOS)
        else:
            self.create_subscription(JointTrajectoryPoint, 'setpoint', self._on_setpoint,
                                     RECORD_QOS)

    def _on_setpoint(self, msg: JointTrajectoryPoint) -> None:
        if msg.accelerations:
            self.peak_acceleration = max(self.peak_acceleration, abs(msg.accelerations[0]))

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        for point in msg.points:
            self._on_setpoint(point)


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


def run_move(context, shaper: ShaperConfig, plant: PlantConfig, planner, goal: float,
             window: float = SWING_WINDOW, namespace: str = '/demo', stop=None) -> Run:
    """Run one move of the real nodes in closed loop, in real time, and measure it.

    Shaper and plant share a :class:`StallFreeClock` with a gap of one setpoint period, so
    that a stall of the process pauses both rather than making the plant miss setpoints
    (with the plant's input ``trajectory``, the plant has one of its own with a gap of
    :data:`~.nodes.plant.MAX_CATCH_UP`).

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
    clock = StallFreeClock(1.0 / shaper.sample_rate)
    # Following setpoints, the plant must pause with the stream: one clock for both.
    # Following the trajectory on its own clock, the plant catches up by itself, and only
    # a longer stall may be left out of its clock (the trajectory's start goes from the
    # shaper's clock to the plant's over the ROS clock, which a stall left out while it
    # travels would shift); the stream keeps a clock that never stalls it (a stall of the
    # stream re-sends the move shifted, which the plant would follow).
    plant_clock = StallFreeClock(MAX_CATCH_UP) if plant.input == 'trajectory' else clock
    nodes = [
        ShaperNode(clock=clock, planner=planner, context=context, namespace=namespace,
                   parameter_overrides=_overrides(shaper)),
        PlantNode(clock=plant_clock, context=context, namespace=namespace,
                  parameter_overrides=_overrides(plant)),
        Recorder(plant.input == 'trajectory', context=context, namespace=namespace),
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
        spin_until(lambda: (recorder.goal.get_subscription_count() > 0
                            and plant_node.receiving and recorder.states),
                   CONNECT_TIMEOUT, 'the shaper and the plant did not connect')
        del recorder.states[:-1]  # the last rest state before the goal
        recorder.goal.publish(Float64(data=float(goal)))
        spin_until(lambda: recorder.states[-1].velocity[0] != 0.0,
                   CONNECT_TIMEOUT, 'the trolley did not start moving')
        # The move starts with the last state at rest and ends move_time later, on the
        # plant's clock.
        first = next(i for i, m in enumerate(recorder.states) if m.velocity[0] != 0.0)
        start = _stamp(recorder.states[first - 1])
        end = start + planned.duration + window
        spin_until(lambda: _stamp(recorder.states[-1]) >= end,
                   planned.duration + window + CONNECT_TIMEOUT, 'the move did not end')
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
    t = np.array([_stamp(m) for m in recorder.states]) - start
    q = np.array([m.position for m in recorder.states])
    return Run(shaper.method, planned.duration, t, q[:, 0], q[:, 1:], recorder.peak_acceleration,
               swing_after(t, q[:, 1:], planned.duration, window), window,
               plant_clock.left_out, plant.input)


def _overrides(cfg) -> list[Parameter]:
    # The nodes declare with dynamic typing and check the values themselves, so rclpy's
    # inference of the type is enough; the tuples of a config become lists.
    return [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
            for k, v in dataclasses.asdict(cfg).items()]


def _stamp(msg: JointState) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
