"""shaper node, operator assist: velocity_command in, a shaped cruise and stop out.

The node runs in this process as ``shaper_node`` spins it (the stream node on a thread of
its own); a probe sends requests and records the setpoints. Every expected value comes
from the core: the node's final move, sampled at the published times.
"""

import os
import time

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


def test_requests_cruise_and_the_timeout_stops_with_the_stream_the_move(assisted,
                                                                         wait_until):
    node, probe = assisted(velocity_timeout=0.3, position_limits=[-1.0, 1.0])
    mark = len(probe.setpoints)
    # The operator holds 0.1 m/s, repeating it every 0.1 s, for about 1.5 s.
    for _ in range(15):
        sent = time.monotonic()  # the stream's clock too
        probe.pub.publish(Float64(data=0.1))
        time.sleep(0.1)
    # The last request as the stream took it, on its own clock (not as it was sent: the
    # delivery in between is the middleware's, and a busy machine stretches it).
    wait_until(lambda: node.stream._request_time >= sent, 0.25, 'the last request')
    last_request = node.stream._request_time
    wait_until(lambda: not node.stream.moving, 10.0, 'the timeout never stopped the assist')
    wait_until(lambda: probe.setpoints[-1][0] == 0.0, 5.0, 'no rest setpoint')
    move = node.stream.last_move
    rows = np.array(probe.setpoints[mark:])
    moving = rows[:, 0] > 0.0
    t = rows[moving, 0]
    for column, expected in zip(rows[moving, 1:].T, move.sample(t), strict=True):
        assert np.max(np.abs(column - expected)) <= EXACT
    assert np.max(rows[:, 2]) == pytest.approx(0.1, abs=1e-12)  # the cruise was reached
    # The stop: the last shaped segment, begun no sooner than the timeout after the last
    # request and at most the check period, the stream's lead and a margin later.
    stop_start = move.starts[-2] + node.stream._start
    assert 0.3 <= stop_start - last_request
    # The stream's own stalls shift the move's time base later (a busy machine): the
    # time they account for is not the node's delay.
    assert stop_start - node.stream.stalled_time - last_request <= \
        0.3 + VELOCITY_CHECK_PERIOD + 0.2
    assert move.end_velocity == pytest.approx(0.0, abs=1e-9)
    assert rows[-1, 2] == 0.0 and rows[-1, 1] == move.end_position
    assert probe.statuses[-1]['state'] == 'idle'


def test_a_non_finite_request_is_refused_and_the_stream_holds(assisted, wait_until):
    node, probe = assisted()
    probe.pub.publish(Float64(data=float('nan')))
    wait_until(lambda: 'not a finite velocity' in node.last_rejection, 10.0, 'no refusal')
    assert not node.stream.moving
    assert probe.setpoints[-1] == (0.0, 0.0, 0.0, 0.0)
