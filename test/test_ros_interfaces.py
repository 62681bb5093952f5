"""The nodes' ROS interfaces beyond the stream and the simulation themselves.

QoS overrides, /diagnostics, stalls, simulated time, debug logs, joint_trajectory out of
the shaper and into the plant.

In-process nodes in the isolated domain of ``conftest.py``; where time matters, the
manual clock of ``conftest.py`` or a simulated ``/clock`` moves it, so nothing here
depends on how fast the machine is.
"""

import os
import subprocess

import installed
import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.logging import LoggingSeverity, set_logger_level
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_cmd_ros import timebase
from shaped_cmd_ros.config import ShaperConfig, load_params_file
from shaped_cmd_ros.design import DesignError
from shaped_cmd_ros.nodes.plant import MAX_CATCH_UP, PlantNode
from shaped_cmd_ros.nodes.shaper import ShaperNode
from shaped_cmd_ros.nodes.streaming import trajectory_message
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.timebase import STALL_PERIODS
from shaped_cmd_ros.trajectory import points

pytestmark = pytest.mark.ros

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
GANTRY = os.path.join(installed.CONFIG, 'xy_gantry.yaml')
SHAPER = load_params_file(QUINTUPLE, 'shaper')
PLANT = load_params_file(QUINTUPLE, 'plant')
CFG = ShaperConfig.from_values(SHAPER)
PERIOD = 1.0 / CFG.sample_rate
DT = 1.0 / PLANT['rate']
BEST_EFFORT = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def overrides(values, **changes):
    return [Parameter(k, value=v) for k, v in dict(values, **changes).items()]


def ns(stamp) -> int:
    return stamp.sec * 10 ** 9 + stamp.nanosec


def status_of(array) -> dict:
    """Return the only status of a DiagnosticArray as a dict with level and message."""
    (status,) = array.status
    return dict({kv.key: kv.value for kv in status.values}, level=status.level[0],
                message=status.message, name=status.name, hardware_id=status.hardware_id)


@pytest.fixture(scope='module')
def pic():
    return make_planner(CFG)


class Probe(Node):
    """Records setpoints, trajectories, joint_states and the log lines of both nodes."""

    def __init__(self, context, name='probe'):
        super().__init__(name, context=context)
        self.setpoints, self.trajectories, self.states, self.logs = [], [], [], []
        self.create_subscription(JointTrajectoryPoint, 'setpoint', self.setpoints.append,
                                 RELIABLE)
        self.create_subscription(JointTrajectory, 'joint_trajectory', self.trajectories.append,
                                 LATCHED)
        self.create_subscription(JointState, 'joint_states', self.states.append, RELIABLE)
        self.create_subscription(Log, '/rosout', self.logs.append, RELIABLE)
        self.goal = self.create_publisher(Float64, 'goal', 10)
        self.clock = self.create_publisher(Clock, '/clock', 10)
        self.trajectory = self.create_publisher(JointTrajectory, 'joint_trajectory', LATCHED)

    def lines(self, node, level, text=''):
        """Return the log lines of ``node`` at ``level`` that contain ``text``."""
        return [m.msg for m in self.logs if m.name == node and m.level == level
                and text in m.msg]


# -- 1. QoS overrides ----------------------------------------------------------------

@pytest.mark.parametrize('override', [None, 'best_effort'])
def test_qos_overrides_set_the_setpoint_publisher_and_show_as_parameters(
        ros_context, spin_in_background, wait_until, override):
    name = 'qos_overrides./setpoint.publisher.reliability'
    extra = {} if override is None else {name: override,
                                         'qos_overrides./setpoint.publisher.depth': 1}
    node = ShaperNode(context=ros_context, parameter_overrides=overrides(SHAPER, **extra))
    assert node.get_parameter(name).value == (override or 'reliable')
    assert node.describe_parameter(name).read_only
    assert node.get_parameter('qos_overrides./setpoint.publisher.depth').value == \
        (10 if override is None else 1)
    probe = Node('qos_probe', context=ros_context)
    best, reliable = [], []
    probe.create_subscription(JointTrajectoryPoint, 'setpoint', best.append, BEST_EFFORT)
    probe.create_subscription(JointTrajectoryPoint, 'setpoint', reliable.append, RELIABLE)
    spin_in_background(node.stream_node)
    spin_in_background(node, probe)
    wait_until(lambda: len(best) > 100, 20.0, 'the best-effort subscriber')
    if override:  # a reliable subscriber cannot match a best-effort publisher
        assert not reliable
    else:  # the default serves both
        wait_until(lambda: len(reliable) > 100, 20.0, 'the reliable subscriber')


def test_the_plants_subscription_takes_overrides_too(ros_context):
    name = 'qos_overrides./crane1/setpoint.subscription.reliability'
    node = PlantNode(context=ros_context, namespace='/crane1',
                     parameter_overrides=overrides(PLANT, **{name: 'reliable'}))
    try:
        assert node.get_parameter(name).value == 'reliable'
        assert node.get_parameter('qos_overrides./crane1/setpoint.subscription.depth') \
            .value == 1  # the default: only the newest setpoint counts
    finally:
        node.destroy_node()


@pytest.mark.parametrize('exe, config', [('shaper_node', QUINTUPLE),
                                         ('shaper_xy_node', GANTRY)])
def test_a_bad_qos_override_is_one_error_line(exe, config):
    proc = subprocess.run(
        [installed.executable(exe), '--ros-args', '--params-file', config,
         '-p', 'qos_overrides./setpoint.publisher.reliability:=sometimes'],
        env=installed.env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count('\n') == 1, proc.stderr
    assert f"{exe}: error: parameter 'qos_overrides./setpoint.publisher'" in proc.stderr


# -- 2. /diagnostics and 3. stalls -----------------------------------------------------

class FailingPlanner:
    """A planner whose every design fails."""

    method = 'pic'
    command_length = 1.0

    def plan(self, *_):
        """Fail."""
        raise DesignError('no command meets the limits')


def test_shaper_diagnostics_levels_on_a_manual_clock(ros_context, manual_clock, pic):
    node = ShaperNode(clock=manual_clock, planner=pic, context=ros_context,
                      parameter_overrides=overrides(SHAPER))
    try:
        def period(samples, seconds=1.0):
            for _ in range(samples):
                node._on_tick()
            manual_clock.now += seconds
            return status_of(node.publish_diagnostics())

        ok = period(500)
        assert (ok['level'], ok['achieved_rate'], ok['samples']) == (0, '500.000', '500')
        assert ok['name'] == 'shaper: setpoint stream' and ok['hardware_id'] == '/shaper'
        slow = period(494)  # 98.8 % of sample_rate
        assert slow['level'] == 1 and 'below 99 % of 500 Hz' in slow['message']
        assert period(495)['level'] == 0  # 99 %: OK
        node._on_goal(Float64(data=float('nan')))
        refused = period(500)
        assert refused['level'] == 1 and refused['goals_refused'] == '1'
        assert period(500)['level'] == 0  # per period
        node._planner = FailingPlanner()
        node._on_goal(Float64(data=0.3))
        failed = period(500)
        assert failed['level'] == 2 and 'no command meets the limits' in failed['message']
        assert failed['design_failures'] == '1'
        node._planner = pic
        assert period(500)['level'] == 0
        # A stall of the stream mid-move: counted, in the status too.
        node._on_goal(Float64(data=0.3))
        period(10, PERIOD)
        manual_clock.now += 10 * STALL_PERIODS * PERIOD
        stalled = period(1, 0.0)
        assert stalled['stalls'] == '1' and stalled['state'] == 'moving'
        # The gap less one period, after the period of the last sample before it.
        assert float(stalled['stalled_time']) == pytest.approx(
            10 * STALL_PERIODS * PERIOD, abs=1e-9)
    finally:
        node.destroy_node()


def test_plant_diagnostics_and_stall_warnings_are_rate_limited(
        ros_context, spin_in_background, wait_until, manual_clock):
    """At rest, stall after stall: one warning, then one per 10 s with the count."""
    plant = PlantNode(clock=manual_clock, context=ros_context,
                      parameter_overrides=overrides(PLANT))
    probe = Probe(ros_context)
    spin_in_background(probe)
    plant._on_timer()  # the first step
    for _ in range(100):
        manual_clock.now += DT
        plant._on_timer()
    ok = status_of(plant.publish_diagnostics())
    assert ok['level'] == 0 and ok['stalls'] == '0' and ok['name'] == 'plant: simulation'
    assert float(ok['real_time_factor']) == pytest.approx(1.0, abs=0.011)  # 101 steps
    stalls = []
    for gap in (1.0, 1.0, 1.0, 1.0, 1.0, 6.0):  # every one more than MAX_CATCH_UP
        manual_clock.now += gap
        plant._on_timer()
        stalls.append(round((gap - MAX_CATCH_UP) * 1e3))
    report = status_of(plant.publish_diagnostics())
    assert report['level'] == 1 and report['stalls'] == '6'
    assert report['dropped_steps'] == str(sum(stalls))  # [ms] = steps at 1 kHz
    warned = lambda: probe.lines('plant', Log.WARN, 'behind the clock')  # noqa: E731
    wait_until(lambda: len(warned()) == 2, 10.0, 'two warnings')
    assert warned()[0].startswith(f'fell {stalls[0]} ms behind the clock')
    assert warned()[1].startswith(f'fell behind the clock 5 times since the last report: '
                                  f'paused the simulation for {sum(stalls[1:])} ms in all, '
                                  f'the longest {stalls[-1]} ms')
    assert plant.stalls == 6


# -- 4. simulated time ---------------------------------------------------------------

def test_both_nodes_follow_a_simulated_clock(ros_context, spin_in_background, wait_until, pic):
    shaper = ShaperNode(planner=pic, context=ros_context,
                        parameter_overrides=overrides(SHAPER, use_sim_time=True))
    plant = PlantNode(context=ros_context,
                      parameter_overrides=overrides(PLANT, use_sim_time=True))
    probe = Probe(ros_context)
    spin_in_background(shaper.stream_node)
    spin_in_background(shaper, plant, probe)
    now = [100 * 10 ** 9]

    def advance(seconds, step=1e-3):
        for _ in range(round(seconds / step)):
            now[0] += round(step * 1e9)
            probe.clock.publish(Clock(clock=Time(nanoseconds=now[0]).to_msg()))
            wait_until(lambda: shaper.get_clock().now().nanoseconds == now[0]
                       and plant.get_clock().now().nanoseconds == now[0], 10.0, '/clock')

    advance(0.02)
    wait_until(lambda: probe.setpoints and probe.states and probe.trajectories, 10.0, 'start')
    probe.goal.publish(Float64(data=0.3))
    wait_until(lambda: len(probe.trajectories) == 2, 10.0, 'the trajectory')
    assert ns(probe.trajectories[1].header.stamp) == now[0]  # the start: simulated time
    # The clock stands still: so do the stream and the simulation.
    setpoints, steps = len(probe.setpoints), plant.steps
    wait_until(lambda: probe.setpoints and probe.setpoints[-1].time_from_start.sec == 0
               and len(probe.states) == plant.steps, 10.0, 'the last messages')
    sent = len(probe.setpoints)
    probe.goal.publish(Float64(data=0.3))  # a no-op: gives the executors time to run
    wait_until(lambda: len(probe.setpoints) == sent, 1.0)
    assert len(probe.setpoints) - setpoints <= 1 and plant.steps == steps
    start = now[0]
    advance(0.1)
    wait_until(lambda: len(probe.states) == plant.steps, 10.0, 'joint_states')
    last = probe.setpoints[-1].time_from_start
    assert 0.1 - 2 * PERIOD <= last.sec + 1e-9 * last.nanosec <= 0.1
    assert plant.steps == steps + 100  # 1 kHz of simulated time
    assert ns(probe.states[-1].header.stamp) == start + 10 ** 8  # stamped in simulated time
    # A jump of /clock is a stall of the stream: the move is sent again, shifted by it.
    before = shaper.stream.stalled_time
    advance(10 * STALL_PERIODS * PERIOD, step=10 * STALL_PERIODS * PERIOD)
    wait_until(lambda: len(probe.trajectories) == 3, 10.0, 'the re-sent trajectory')
    shift = shaper.stream.stalled_time - before
    assert shift == pytest.approx((10 * STALL_PERIODS - 1) * PERIOD, abs=1e-9)
    first, again = probe.trajectories[1:]
    assert ns(again.header.stamp) - ns(first.header.stamp) == pytest.approx(shift * 1e9, abs=2)
    assert again.points == first.points


def test_use_sim_time_is_read_at_start_up_only(ros_context):
    node = PlantNode(context=ros_context, parameter_overrides=overrides(PLANT))
    try:
        result = node.set_parameters([Parameter('use_sim_time', value=True)])[0]
        assert not result.successful and 'set it at start-up' in result.reason
        assert node.get_parameter('use_sim_time').value is False
    finally:
        node.destroy_node()


# -- 5. debug logs -------------------------------------------------------------------

def test_debug_logs_tell_the_decisions_and_never_the_samples(
        ros_context, spin_in_background, wait_until, pic):
    set_logger_level('shaper', LoggingSeverity.DEBUG)
    try:
        node = ShaperNode(planner=pic, context=ros_context, parameter_overrides=overrides(SHAPER))
        probe = Probe(ros_context)
        spin_in_background(node.stream_node)
        spin_in_background(node, probe)
        wait_until(lambda: probe.goal.get_subscription_count() and probe.setpoints, 20.0)
        debug = lambda text='': probe.lines('shaper', Log.DEBUG, text)  # noqa: E731
        probe.goal.publish(Float64(data=0.3))
        wait_until(lambda: debug('goal 0.3 m taken'), 10.0, 'the goal')
        move = node.stream.last_move
        assert debug('goal 0.3') == [f'goal 0.3 m taken: pic move from 0.0 m to 0.3 m, '
                                     f'{move.duration:.6f} s']
        probe.goal.publish(Float64(data=0.1))
        wait_until(lambda: debug('goal 0.1 m taken'), 10.0, 'the retarget')
        assert 'retargeted, switching at t = ' in debug('goal 0.1')[0]
        node.set_parameters([Parameter('max_velocity', value=0.25)])
        wait_until(lambda: debug('parameters set'), 10.0, 'the change')
        assert debug('parameters') == ['parameters set: max_velocity = 0.25']
        node.wind_down()
        wait_until(lambda: debug('stop:'), 10.0, 'the stop')
        samples = len(probe.setpoints)
        wait_until(lambda: len(probe.setpoints) > samples + 200, 20.0, 'more samples')
        # One line per decision (a stall of the stream, on a busy machine, is one too),
        # none per sample.
        decisions = [m for m in debug() if not m.startswith('stall of the stream')]
        assert len(decisions) == 4, decisions
        assert len(debug()) - 4 <= node.stream.stalls
    finally:
        set_logger_level('shaper', LoggingSeverity.UNSET)


# -- 6. joint_trajectory from the shaper ------------------------------------------------

def arrays(msg):
    """Return t [s], p, v, a of a JointTrajectory's points."""
    rows = [(ns(p.time_from_start) * 1e-9, p.positions[0], p.velocities[0],
             p.accelerations[0]) for p in msg.points]
    return tuple(np.array(c) for c in zip(*rows, strict=True))


def test_the_shaper_publishes_each_move_as_a_joint_trajectory(
        ros_context, spin_in_background, wait_until, monkeypatch):
    # No stall of the stream here (a busy machine makes some in-process), so that every
    # message is a move's own; the re-sent ones are the simulated-time test's.
    monkeypatch.setattr(timebase, 'STALL_PERIODS', 10 ** 9)
    node = ShaperNode(context=ros_context, parameter_overrides=overrides(
        SHAPER, joint_name='bridge_x', trajectory_rate=50.0))
    spin_in_background(node.stream_node)
    spin_in_background(node)
    probe = Probe(ros_context)  # late: the latched rest at initial_position still comes
    spin_in_background(probe)
    wait_until(lambda: probe.trajectories and probe.goal.get_subscription_count(), 20.0)
    rest = probe.trajectories[0]
    assert list(rest.joint_names) == ['bridge_x'] and len(rest.points) == 1
    assert arrays(rest)[1:] == ([0.0], [0.0], [0.0])
    before = node.get_clock().now().nanoseconds
    probe.goal.publish(Float64(data=0.3))
    wait_until(lambda: len(probe.trajectories) == 2, 10.0, 'the move')
    after = node.get_clock().now().nanoseconds
    first = probe.trajectories[1]
    assert before <= ns(first.header.stamp) <= after  # the move's start, ROS clock
    move = node.stream.last_move
    want = points(move, 50.0)
    got = arrays(first)
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=5e-10)  # ns of the message
    for g, w in zip(got[1:], want[1:], strict=True):
        np.testing.assert_array_equal(g, w)
    assert len(first.points) < move.duration * 50.0 + 10  # the cruise has no points
    probe.goal.publish(Float64(data=0.1))
    wait_until(lambda: len(probe.trajectories) == 3, 10.0, 'the retarget')
    retarget = probe.trajectories[2]
    assert retarget.header.stamp == first.header.stamp  # one time base
    switch = float(np.max(arrays(first)[0][np.isin(arrays(first)[0], arrays(retarget)[0])
                                           & (arrays(first)[0] <= 1.5)]))
    shared = [p for p in first.points if ns(p.time_from_start) * 1e-9 <= switch]
    assert retarget.points[:len(shared)] == shared
    assert arrays(retarget)[1][-1] == pytest.approx(0.1, abs=1e-9)
    node.wind_down()
    wait_until(lambda: len(probe.trajectories) == 4, 10.0, 'the stop')
    stop = probe.trajectories[3]
    assert stop.header.stamp == first.header.stamp
    assert arrays(stop)[2][-1] == 0.0 and arrays(stop)[3][-1] == 0.0
    assert node.get_parameter('joint_name').value == 'bridge_x'


# -- 7. the plant's input: trajectory ----------------------------------------------------

def test_the_plant_samples_the_trajectory_on_its_own_clock(
        ros_context, spin_in_background, wait_until, manual_clock, pic):
    plant = PlantNode(clock=manual_clock, context=ros_context,
                      parameter_overrides=overrides(PLANT, input='trajectory'))
    probe = Probe(ros_context)
    spin_in_background(plant, probe)
    wait_until(lambda: plant.steps == 1 and probe.states, 20.0, 'the first step')
    bad = trajectory_message((pic.plan(0.0, 0.1),), 0, ('a',), 50.0)
    bad.joint_names = ['a', 'b']
    probe.trajectory.publish(bad)
    wait_until(lambda: probe.lines('plant', Log.WARN, 'ignoring trajectory'), 10.0)
    assert 'expected one joint' in probe.lines('plant', Log.WARN)[-1]
    move = pic.plan(0.0, 0.1)
    # Stamp 0: the trajectory starts at its arrival, on the plant's (frozen) clock.
    probe.trajectory.publish(trajectory_message((move,), 0, ('trolley',), 50.0))
    wait_until(lambda: plant.trajectories == 1, 10.0, 'the trajectory')
    start = plant._trajectory.start
    mark = len(probe.states)
    end = plant.steps + round((move.duration + 0.05) / DT)
    while plant.steps < end:
        manual_clock.now += 10 * DT  # ten steps a callback
        wait_until(lambda n=plant.steps: plant.steps > n, 10.0, 'steps')
    wait_until(lambda: len(probe.states) == plant.steps, 10.0, 'joint_states')
    states = probe.states[mark:]
    t = np.array([(ns(m.header.stamp) - plant._anchor - start) * 1e-9 for m in states])
    q = np.array([m.position[0] for m in states])
    v = np.array([m.velocity[0] for m in states])
    p_exact, v_exact, _ = move.sample(t)
    # The spline at 50 Hz reproduces the move to well under 1e-6 m (test_trajectory);
    # holding its acceleration over each 1 ms step adds jerk dt^3 / 6, about 1e-9 m.
    np.testing.assert_allclose(q, p_exact, rtol=0, atol=2e-6)
    np.testing.assert_allclose(v, v_exact, rtol=0, atol=2e-5)
    assert q[-1] == pytest.approx(0.1, abs=1e-9) and plant.receiving
    assert np.max(np.abs([m.position[1] for m in states])) > 1e-3  # it did swing
