"""shaper_xy node: goals on goal_xy, both axes' setpoints, the queue, refusals, messages.

The node runs in this process on the manual clock of ``conftest.py``; the tests call its
callbacks (a tick, a goal) the way its executors would, and record what it publishes
(its publishers replaced by recorders), so nothing depends on how fast the machine is.
One test goes through the middleware. Every expected value comes from the core (the
two-axis planner, ``Move.sample``, ``trajectory.joint_points``).
"""

import math
import os
import signal
import subprocess

import installed
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_cmd_ros.config import XYShaperConfig, load_params_file
from shaped_cmd_ros.design import DesignError
from shaped_cmd_ros.nodes.shaper_xy import ShaperXYNode
from shaped_cmd_ros.nodes.streaming import SHUTDOWN_TIMEOUT
from shaped_cmd_ros.planners.xy import build
from shaped_cmd_ros.stream_xy import chain
from shaped_cmd_ros.timebase import STALL_PERIODS
from shaped_cmd_ros.trajectory import joint_points, quintic_sample

pytestmark = pytest.mark.ros

GANTRY = os.path.join(installed.CONFIG, 'xy_gantry.yaml')
VALUES = load_params_file(GANTRY, 'shaper_xy')
CFG = XYShaperConfig.from_values(VALUES)
PERIOD = 1.0 / CFG.x.sample_rate
#: Deviation across the line of a straight move's setpoints, relative to the largest
#: coordinate (rounding; 2.2e-16 m measured in test_stream_xy.py).
LINE = 1e-12
#: Slack on a per-axis limit over the samples: they are the move's exact values.
LIMIT = 1 + 1e-9
#: A rate [Hz] of joint_trajectory points at which the quintic interpolation reproduces
#: each axis of a straight PIC move of the gantry to 1e-6 m (test_trajectory.py's claim
#: for one axis at the same rate).
COARSEST = 20.0


_planners = {}


def planner(**changes):
    """Return the two-axis planner of the gantry's values with ``changes``, designed once."""
    key = repr(sorted(changes.items()))
    if key not in _planners:
        _planners[key] = build(*XYShaperConfig.from_values(dict(VALUES, **changes)).axes)
    return _planners[key]


class Recorder:
    """Stands in for a publisher: keeps every message."""

    def __init__(self):
        self.messages = []

    def publish(self, msg):
        """Keep ``msg``."""
        self.messages.append(msg)


def overrides(**changes):
    return [Parameter(k, value=v) for k, v in dict(VALUES, **changes).items()]


@pytest.fixture
def make_node(ros_context, manual_clock):
    nodes = []

    def make(pl=None, **changes):
        node = ShaperXYNode(clock=manual_clock, planner=pl or planner(), context=ros_context,
                            parameter_overrides=overrides(**changes))
        node.rec = {name: Recorder() for name in ('setpoint', 'trajectory', 'status')}
        node._setpoint_pub = node.rec['setpoint']
        node._trajectory_pub = node.rec['trajectory']
        node._status_pub = node.rec['status']
        node.publish_status()  # what it published at start-up, again to the recorders
        node.publish_trajectory()
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()


def ticks(node, clock, count=None):
    """Tick the stream every period (``count`` times, or until at rest); return the points."""
    out = []
    for _ in range(count or 10 ** 6):
        clock.now += PERIOD
        node._on_tick()
        out.append(node.rec['setpoint'].messages[-1])
        if count is None and not node.stream.moving:
            break
    return out


def arrays(points):
    return tuple(np.array([getattr(m, k) for m in points]) for k in
                 ('positions', 'velocities', 'accelerations'))


def _t(msg) -> float:
    return msg.time_from_start.sec + msg.time_from_start.nanosec * 1e-9


def status(node) -> dict:
    msg = node.rec['status'].messages[-1]
    return dict({kv.key: kv.value for kv in msg.values}, level=msg.level[0],
                message=msg.message)


def across(p, start, goal) -> float:
    d = np.subtract(goal, start)
    u = d / math.hypot(*d)
    q = p - start
    return float(np.max(np.abs(q[:, 0] * u[1] - q[:, 1] * u[0])))


def test_a_diagonal_goal_streams_both_axes_on_the_line_to_rest_at_the_goal(
        make_node, manual_clock):
    node = make_node()
    assert status(node)['straight'] == 'true' and status(node)['state'] == 'idle'
    node._on_goal(Point(x=0.8, y=0.6, z=5.0))  # z ignored
    s = status(node)
    assert (s['state'], s['goal'], s['method']) == ('moving', '[0.8, 0.6]', 'pic')
    move = node.stream.move
    points = ticks(node, manual_clock)
    p, v, a = arrays(points)
    assert p.shape[1] == 2
    worst = across(p, (0.0, 0.0), (0.8, 0.6))
    print(f'largest deviation from the line: {worst:.1e} m')
    assert worst <= LINE
    for i, axis in enumerate(CFG.axes):
        assert np.max(np.abs(v[:, i])) <= axis.max_velocity * LIMIT
        assert np.max(np.abs(a[:, i])) <= axis.max_acceleration * LIMIT
    # Each setpoint is the move at its own time_from_start.
    for msg in points[:-1:101]:
        t = msg.time_from_start.sec + msg.time_from_start.nanosec * 1e-9
        np.testing.assert_allclose(msg.positions, move.sample(t)[0], rtol=0, atol=1e-12)
    assert list(points[-1].positions) == [0.8, 0.6]
    assert list(points[-1].velocities) == [0.0, 0.0] == list(points[-1].accelerations)
    s = status(node)
    assert (s['state'], s['position']) == ('idle', '[0.8, 0.6]')
    assert float(s['move_time']) == move.duration


def test_a_goal_during_a_move_is_queued_and_starts_at_its_end(make_node, manual_clock):
    node = make_node()
    node._on_goal(Point(x=0.8, y=0.6))
    first = node.stream.move
    ticks(node, manual_clock, 200)
    node._on_goal(Point(x=0.0, y=0.9))
    node._on_goal(Point(x=-0.4, y=0.2))  # replaces the one before
    assert status(node)['queued'] == '[-0.4, 0.2]'
    second = node.stream.queued
    # joint_trajectory carries the move in progress, then the queued one, from its start.
    both = node.rec['trajectory'].messages[-1]
    assert both.points[-1].positions.tolist() == [-0.4, 0.2]
    t_end = both.points[-1].time_from_start
    assert t_end.sec + t_end.nanosec * 1e-9 == pytest.approx(
        first.duration + second.duration, abs=1e-9)
    stamp = both.header.stamp
    points = []
    while node.stream.started == 1:
        points += ticks(node, manual_clock, 1)
    # The poll re-sends the queued move alone once it began, stamped with its own start.
    node._on_stall()
    alone = node.rec['trajectory'].messages[-1]
    start_ns = (stamp.sec * 10 ** 9 + stamp.nanosec) + round(first.duration * 1e9)
    assert alone.header.stamp.sec * 10 ** 9 + alone.header.stamp.nanosec == \
        pytest.approx(start_ns, abs=2)
    points += ticks(node, manual_clock)
    p = arrays(points)[0]
    switch = next(k for k in range(1, len(points)) if _t(points[k]) < _t(points[k - 1]))
    assert across(p[:switch], (0.8, 0.6), (0.0, 0.0)) <= LINE
    assert across(p[switch:], (0.8, 0.6), (-0.4, 0.2)) <= LINE
    assert list(points[-1].positions) == [-0.4, 0.2]
    assert alone.points[0].positions.tolist() == [0.8, 0.6]


def test_refusals_name_the_reason_and_leave_the_motion(make_node, manual_clock):
    node = make_node(position_limits=[-1.0, 1.0, -0.5, 0.5])
    node._on_goal(Point(x=math.nan, y=0.0))
    assert 'not a finite point' in node.last_rejection
    node._on_goal(Point(x=0.2, y=0.7))
    assert node.last_rejection == ('goal_xy [0.2, 0.7] m refused: outside position_limits '
                                   '[-1.0, 1.0, -0.5, 0.5] (axis y)')
    assert status(node)['level'] == 1 and not node.stream.moving
    # A move that would pass outside on the way, though its goal is inside.
    torb = planner(method='torb')

    class Overshoot:
        method, command_length, straight = 'torb', 1.0, False

        def plan(self, start, goal):
            return chain(torb.plan(start, (0.95, 0.0)), torb.plan((0.95, 0.0), goal))

    node = make_node(Overshoot(), position_limits=[-1.0, 0.9, -0.5, 0.5])
    node._on_goal(Point(x=0.5, y=0.0))
    assert 'would pass [0.0, 0.95] m' in node.last_rejection
    assert node.last_rejection.endswith('(axis x)') and not node.stream.moving

    class Failing:
        method, command_length, straight = 'pic', 1.0, True

        def plan(self, *_):
            raise DesignError('no command meets the limits')

    node = make_node(Failing())
    node._on_goal(Point(x=0.5, y=0.0))
    assert 'no command meets the limits' in node.last_rejection
    assert node.publish_diagnostics().status[0].level[0] == 2


def test_different_modes_both_axes_finish_together_within_their_limits(
        make_node, manual_clock):
    node = make_node(planner(natural_frequencies_y=[3.1321]), natural_frequencies_y=[3.1321])
    assert status(node)['straight'] == 'false'
    node._on_goal(Point(x=1.0, y=0.4))
    p, v, a = arrays(ticks(node, manual_clock))
    for i, axis in enumerate(CFG.axes):
        assert np.max(np.abs(v[:, i])) <= axis.max_velocity * LIMIT
        assert np.max(np.abs(a[:, i])) <= axis.max_acceleration * LIMIT
    last = [int(np.flatnonzero(v[:, i])[-1]) for i in range(2)]
    assert last[0] == last[1] == len(v) - 2  # both move up to the last period


def test_a_stall_pauses_the_move_and_re_sends_it_shifted_by_the_stall(make_node,
                                                                       manual_clock):
    node = make_node()
    node._on_goal(Point(x=0.8, y=0.6))
    sent = node.rec['trajectory'].messages[-1].header.stamp
    before = ticks(node, manual_clock, 100)[-1]
    manual_clock.now += 10 * STALL_PERIODS * PERIOD
    after = ticks(node, manual_clock, 1)[0]
    assert _t(after) == pytest.approx(_t(before) + PERIOD, abs=1e-9)  # paused, no jump
    node._on_stall()
    shifted = node.rec['trajectory'].messages[-1].header.stamp
    shift = (shifted.sec - sent.sec) * 10 ** 9 + shifted.nanosec - sent.nanosec
    assert shift == pytest.approx(node.stream.stalled_time * 1e9, abs=2)
    node.publish_status()  # as its one-second timer does
    assert status(node)['stalls'] == '1'
    diagnostics = {kv.key: kv.value for kv in node.publish_diagnostics().status[0].values}
    assert diagnostics['stalls'] == '1' and diagnostics['state'] == 'moving'


def test_joint_trajectory_reproduces_each_axis_under_quintic_interpolation(
        make_node, manual_clock):
    node = make_node(trajectory_rate=COARSEST)
    initial = node.rec['trajectory'].messages[-1]
    assert initial.joint_names == ['trolley_x', 'trolley_y'] and len(initial.points) == 1
    node._on_goal(Point(x=0.8, y=-0.6))
    msg = node.rec['trajectory'].messages[-1]
    move = node.stream.move
    tp, p, v, a = joint_points((move.x, move.y), COARSEST)
    assert [list(pt.positions) for pt in msg.points] == p.tolist()
    assert [list(pt.accelerations) for pt in msg.points] == a.tolist()
    t = np.linspace(0.0, move.duration, 20001)
    for i, axis in enumerate((move.x, move.y)):
        got = quintic_sample(tp, p[:, i], v[:, i], a[:, i], t)[0]
        error = float(np.max(np.abs(got - axis.sample(t)[0])))
        print(f'axis {i}: {error:.1e} m at {COARSEST:g} Hz')
        assert error < 1e-6


def test_wind_down_drops_the_queued_goal_and_ends_the_move(make_node, manual_clock):
    node = make_node()
    assert node.wind_down() == 0.0 and node.at_rest
    node._closing = False
    node._on_goal(Point(x=0.3, y=0.3))
    ticks(node, manual_clock, 50)
    node._on_goal(Point(x=0.6, y=0.0))
    assert node.wind_down() == SHUTDOWN_TIMEOUT and node.stream.queued is None
    node._on_goal(Point(x=0.1, y=0.1))
    assert 'shutting down' in node.last_rejection
    assert list(ticks(node, manual_clock)[-1].positions) == [0.3, 0.3] and node.at_rest


def test_parameter_changes_are_designed_before_they_are_accepted(make_node, manual_clock):
    node = make_node()
    result = node.set_parameters([Parameter('max_velocity', value=[0.2, 0.1])])[0]
    assert result.successful, result.reason
    assert node.planner is not planner() and node.planner.limits[1].max_velocity == 0.1
    refused = node.set_parameters([Parameter('natural_frequencies_y', value=[-1.0])])[0]
    assert not refused.successful and "'natural_frequencies_y'" in refused.reason
    assert '(axis y)' in refused.reason and node.last_rejection.endswith(refused.reason)
    node._on_goal(Point(x=0.8, y=0.0))
    ticks(node, manual_clock, 100)
    limits = node.set_parameters([Parameter('position_limits', value=[-1.0, 0.5, -1.0, 1.0])])
    assert not limits[0].successful and 'on axis x' in limits[0].reason
    names = node.set_parameters([Parameter('joint_names', value=['bridge', 'trolley'])])[0]
    assert names.successful and node.config.joint_names == ('bridge', 'trolley')


def test_one_number_is_taken_for_both_axes_at_start_up_and_at_run_time(make_node):
    """A double for a ``one_for_all`` list is the list of that value, a double[].

    As ``max_acceleration: 0.9`` in YAML gives it at start-up, and ``ros2 param set
    max_velocity 0.2`` at run time.
    """
    node = make_node(max_acceleration=0.5)
    value = node.get_parameter('max_acceleration')
    assert value.type_ == Parameter.Type.DOUBLE_ARRAY and list(value.value) == [0.5]
    assert [a.max_acceleration for a in node.config.axes] == [0.5, 0.5]
    result = node.set_parameters([Parameter('max_velocity', value=0.2)])[0]
    assert result.successful, result.reason
    assert list(node.get_parameter('max_velocity').value) == [0.2]
    assert [a.max_velocity for a in node.config.axes] == [0.2, 0.2]
    refused = node.set_parameters([Parameter('max_velocity', value='fast')])[0]
    assert not refused.successful and "'max_velocity'" in refused.reason


def test_goal_xy_and_setpoint_through_the_middleware(
        ros_context, spin_in_background, wait_until):
    node = ShaperXYNode(planner=planner(), context=ros_context,
                        parameter_overrides=overrides())
    probe = Node('probe_xy', context=ros_context)
    got, trajectories = [], []
    probe.create_subscription(JointTrajectoryPoint, 'setpoint', got.append,
                              QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    probe.create_subscription(JointTrajectory, 'joint_trajectory', trajectories.append,
                              QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    goal = probe.create_publisher(Point, 'goal_xy', 10)
    spin_in_background(node)
    spin_in_background(node.stream_node)
    spin_in_background(probe)
    wait_until(lambda: got and trajectories, message='no setpoint or trajectory')
    wait_until(lambda: goal.get_subscription_count() == 1, message='goal_xy not matched')
    goal.publish(Point(x=0.2, y=0.1))
    wait_until(lambda: len(trajectories) >= 2, message='no move')
    wait_until(lambda: not node.stream.moving and list(got[-1].positions) == [0.2, 0.1],
               timeout=30.0, message='not at rest at the goal')
    assert trajectories[-1].joint_names == ['trolley_x', 'trolley_y']


@pytest.mark.slow
def test_the_executable_ends_the_move_in_progress_on_sigterm_then_exits(
        ros_context, spin_in_background, wait_until):
    """SIGTERM mid-move, a goal queued: the move ends at rest at its goal, exit code 0."""
    probe = Node('probe_exe', context=ros_context)
    got, statuses = [], []
    probe.create_subscription(JointTrajectoryPoint, 'setpoint', got.append,
                              QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    probe.create_subscription(DiagnosticStatus, 'status', statuses.append, QoSProfile(
        depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    goal = probe.create_publisher(Point, 'goal_xy', 10)
    spin_in_background(probe)
    proc = subprocess.Popen(
        [installed.executable('shaper_xy_node'), '--ros-args', '--params-file', GANTRY],
        env=installed.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: goal.get_subscription_count() > 0 and got, 60.0,
                   'the node did not start')
        goal.publish(Point(x=0.8, y=0.6))
        wait_until(lambda: _t(got[-1]) > 0.5, 30.0, 'no move')
        goal.publish(Point(x=0.0, y=0.0))  # queued, then dropped by the signal
        wait_until(lambda: any(kv.key == 'queued' and kv.value == '[0.0, 0.0]'
                               for kv in statuses[-1].values), 30.0, 'not queued')
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'the queued goal dropped' in err, err
    wait_until(lambda: list(got[-1].positions) == [0.8, 0.6], 5.0, 'not at rest at the goal')
    assert list(got[-1].velocities) == [0.0, 0.0]
