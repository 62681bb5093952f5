"""plant_node: joint_states, the ideal actuator against the offline model, robustness, exits.

In-process tests spin a PlantNode and a test node in one executor; the subprocess tests run
the installed ``plant_node``. Nothing here asserts how fast the machine is: the checks
hold however late the callbacks come.
"""

import math
import os
import signal
import subprocess
import time

import installed
import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from shaped_cmd_ros.config import PlantConfig, parse_ros_args
from shaped_cmd_ros.nodes.plant import MAX_CATCH_UP, SETPOINT_TIMEOUT, PlantNode
from shaped_cmd_ros.plant.pendulum import Pendulum, make_state, simulate, split_state

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
PLANT_VALUES = parse_ros_args(['--ros-args', '--params-file', QUINTUPLE], 'plant')[0]
RATE = PLANT_VALUES['rate']
DT = 1.0 / RATE
# Every message is one step, so the queues hold a few stalls' worth of them.
DEEP = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)


class Driver(Node):
    """Test node: publishes setpoints from a schedule, records joint_states and plant logs."""

    def __init__(self, context):
        super().__init__('plant_driver', context=context)
        self.states = []
        self.logs = []
        self.acceleration = None  # published every 5 ms while not None [m/s^2]
        self._pub = self.create_publisher(JointTrajectoryPoint, 'setpoint', DEEP)
        self.create_subscription(JointState, 'joint_states', self.states.append, DEEP)
        self.create_subscription(Log, '/rosout', self._on_log, DEEP)
        self.create_timer(0.005, self._tick)

    def _on_log(self, msg):
        if msg.name == 'plant':
            self.logs.append(msg)

    def _tick(self):
        if self.acceleration is not None:
            self.publish(self.acceleration)

    def publish(self, acceleration, empty=False):
        """Publish one setpoint (without accelerations if empty)."""
        self._pub.publish(JointTrajectoryPoint(
            positions=[0.0], velocities=[0.0], accelerations=[] if empty else [acceleration]))

    def warnings(self, text):
        """Return the plant's warnings that contain text."""
        return [m.msg for m in self.logs if m.level == Log.WARN and text in m.msg]

    def infos(self, text):
        """Return the plant's info messages that contain text."""
        return [m.msg for m in self.logs if m.level == Log.INFO and text in m.msg]


@pytest.fixture
def make_rig(ros_context):
    """Return ``make(clock) -> (plant, driver, spin)``, spun in one executor.

    ``spin(seconds)`` spins that long, ``spin(until=condition)`` until it holds (failing
    after 20 s).
    """
    executors, nodes = [], []

    def make(clock=time.monotonic):
        overrides = [Parameter(k, value=v) for k, v in PLANT_VALUES.items()]
        plant = PlantNode(clock=clock, context=ros_context, parameter_overrides=overrides)
        driver = Driver(ros_context)
        executor = EventsExecutor(context=ros_context)
        executor.add_node(plant)
        executor.add_node(driver)
        executors.append(executor)
        nodes.extend([plant, driver])

        def spin(seconds=None, until=None):
            end = time.monotonic() + (20.0 if seconds is None else seconds)
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.005)
                if until is not None and until():
                    return
            assert until is None, 'condition not met within 20 s'

        spin(until=lambda: driver.states and plant.count_subscribers('joint_states'))
        return plant, driver, spin

    yield make
    for executor in executors:
        executor.shutdown()
    for node in nodes:
        node.destroy_node()


@pytest.fixture
def rig(make_rig):
    """Return (plant, driver, spin) on the real monotonic clock."""
    return make_rig()


def arrays(states):
    """Return stamps [s], positions and velocities of recorded joint_states."""
    sec0 = states[0].header.stamp.sec  # float seconds since 1970 would blur the nanoseconds
    t = np.array([m.header.stamp.sec - sec0 + 1e-9 * m.header.stamp.nanosec for m in states])
    return t, np.array([m.position for m in states]), np.array([m.velocity for m in states])


def test_joint_states_names_sizes_and_stamps(rig):
    plant, driver, spin = rig
    spin(0.3)
    names = ['trolley'] + [f'theta_{i}' for i in range(1, 6)]
    for m in driver.states:
        assert list(m.name) == names and len(m.position) == 6 and len(m.velocity) == 6
    t, q, v = arrays(driver.states)
    # One message per step, stamped with the time it simulates: strictly increasing on the
    # step grid (a step more than one apart only where the simulation paused).
    steps = np.diff(t) / DT
    assert np.all(steps > 0.5)
    np.testing.assert_allclose(steps, np.round(steps), rtol=0, atol=1e-5)
    last = driver.states[-1].header.stamp
    now = plant.get_clock().now().nanoseconds
    # Node-clock time of the state: recent, and not ahead of the clock (1 ms for the two
    # clock readings behind the stamp).
    assert now - 1e9 < last.sec * 10 ** 9 + last.nanosec <= now + 10 ** 6
    # At rest without setpoints: the trolley stays at initial_position, the pendulum hangs.
    assert np.all(q == 0.0) and np.all(v == 0.0)


def test_trolley_follows_the_commanded_acceleration(rig):
    """The trolley reproduces the setpoint accelerations exactly; the angles match simulate.

    Message timing decides at which step each new setpoint takes effect, so the reference
    is built from the record: the trolley velocity gives the acceleration of every step
    (the input is held over a step), and the offline run switches at those step
    boundaries. It uses a 10 times finer grid, so it also checks the RK4 step of the node.
    """
    plant, driver, spin = rig
    driver.states.clear()
    schedule = [(0.8, 0.15), (-0.5, 0.25), (0.3, 0.1), (0.0, 0.2)]
    for acceleration, seconds in schedule:
        driver.acceleration = acceleration
        spin(seconds)
    driver.acceleration = None
    t, q, v = arrays(driver.states)
    applied = np.diff(v[:, 0]) / DT
    levels = np.array([0.0] + [a for a, _ in schedule])
    nearest = levels[np.argmin(np.abs(applied[:, None] - levels), axis=1)]
    np.testing.assert_allclose(applied, nearest, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.diff(q[:, 0]), v[:-1, 0] * DT + 0.5 * applied * DT ** 2,
                               rtol=0, atol=1e-12)
    assert set(np.unique(nearest)) == set(levels)  # every level was applied
    cfg = PlantConfig.from_values(PLANT_VALUES)
    p = Pendulum(cfg.masses, cfg.lengths, cfg.gravity, cfg.joint_damping)
    fine = np.linspace(0.0, DT, 11)
    reference = [make_state(p, u=q[0, 0], u_dot=v[0, 0], theta=q[0, 1:], omega=v[0, 1:])]
    for a in applied:
        reference.append(simulate(p, fine, np.full(fine.size, a), state0=reference[-1])[-1])
    u, u_dot, theta, _ = split_state(p, np.array(reference))
    assert np.max(np.abs(q[:, 1:])) > 0.02  # the pendulum did swing [rad]
    # RK4 at 1 ms against 0.1 ms: the difference is the node's step error, ~1e-9 rad.
    np.testing.assert_allclose(theta, q[:, 1:], rtol=0, atol=1e-7)
    np.testing.assert_allclose(u, q[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(u_dot, v[:, 0], rtol=0, atol=1e-9)


class FrozenClock:
    """A monotonic clock [s] that moves only when the test says so."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        """Return the time [s]."""
        return self.now


def test_input_drops_to_zero_after_the_timeout_and_resumes(make_rig):
    """On a clock that moves only step by step, so that a busy machine changes nothing."""
    clock = FrozenClock()
    plant, driver, spin = make_rig(clock)

    def advance(steps, acceleration=None):
        # One step at a time; a setpoint every 5 steps, delivered while the clock stands.
        for k in range(steps):
            if acceleration is not None and k % 5 == 0:
                driver.publish(acceleration)
                spin(0.002)
            clock.now += DT
            spin(until=lambda n=plant.steps: plant.steps > n)

    del driver.states[:-1]  # from the last state at rest
    advance(50, 0.5)  # the last setpoint 45 steps in
    advance(150)
    _, _, v = arrays(driver.states)
    applied = np.diff(v[:, 0]) / DT
    held = np.flatnonzero(applied)
    # Held from the first setpoint until a timeout after the last one, then exactly zero:
    # the trolley coasts at the velocity it reached.
    assert np.all(applied[held] == pytest.approx(0.5, abs=1e-9))
    assert np.all(np.diff(held) == 1)
    assert abs(held.size - (45 + SETPOINT_TIMEOUT * RATE)) <= 1
    assert v[-1, 0] == pytest.approx(0.5 * held.size * DT, rel=1e-9)
    spin(until=lambda: driver.warnings('no setpoint'))
    assert not plant.receiving and not driver.infos('setpoints resumed')
    advance(20, -0.5)
    spin(until=lambda: driver.infos('setpoints resumed'))
    advance(150)
    spin(until=lambda: len(driver.warnings('no setpoint')) == 2)
    spin(0.05)
    assert len(driver.warnings('no setpoint')) == 2
    assert len(driver.infos('setpoints resumed')) == 1


def test_invalid_setpoints_are_ignored_with_a_rate_limited_warning(rig):
    plant, driver, spin = rig
    driver.states.clear()
    driver.acceleration = 0.3
    start = time.monotonic()
    bad = 0
    while time.monotonic() - start < 0.5:
        for value in (math.nan, math.inf, -math.inf):
            driver.publish(value)
        driver.publish(0.0, empty=True)
        bad += 4
        spin(0.01)
    driver.acceleration = None
    spin(0.05)
    _, q, v = arrays(driver.states)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    applied = np.diff(v[:, 0]) / DT
    # The valid setpoints drove the trolley (zero before the first one, or while a stall
    # of a busy machine made the input time out); the invalid ones never did.
    assert np.any(applied != 0.0)
    assert np.all((applied == 0.0) | (np.abs(applied - 0.3) < 1e-9))
    warnings = driver.warnings('ignoring setpoint')
    assert 1 <= len(warnings) <= 2 + (time.monotonic() - start)  # one per second at most
    assert bad > 40 * len(warnings)


def test_late_callbacks_catch_up_and_long_stalls_are_capped(make_rig):
    clock = FrozenClock()
    plant, driver, spin = make_rig(clock)  # the first callback made the first step
    spin(0.05)
    assert plant.steps == 1 and len(driver.states) == 1  # time stands still
    clock.now += 0.0072  # a callback 7 steps late catches all of them up
    spin(until=lambda: plant.steps == 8)
    clock.now += 0.2  # a stall longer than the cap: 50 steps, the rest dropped
    spin(until=lambda: plant.dropped_steps and len(driver.states) == plant.steps)
    capped = 8 + round(MAX_CATCH_UP * RATE)
    assert plant.steps == capped
    assert plant.dropped_steps == round((0.2 - MAX_CATCH_UP) * RATE)
    t, _, _ = arrays(driver.states)
    np.testing.assert_allclose(np.diff(t)[:7], DT, rtol=0, atol=1e-9)
    spin(until=lambda: driver.warnings('behind real time'))
    assert '150 ms behind' in driver.warnings('behind real time')[0]


def write_params(tmp_path, **plant):
    values = dict(PLANT_VALUES, **plant)
    lines = ['plant:', '  ros__parameters:']
    lines += [f'    {k}: {v}' for k, v in values.items() if v is not None]
    path = tmp_path / 'plant.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return str(path)


@pytest.mark.parametrize('plant, name', [
    ({'masses': [0.2, -0.1, 0.2, 0.1, 0.1]}, 'masses'),
    ({'lengths': None}, 'lengths'),  # required
    ({'lengths': [0.1, 0.1]}, 'lengths'),
    ({'rate': 0.0}, 'rate'),  # outside the descriptor's range
    ({'gravity': "'strong'"}, 'gravity'),
    ({'joint_damping': [0.1, 0.2]}, 'joint_damping'),
    ({'gravty': 9.81}, "'gravty': unknown parameter"),  # a typo is no default
    ({'masses': []}, "'masses': at least one mass"),  # rcl: [] has no type
])
def test_bad_parameters_give_one_error_line_and_exit_code_2(tmp_path, plant, name):
    proc = subprocess.run(
        [installed.executable('plant_node'), '--ros-args', '--params-file',
         write_params(tmp_path, **plant)],
        env=installed.env(), capture_output=True, text=True, timeout=60)
    errors = [line for line in proc.stderr.splitlines() if 'error' in line.lower()]
    assert proc.returncode == 2, proc.stderr
    assert len(errors) == 1 and errors[0].startswith('plant_node: error:'), proc.stderr
    assert name in errors[0], proc.stderr
    assert 'Traceback' not in proc.stderr


def test_missing_params_file_is_one_error_line(tmp_path):
    proc = subprocess.run(
        [installed.executable('plant_node'), '--ros-args', '--params-file',
         str(tmp_path / 'missing.yaml')],
        env=installed.env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert 'Traceback' not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_end_the_node_cleanly(sig):
    proc = subprocess.Popen(
        [installed.executable('plant_node'), '--ros-args', '--params-file', QUINTUPLE],
        env=installed.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = ''
        while 'plant at' not in line:  # the start-up log line: the node is spinning
            line = proc.stderr.readline()
            assert line, 'plant_node ended before it started'
        time.sleep(0.3)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err
