"""Live records for ``identify``: a test move on ``goal``, ``joint_states`` recorded.

The node ``identify`` waits for ``joint_states`` and for a subscriber of ``goal`` (the
shaper), sends the trolley ``move`` metres from where it stands, and records until the
shaper's ``status`` has gone from ``moving`` back to ``idle`` and ``duration`` seconds
more have passed on the stamps of the messages. The shaper's state, not the trolley's
position, says when the move is over: a soft drive creeps towards the goal long after,
and the analysis window starts where the trolley's acceleration has died away anyway.
Only this module imports rclpy, so that ``identify --csv`` runs without ROS.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..config import ConfigError, ros_args_without_parameters
from ..identify import IdentifyError, Record

#: Longest wait for the graph to connect and for the trolley to start [s].
CONNECT_TIMEOUT = 10.0
#: Longest wait for the shaper to finish the move [s].
MOVE_TIMEOUT = 120.0


def _joint_indices(names):
    """Return the indices of trolley, theta_1..theta_N in a JointState's names."""
    names = list(names)
    if 'trolley' not in names or 'theta_1' not in names:
        raise IdentifyError(f"joint_states: expected the names trolley, theta_1, ..., got "
                            f"{names}")
    thetas = []
    while f'theta_{len(thetas) + 1}' in names:
        thetas.append(names.index(f'theta_{len(thetas) + 1}'))
    return [names.index('trolley'), *thetas]


def record_live(argv, move: float, duration: float) -> Record:
    """Command a test move and return the record of it and of the free response after.

    Parameters
    ----------
    argv : list of str
        The command line; its ROS arguments (namespace, remaps, log level) go to
        ``rclpy.init``.
    move : float
        Test move from the trolley's position [m], finite and not 0.
    duration : float
        Free response recorded after the trolley has arrived [s], > 0.

    Returns
    -------
    Record
        Every ``joint_states`` message from the last one before the goal was sent.

    Raises
    ------
    ConfigError
        For a bad ``move`` or ``duration``.
    RuntimeError
        If the graph does not connect, or the shaper does not start or end the move in
        time.

    """
    if not (math.isfinite(move) and move != 0.0):
        raise ConfigError('--move', f'expected a finite distance other than 0 m, got {move:g}')
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError('--duration', f'expected a time > 0 s, got {duration:g}')
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from ..nodes.runner import stop_on_signals

    samples = []  # (stamp [s], [trolley, theta_1..theta_N])
    columns = []
    states = []  # the shaper's state after every status message

    def on_status(msg):
        states.extend(v.value for v in msg.values if v.key == 'state')

    def on_state(msg):
        if not columns:
            columns.extend(_joint_indices(msg.name))
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        samples.append((stamp, [msg.position[i] for i in columns]))

    with stop_on_signals() as stop:
        rclpy.init(args=['identify', '--ros-args', '--log-level', 'warn',
                         *ros_args_without_parameters(argv)],
                   signal_handler_options=SignalHandlerOptions.NO)
        node = executor = None
        try:
            node = Node('identify')
            goal_pub = node.create_publisher(Float64, 'goal', 10)
            # One message per plant step: a deep queue survives a stalled callback.
            node.create_subscription(JointState, 'joint_states', on_state,
                                     QoSProfile(depth=1000,
                                                reliability=ReliabilityPolicy.RELIABLE))
            node.create_subscription(DiagnosticStatus, 'status', on_status, QoSProfile(
                depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            executor = EventsExecutor()
            executor.add_node(node)

            def spin_until(done, timeout, what):
                deadline = time.monotonic() + timeout
                while not done():
                    if stop.is_set():
                        raise KeyboardInterrupt
                    if time.monotonic() > deadline:
                        raise RuntimeError(f'{what} within {timeout:g} s')
                    executor.spin_once(timeout_sec=0.05)

            spin_until(lambda: samples and goal_pub.get_subscription_count() > 0,
                       CONNECT_TIMEOUT, 'no joint_states, or nothing subscribes to goal,')
            del samples[:-1]
            goal_pub.publish(Float64(data=float(samples[-1][1][0] + move)))
            del states[:]
            spin_until(lambda: 'moving' in states, CONNECT_TIMEOUT,
                       'the shaper did not report the move on status')
            spin_until(lambda: states[-1] == 'idle', MOVE_TIMEOUT,
                       'the shaper did not finish the move')
            arrived = samples[-1][0]
            spin_until(lambda: samples[-1][0] >= arrived + duration,
                       duration + CONNECT_TIMEOUT, 'joint_states stopped')
        finally:
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    t = np.array([s[0] for s in samples])
    values = np.array([s[1] for s in samples])
    return Record(t - t[0], values[:, 0], values[:, 1:])
