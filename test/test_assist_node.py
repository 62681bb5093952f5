"""shaper node, operator assist: velocity_command in, a shaped cruise and stop out.

The node runs in this process as ``shaper_node`` spins it (the stream node on a thread of
its own); a probe sends requests and records the setpoints. Every expected value comes
from the core: the node's final move, sampled at the published times.
"""

import os

import installed
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectoryPoint

from shaped_cmd_ros.config import load_params_file
from shaped_cmd_ros.nodes.shaper import VELOCITY_CHECK_PERIOD, ShaperNode
from shaped_cmd_ros.stream import FIRST_RETARGET_COST

pytestmark = pytest.mark.ros

VALUES = load_params_file(os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml'), 'shaper')
EXACT = 1e-9  # the stream is the move, to rounding


class Probe(Node):
    """Sends velocity requests; records setpoints (with their arrival time) and status."""

    def __init__(self, context):
        super().__init__('assist_probe', context=context)
        self.setpoints = []  # (time_from_start [s], p, v, a)
        self.statuses = []
        self.create_subscription(JointTrajectoryPoint, 'setpoint', self._on_setpoint,
                                 QoSProfile(depth=10000))
        self.create_subscription(
            DiagnosticStatus, 'status', lambda m: self.statuses.append(
                {kv.key: kv.value for kv in m.values}),
            QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.pub = self.create_publisher(Float64, 'velocity_command', 10)

    def _on_setpoint(self, msg):
        d = msg.time_from_start
        self.setpoints.append((d.sec + d.nanosec * 1e-9, msg.positions[0], msg.velocities[0],
                               msg.accelerations[0]))


@pytest.fixture
def assisted(ros_context, spin_in_background, wait_until):
    """Return ``start(**overrides) -> (node, probe)``, both spinning."""
    def start(**changes):
        params = [Parameter(k, value=v) for k, v in dict(VALUES, **changes).items()]
        node = ShaperNode(context=ros_context, parameter_overrides=params)
        probe = Probe(ros_context)
        spin_in_background(node.stream_node)
        spin_in_background(node)
        spin_in_background(probe)
        wait_until(lambda: probe.pub.get_subscription_count() > 0 and len(probe.setpoints) > 10,
                   20.0, 'the probe never heard the shaper')
        return node, probe
    return start


class Tap:
    """Stands in for a node's publisher: keeps every message, then publishes it."""

    def __init__(self, publisher):
        self.publisher = publisher
        self.messages = []

    def publish(self, msg):
        """Keep ``msg`` and publish it."""
        self.messages.append(msg)
        self.publisher.publish(msg)


def test_requests_cruise_and_the_timeout_stops_with_the_stream_the_move(ros_context,
                                                                         manual_clock):
    # On the manual clock, with the node's timer callbacks called in their order at their
    # periods (the setpoint tick every sample period, the timeout check every
    # VELOCITY_CHECK_PERIOD) and the requests handed to their callback: the timeout
    # logic exactly, with no wall clock in it.
    timeout = 0.3
    params = [Parameter(k, value=v) for k, v in dict(
        VALUES, velocity_timeout=timeout, position_limits=[-1.0, 1.0]).items()]
    node = ShaperNode(clock=manual_clock, context=ros_context, parameter_overrides=params)
    try:
        setpoints = node._setpoint_pub = Tap(node._setpoint_pub)
        statuses = node._status_pub = Tap(node._status_pub)
        period = 1.0 / node.config.sample_rate
        check = round(VELOCITY_CHECK_PERIOD / period)  # ticks per timeout check
        repeat = round(0.1 / period)  # the operator repeats the request every 0.1 s
        assert check * period == pytest.approx(VELOCITY_CHECK_PERIOD, abs=1e-12)
        tick, last_request, decided = 0, None, None
        while tick == 0 or node.stream.moving:
            assert tick < 10 * round(1.0 / period), 'the timeout never stopped the assist'
            if tick < 15 * repeat and tick % repeat == 0:  # for about 1.5 s
                node._on_velocity(Float64(data=0.1))
                last_request = manual_clock.now
            if tick % check == 0:
                cruise = node.stream.last_move
                node._on_velocity_check()
                if decided is None and node.stream.last_move is not cruise:
                    decided = manual_clock.now  # the check that stopped the assist
            manual_clock.now += period
            node._on_tick()
            tick += 1
        move = node.stream.last_move
        rows = np.array([(m.time_from_start.sec + 1e-9 * m.time_from_start.nanosec,
                          m.positions[0], m.velocities[0], m.accelerations[0])
                         for m in setpoints.messages])
        moving = rows[:, 0] > 0.0
        t = rows[moving, 0]
        for column, expected in zip(rows[moving, 1:].T, move.sample(t), strict=True):
            assert np.max(np.abs(column - expected)) <= EXACT
        assert np.max(rows[:, 2]) == pytest.approx(0.1, abs=1e-12)  # the cruise was reached
        # The stop is decided at the first check at least the timeout after the last
        # request, so less than a check period later (to the rounding of the clock's
        # sums); the stop, the last shaped segment, begins the stream's lead after it:
        # twice its first guess of the planning time, as no change of this motion was
        # planned before (the repeated requests change nothing).
        assert timeout <= decided - last_request < timeout + VELOCITY_CHECK_PERIOD + EXACT
        assert node.stream.stalls == 0
        stop_start = move.starts[-2] + node.stream._start
        lead = max(2 * period, 2 * FIRST_RETARGET_COST)
        assert stop_start - decided == pytest.approx(lead, abs=EXACT)
        assert move.end_velocity == pytest.approx(0.0, abs=1e-9)
        assert rows[-1, 2] == 0.0 and rows[-1, 1] == move.end_position
        state = {kv.key: kv.value for kv in statuses.messages[-1].values}['state']
        assert state == 'idle'
    finally:
        node.destroy_node()


def test_a_non_finite_request_is_refused_and_the_stream_holds(assisted, wait_until):
    node, probe = assisted()
    probe.pub.publish(Float64(data=float('nan')))
    wait_until(lambda: 'not a finite velocity' in node.last_rejection, 10.0, 'no refusal')
    assert not node.stream.moving
    assert probe.setpoints[-1] == (0.0, 0.0, 0.0, 0.0)
