"""shaper node: the setpoint stream, goals, parameters, bad input and shutdown.

The node runs in this process, spun by background executors as ``shaper_node`` spins it
(the stream node on a thread of its own), in the isolated domain of ``conftest.py``; a
probe node sends goals and records what the node publishes. Every expected value comes
from the core (``make_planner``, ``Move.sample``) at the times the node published.
"""

import dataclasses
import math
import os
import signal
import subprocess
import threading
import time

import installed
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectoryPoint

from shaped_cmd_ros.analysis import sample_times
from shaped_cmd_ros.config import (
    SHAPER_PARAMS,
    ConfigError,
    ShaperConfig,
    load_params_file,
    rule,
)
from shaped_cmd_ros.nodes.params import (
    ROS_TYPES,
    declare_params,
    read_config,
    read_params,
    validate_changes,
)
from shaped_cmd_ros.nodes.shaper import ShaperNode
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.residual import residual

pytestmark = pytest.mark.ros  # the nodes, the middleware and the install

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
VALUES = load_params_file(QUINTUPLE, 'shaper')
CFG = ShaperConfig.from_values(VALUES)
RATE = CFG.sample_rate
EXACT = 1e-9  # the stream is the design, to rounding


@pytest.fixture(scope='module')
def pic():
    """Return the planner of the quintuple config, as the node designs it."""
    return make_planner(CFG)


# -- parameters ---------------------------------------------------------------------------

def overrides(**changes):
    return [Parameter(k, value=v) for k, v in dict(VALUES, **changes).items() if v is not None]


def test_every_parameter_is_declared_with_its_descriptor(ros_context):
    node = Node('described', context=ros_context, parameter_overrides=overrides())
    try:
        declare_params(node, SHAPER_PARAMS)
        for param in SHAPER_PARAMS:
            d = node.describe_parameter(param.name)
            assert d.description == param.description
            assert d.read_only == param.read_only and not d.dynamic_typing
            # The table's type, declared and stored: never inferred from the value.
            assert d.type == ROS_TYPES[param.kind] == node.get_parameter(param.name).type_.value
            # A range where the closed interval is the whole rule, else none (> 0 is
            # not one); the rule is stated in the constraints either way.
            ranges = d.floating_point_range
            if param.kind == 'double' and param.above is None and (
                    param.low is not None or param.high is not None):
                low = -math.inf if param.low is None else param.low
                high = math.inf if param.high is None else param.high
                assert (ranges[0].from_value, ranges[0].to_value) == (low, high)
            else:
                assert not ranges
            if param.kind == 'double':
                assert rule(param) in d.additional_constraints
        assert 'required' in node.describe_parameter('max_velocity').additional_constraints
        assert read_config(node, SHAPER_PARAMS, ShaperConfig) == CFG
    finally:
        node.destroy_node()


def test_an_integer_for_a_double_is_accepted_and_a_missing_required_value_is_named(
        ros_context):
    node = Node('typed', context=ros_context, parameter_overrides=overrides(
        max_acceleration=1, natural_frequencies=None))
    try:
        declare_params(node, SHAPER_PARAMS)
        values = read_params(node, SHAPER_PARAMS)
        assert values['natural_frequencies'] is None and values['max_acceleration'] == 1
        with pytest.raises(ConfigError, match="'natural_frequencies': is required"):
            read_config(node, SHAPER_PARAMS, ShaperConfig)
        checked = validate_changes(node, SHAPER_PARAMS, [
            Parameter('natural_frequencies', value=[4.71])], ShaperConfig.from_values)
        assert checked.result.successful and checked.built.max_acceleration == 1.0
        refused = validate_changes(node, SHAPER_PARAMS, [
            Parameter('natural_frequencies', value=[4.71]),
            Parameter('method', value='fast')], ShaperConfig.from_values)
        assert not refused.result.successful and refused.built is None
        assert "parameter 'method'" in refused.result.reason
        other = validate_changes(node, SHAPER_PARAMS, [Parameter('use_sim_time', value=True)],
                                 ShaperConfig.from_values)
        assert other.result.successful and other.built is None  # left to rclpy
    finally:
        node.destroy_node()


# -- the node -----------------------------------------------------------------------------

class Probe(Node):
    """Sends goals; records setpoints, status and the shaper's log lines."""

    def __init__(self, context):
        super().__init__('probe', context=context)
        self.setpoints = []  # (time_from_start [ns], p, v, a)
        self.statuses = []  # {key: value} with 'level' and 'message'
        self.logs = []
        self.create_subscription(JointTrajectoryPoint, 'setpoint', self._on_setpoint,
                                 QoSProfile(depth=10000))
        self.create_subscription(
            DiagnosticStatus, 'status', self._on_status,
            QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_subscription(Log, '/rosout', self._on_log, QoSProfile(depth=1000))
        self.goal_pub = self.create_publisher(Float64, 'goal', 10)

    def _on_setpoint(self, msg):
        d = msg.time_from_start
        self.setpoints.append((d.sec * 1_000_000_000 + d.nanosec, msg.positions[0],
                               msg.velocities[0], msg.accelerations[0]))

    def _on_status(self, msg):
        self.statuses.append(dict({kv.key: kv.value for kv in msg.values},
                                  level=msg.level, message=msg.message))

    def _on_log(self, msg):
        if msg.name == 'shaper':
            self.logs.append(msg)

    def send(self, goal):
        """Publish a goal [m]."""
        self.goal_pub.publish(Float64(data=goal))

    def since(self, mark):
        """Return t [s], p, v, a of the setpoints recorded from index ``mark`` on."""
        rows = self.setpoints[mark:]
        ns = np.array([r[0] for r in rows], dtype=np.int64)
        p, v, a = (np.array([r[k] for r in rows]) for k in (1, 2, 3))
        return ns / 1e9, p, v, a

    def warnings(self, text=''):
        """Return the shaper's warnings that contain ``text``."""
        return [m.msg for m in self.logs if m.level == Log.WARN and text in m.msg]


@pytest.fixture
def shaper(ros_context, spin_in_background, wait_until):
    """Return ``start(**parameter_overrides) -> (node, probe)``, both spinning."""
    def start(**changes):
        node = ShaperNode(context=ros_context, parameter_overrides=overrides(**changes))
        probe = Probe(ros_context)
        spin_in_background(node.stream_node)  # as main() does: a thread of its own
        spin_in_background(node)
        spin_in_background(probe)
        wait_until(lambda: probe.goal_pub.get_subscription_count() > 0 and probe.statuses
                   and len(probe.setpoints) > 10, 20.0, 'the probe never heard the shaper')
        return node, probe
    return start


def run_to(probe, wait_until, goal, mark=None, timeout=30.0):
    """Send ``goal`` (unless mark is given: it was sent) and wait until at rest there."""
    if mark is None:
        mark = len(probe.setpoints)
        probe.send(goal)

    def arrived():
        rows = probe.setpoints[mark:]
        moved = next((i for i, r in enumerate(rows) if r[0] > 0), None)
        return moved is not None and any(r[0] == 0 and r[1] == goal for r in rows[moved:])

    wait_until(arrived, timeout, f'no move to {goal}')
    return mark


def assert_is_move(t, p, v, a, move):
    """Assert every sample is the move's exact value at its time_from_start."""
    ep, ev, ea = move.sample(t)
    assert np.max(np.abs(p - ep)) <= EXACT
    assert np.max(np.abs(v - ev)) <= EXACT
    assert np.max(np.abs(a - ea)) <= EXACT


def test_at_rest_the_stream_holds_the_position_and_the_status_reports(shaper, pic):
    node, probe = shaper(initial_position=0.25, position_limits=[-1.0, 1.0])
    t, p, v, a = probe.since(0)
    assert np.all(t == 0.0) and np.all(p == 0.25) and np.all(v == 0.0) and np.all(a == 0.0)
    status = probe.statuses[-1]
    assert status['state'] == 'idle' and status['method'] == 'pic'
    assert float(status['command_length']) == pic.command_length
    assert float(status['goal']) == 0.25 and float(status['move_time']) == 0.0
    assert status['last_rejection'] == '' and status['level'] == DiagnosticStatus.OK
    assert {'state', 'method', 'command_length', 'move_time', 'goal',
            'last_rejection'} <= set(status)


def test_a_move_is_the_design_exactly_at_each_published_time(shaper, pic, wait_until):
    node, probe = shaper()
    goal = 0.2
    mark = run_to(probe, wait_until, goal)
    expected = pic.plan(0.0, goal)
    t, p, v, a = probe.since(mark)
    moving = t > 0.0
    first, last = np.argmax(moving), len(t) - np.argmax(moving[::-1])
    assert np.all(moving[first:last])  # one move, without a rest in between
    assert np.all(np.diff(t[first:last]) > 0.0)
    assert_is_move(t[moving], p[moving], v[moving], a[moving], expected)
    assert_is_move(t[moving], p[moving], v[moving], a[moving], node.stream.last_move)
    # At rest before and after: exactly the start, then exactly the end, v = a = 0.
    assert np.all(p[:first] == 0.0) and np.all(p[last:] == expected.end_position)
    assert not np.any(v[~moving]) and not np.any(a[~moving])
    assert t[last - 1] < expected.duration
    states = [s['state'] for s in probe.statuses]
    starts = [i for i in range(1, len(states)) if states[i - 1:i + 1] == ['idle', 'moving']]
    assert len(starts) == 1 and states[-1] == 'idle'
    assert float(probe.statuses[-1]['move_time']) == expected.duration


def test_design_csv_is_the_same_move_sampled_at_the_sample_rate(pic, tmp_path):
    path = tmp_path / 'move.csv'
    goal = 0.2
    proc = subprocess.run(
        [installed.executable('design'), '--csv', str(path), '--goal', str(goal),
         '--ros-args', '--params-file', QUINTUPLE],
        env=installed.env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    rows = np.loadtxt(path, delimiter=',', skiprows=1)
    expected = pic.plan(0.0, goal)
    t = np.arange(len(rows)) / RATE
    np.testing.assert_array_equal(rows[:, 0], t)
    np.testing.assert_array_equal(t, sample_times(expected.duration, RATE))
    for column, values in zip(rows[:, 1:].T, expected.sample(t), strict=True):
        assert np.max(np.abs(column - values)) <= EXACT


def test_a_new_goal_mid_move_switches_continuously_and_stops_without_residual(
        shaper, pic, wait_until):
    node, probe = shaper()
    mark = len(probe.setpoints)
    probe.send(0.6)
    wait_until(lambda: any(r[0] > 1.4e9 for r in probe.setpoints[mark:]), 20.0, 'cruise')
    sent_at = max(r[0] for r in probe.setpoints[mark:]) / 1e9
    probe.send(0.1)
    run_to(probe, wait_until, 0.1, mark=mark)
    final = node.stream.last_move
    t, p, v, a = probe.since(mark)
    moving = t > 0.0
    # The whole stream is one move, the final one: it starts as the first move did and
    # time_from_start runs on through the switch.
    assert_is_move(t[moving], p[moving], v[moving], a[moving], final)
    assert np.all(np.diff(t[moving]) > 0.0)
    before = np.linspace(0.0, sent_at, 2000)
    for x, y in zip(pic.plan(0.0, 0.6).sample(before), final.sample(before), strict=True):
        assert np.max(np.abs(x - y)) <= EXACT
    assert final.end_position == pytest.approx(0.1, abs=1e-12) and p[-1] == final.end_position
    # Continuity: between two published samples nothing jumps by more than the limits
    # allow over their interval (the design's peak jerk for the acceleration).
    dense = np.linspace(0.0, pic.plan(0.0, 0.6).duration, 200001)
    jerk = np.max(np.abs(np.diff(pic.plan(0.0, 0.6).sample(dense)[2]) / np.diff(dense)))
    dt = np.diff(t[moving])
    assert np.all(np.abs(np.diff(p[moving])) <= CFG.max_velocity * dt * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(np.diff(v[moving])) <= CFG.max_acceleration * dt * (1 + 1e-6))
    assert np.all(np.abs(np.diff(a[moving])) <= 1.01 * jerk * dt)
    # Residual vibration on the design modes after the final stop, from the exact stream
    # re-sampled at the sample rate: at the level of a single move to the same goal.
    def residual_of(move):
        _, vs, acc = move.sample(sample_times(move.duration, RATE))
        return np.max(residual(acc, 1.0 / RATE, CFG.modes, velocity=np.max(np.abs(vs))))

    single = residual_of(pic.plan(0.0, 0.1))
    assert residual_of(final) <= 3.0 * single and residual_of(final) < 1e-5
    assert any(s['message'] == 'moving to 0.1 m' for s in probe.statuses)


def test_bad_goals_are_refused_once_each_and_the_stream_holds(shaper, wait_until):
    node, probe = shaper(position_limits=[-0.5, 0.5])
    mark = len(probe.setpoints)
    bad = [math.nan, math.inf, -math.inf, 0.7, -3.0]
    for goal in bad:
        probe.send(goal)
    wait_until(lambda: len(probe.warnings('refused')) >= len(bad), 10.0, 'rejections')
    probe.send(0.0)  # the current position: accepted, nothing to do
    probe.send(0.05)
    wait_until(lambda: probe.statuses[-1]['state'] == 'moving', 10.0, 'the valid goal')
    assert len(probe.warnings()) == len(bad)  # one line per bad goal, none for 0.0
    assert 'not a finite' in probe.warnings()[0] and 'outside position_limits' in \
        probe.warnings()[3]
    rejections = [s for s in probe.statuses if s['level'] == DiagnosticStatus.WARN]
    assert [s['last_rejection'] for s in rejections] == probe.warnings()
    assert probe.statuses[-1]['last_rejection'] == probe.warnings()[-1]
    assert [s['message'] for s in probe.statuses if s['state'] == 'moving'] == [
        'moving to 0.05 m']
    t, p, v, a = probe.since(mark)
    assert np.all(np.isfinite(np.column_stack([p, v, a])))
    assert np.all(np.abs(p) <= 0.5)
    before = t == 0.0
    assert np.all(p[before] == 0.0) and not np.any(v[before])


def test_parameter_changes_are_validated_and_apply_from_the_next_move(
        shaper, pic, wait_until, monkeypatch):
    node, probe = shaper()
    client = AsyncParameterClient(probe, 'shaper')
    assert client.wait_for_services(timeout_sec=10.0)

    def set_param(name, value):
        future = client.set_parameters([Parameter(name, value=value)])
        wait_until(future.done, 30.0, f'set {name}')
        return future.result().results[0]

    refused = {
        'max_acceleration': -1.0,  # out of range: the table's check refuses
        'sample_rate': 1000.0,  # read only
        'method': 'fast',  # the configuration refuses
        'natural_frequencies': [],
        'command_length': 0.8,  # the design refuses: it would need more acceleration
    }
    for name, value in refused.items():
        result = set_param(name, value)
        assert not result.successful and name in result.reason, result.reason
        assert node.get_parameter(name).value == getattr(CFG, name) or \
            list(node.get_parameter(name).value) == list(getattr(CFG, name))
        wait_until(lambda n=name: n in probe.statuses[-1]['last_rejection'], 5.0, name)
    wait_until(lambda: len(probe.warnings()) >= len(refused), 5.0, 'the log lines')
    assert len(probe.warnings()) == len(refused)
    assert 'max_acceleration' in probe.warnings()[0] and node.config == CFG

    mark = len(probe.setpoints)
    probe.send(0.3)
    wait_until(lambda: node.stream.moving, 10.0, 'move')
    # A redesign mid-move, held up until the stream has been seen to go on meanwhile (it
    # has a thread of its own); the move in progress keeps its planner. An integer is
    # accepted for a double.
    entered, gate = threading.Event(), threading.Event()

    real_design = node._worker.design

    def held_design(cfg, **kwargs):
        entered.set()
        gate.wait(30.0)
        return real_design(cfg, **kwargs)  # in the design process, as the node does

    monkeypatch.setattr(node._worker, 'design', held_design)
    future = client.set_parameters([Parameter('max_acceleration', value=1)])
    wait_until(entered.is_set, 10.0, 'the redesign')
    during = len(probe.setpoints)
    wait_until(lambda: len(probe.setpoints) > during + 20, 10.0, 'the stream during a design')
    gate.set()
    wait_until(future.done, 30.0, 'set max_acceleration')
    assert future.result().results[0].successful
    assert node.config.max_acceleration == 1.0
    run_to(probe, wait_until, pic.plan(0.0, 0.3).end_position, mark=mark)
    t, p, v, a = probe.since(mark)
    moving = t > 0.0
    assert_is_move(t[moving], p[moving], v[moving], a[moving], pic.plan(0.0, 0.3))
    # The next move uses the new design.
    new = make_planner(dataclasses.replace(CFG, max_acceleration=1.0))
    assert node.planner.command_length == new.command_length != pic.command_length
    start = node.stream.move.end_position
    mark = run_to(probe, wait_until, new.plan(start, 0.0).end_position)
    t, p, v, a = probe.since(mark)
    moving = t > 0.0
    assert_is_move(t[moving], p[moving], v[moving], a[moving], new.plan(start, 0.0))
    # Limits that would exclude where the node stands are refused; others are taken.
    assert not set_param('position_limits', [0.5, 1.0]).successful
    assert set_param('position_limits', [-1.0, 1.0]).successful
    assert set_param('method', 'wic').successful
    wait_until(lambda: probe.statuses[-1]['method'] == 'wic', 5.0, 'status of wic')
    # Away from initial_position (0 m), limits that exclude it but not the node are taken.
    wic = make_planner(dataclasses.replace(CFG, method='wic', max_acceleration=1.0,
                                           position_limits=(-1.0, 1.0)))
    run_to(probe, wait_until, wic.plan(0.0, 0.7).end_position)
    assert set_param('position_limits', [0.5, 1.0]).successful
    assert node.config.position_limits == (0.5, 1.0)


# -- the executable -----------------------------------------------------------------------

@pytest.mark.parametrize('when', ['starting', 'streaming'])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_end_the_node_cleanly(sig, when, ros_context, spin_in_background):
    heard = []
    if when == 'streaming':
        listener = Node('listener', context=ros_context)
        listener.create_subscription(JointTrajectoryPoint, 'setpoint', heard.append, 10)
        spin_in_background(listener)
    proc = subprocess.Popen(
        [installed.executable('shaper_node'), '--ros-args', '--params-file', QUINTUPLE],
        env=installed.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines, started = [], threading.Event()

    def read():  # all of stderr, so that the pipe never fills
        for line in proc.stderr:
            lines.append(line)
            if 'holding' in line:  # the start-up line, once the node exists
                started.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert started.wait(60.0), ''.join(lines)
        if when == 'streaming':
            end = time.monotonic() + 30.0
            while len(heard) < 50 and time.monotonic() < end:
                time.sleep(0.01)
            assert len(heard) >= 50, ''.join(lines)
        proc.send_signal(sig)
        proc.wait(timeout=30)
        reader.join(timeout=10)
    finally:
        proc.kill()
    err = ''.join(lines)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err


def write_params(tmp_path, text):
    path = tmp_path / 'shaper.yaml'
    path.write_text(text)
    return str(path)


def shaper_yaml(**changes):
    values = dict(VALUES, **changes)
    lines = ['shaper:', '  ros__parameters:']
    lines += [f'    {k}: {v!r}' if isinstance(v, str) else f'    {k}: {v}'
              for k, v in values.items() if v is not None]
    return '\n'.join(lines) + '\n'


@pytest.mark.parametrize('text, words', [
    (shaper_yaml(max_acceleration=-0.9), "'max_acceleration': must be > 0, got -0.9"),
    (shaper_yaml(sample_rate=0.5), "'sample_rate': must be in [1, 100000], got 0.5"),
    (shaper_yaml(max_velocity=0), "'max_velocity': must be > 0"),
    (shaper_yaml(natural_frequencies=None), "'natural_frequencies': is required"),
    (shaper_yaml(method='fast'), "parameter 'method'"),
    (shaper_yaml(command_length=0.8), 'command_length 0.8 s needs'),
    (shaper_yaml(comand_length=1.5), "'comand_length': unknown parameter; expected one of"),
    (shaper_yaml(natural_frequencies=[]), "'natural_frequencies': at least one mode"),
    (shaper_yaml(max_velocity=[]), "'max_velocity': expected a number, got []"),
    ('shaper:\n  ros__parameters:\n    max_acceleration: [1,\n', 'not valid YAML'),
    (None, 'cannot read'),
])
def test_bad_parameter_files_give_one_error_line_and_exit_code_2(tmp_path, text, words):
    path = str(tmp_path / 'missing.yaml') if text is None else write_params(tmp_path, text)
    proc = subprocess.run(
        [installed.executable('shaper_node'), '--ros-args', '--params-file', path],
        env=installed.env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'error' in lines[0] and words in lines[0], proc.stderr


def test_a_signal_mid_move_stops_the_machine_with_a_shaped_stop_then_exits(
        ros_context, spin_in_background, wait_until):
    """SIGINT at cruise: the stream goes on to a shaped stop at rest, then exit code 0."""
    probe = Probe(ros_context)
    spin_in_background(probe)
    proc = subprocess.Popen(
        [installed.executable('shaper_node'), '--ros-args', '--params-file', QUINTUPLE],
        env=installed.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: probe.goal_pub.get_subscription_count() > 0 and probe.setpoints,
                   60.0, 'the shaper did not start')
        mark = len(probe.setpoints)
        probe.send(1.0)
        tau = make_planner(CFG).command_length
        # Signal once the move is cruising (past the accelerate segment).
        wait_until(lambda: probe.setpoints[-1][0] > (tau + 0.2) * 1e9, 30.0, 'no cruise')
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err
    wait_until(lambda: len(probe.setpoints) > mark, 5.0)
    t, p, v, a = probe.since(mark)
    moving = t > 0
    t, p, v, a = t[moving], p[moving], v[moving], a[moving]
    # It stopped short of the goal, at rest, within two command lengths of the signal...
    assert p[-1] < 1.0 - 0.05 and abs(v[-1]) < 0.3 * 0.02
    planned = make_planner(CFG).plan(0.0, 1.0)
    assert t[-1] < planned.duration
    # ... and every sample is a move that stays within the limits without a jump.
    assert np.max(np.abs(v)) <= CFG.max_velocity * (1 + 1e-9)
    assert np.max(np.abs(a)) <= CFG.max_acceleration * (1 + 1e-9)
    assert np.all(np.abs(np.diff(p)) <= CFG.max_velocity * np.diff(t) * (1 + 1e-6) + 1e-12)


class Gaps(Node):
    """Receives the setpoints and a plain timer's ticks; keeps the arrival times."""

    def __init__(self, context):
        super().__init__('gaps', context=context)
        self.setpoints, self.ticks = [], []
        self.create_subscription(JointTrajectoryPoint, 'setpoint',
                                 lambda _: self.setpoints.append(time.monotonic()), 100)
        self.create_subscription(Float64, 'tick', lambda _: self.ticks.append(time.monotonic()),
                                 100)

    @staticmethod
    def largest(times, start, end):
        """Return the largest gap [s] between arrivals within [start, end]."""
        t = np.array([x for x in times if start <= x <= end])
        return float(np.max(np.diff(t))) if t.size > 1 else math.inf


def test_a_slow_design_never_stalls_the_stream(ros_context, spin_in_background, wait_until):
    """A band design of seconds never stalls the stream.

    ``shaper_node`` runs as its own process and designs in its design process; here, a
    plain timer of the same rate, received over the same middleware, is the baseline
    (this process stays idle, so a stall of the shaper's process shows as its own gap).
    """
    gaps = Gaps(ros_context)
    pub = gaps.create_publisher(Float64, 'tick', 100)
    gaps.create_timer(1.0 / RATE, lambda: pub.publish(Float64(data=0.0)))
    spin_in_background(gaps)
    proc = subprocess.Popen(
        [installed.executable('shaper_node'), '--ros-args', '--params-file', QUINTUPLE],
        env=installed.env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: len(gaps.setpoints) > 100, 60.0, 'the shaper never streamed')
        client = AsyncParameterClient(gaps, 'shaper')
        assert client.wait_for_services(10.0)
        start = time.monotonic()
        future = client.set_parameters([Parameter('frequency_tolerance', value=0.25)])
        wait_until(future.done, 120.0, 'the band design')
        end = time.monotonic()
        assert future.result().results[0].successful
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    stream, timer = gaps.largest(gaps.setpoints, start, end), gaps.largest(gaps.ticks, start, end)
    print(f'design {end - start:.2f} s: largest gap of the setpoints {1e3 * stream:.1f} ms, '
          f'of a plain timer {1e3 * timer:.1f} ms')
    assert end - start > 0.5  # long enough to stall a stream of the same process
    # The stream is no worse than the plain timer but for jitter (a few periods).
    assert stream <= max(2.0 * timer, timer + 10.0 / RATE)


def test_unknown_names_are_refused_only_where_they_apply_to_the_node(tmp_path):
    """A typo in -p, or in the node's section, stops the node; the plant's section not."""
    path = write_params(tmp_path, shaper_yaml() + 'plant:\n  ros__parameters:\n'
                        '    masses: [1.0]\n')
    for extra, code in ((['-p', 'comand_length:=1.5'], 2), ([], None)):
        proc = subprocess.Popen(
            [installed.executable('shaper_node'), '--ros-args', '--params-file', path,
             *extra], env=installed.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True)
        try:
            if code is None:  # it runs: stop it once it has started
                line = ''
                while 'holding' not in line:
                    line = proc.stderr.readline()
                    assert line, 'shaper_node ended before it started'
                proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=60)
        finally:
            proc.kill()
        if code is not None:
            assert proc.returncode == code and err.count('\n') == 1, err
            assert "parameter 'comand_length': unknown parameter" in err
        else:
            assert proc.returncode == 0, err


def test_a_refused_goal_is_told_with_every_digit(shaper, wait_until):
    node, probe = shaper(position_limits=[-5.0, 5.0])
    probe.send(5.0000001)  # %g would print 5, inside the limits
    wait_until(lambda: probe.warnings('refused'), 10.0, 'the refusal')
    assert probe.warnings() == ['goal 5.0000001 m refused: outside position_limits '
                                '[-5.0, 5.0]']
    assert node.last_rejection == probe.warnings()[0]
