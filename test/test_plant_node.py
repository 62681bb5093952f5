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
from builtin_interfaces.msg import Duration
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

pytestmark = pytest.mark.ros  # the nodes, the middleware and the install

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
        self.setpoint = None  # (p, v, a) published every 5 ms while not None
        self._pub = self.create_publisher(JointTrajectoryPoint, 'setpoint', DEEP)
        self.create_subscription(JointState, 'joint_states', self.states.append, DEEP)
        self.create_subscription(Log, '/rosout', self._on_log, DEEP)
        self.create_timer(0.005, self._tick)

    def _on_log(self, msg):
        if msg.name == 'plant':
            self.logs.append(msg)

    def _tick(self):
        if self.setpoint is not None:
            self.publish(*self.setpoint)

    def publish(self, position, velocity, acceleration, empty=None, since=0):
        """Publish one setpoint [m, m/s, m/s^2] (without the field named by empty).

        ``since`` is its time_from_start [ns].
        """
        fields = {'positions': [position], 'velocities': [velocity],
                  'accelerations': [acceleration],
                  'time_from_start': Duration(sec=since // 10 ** 9, nanosec=since % 10 ** 9)}
        if empty:
            fields[empty] = []
        self._pub.publish(JointTrajectoryPoint(**fields))

    def warnings(self, text):
        """Return the plant's warnings that contain text."""
        return [m.msg for m in self.logs if m.level == Log.WARN and text in m.msg]

    def infos(self, text):
        """Return the plant's info messages that contain text."""
        return [m.msg for m in self.logs if m.level == Log.INFO and text in m.msg]


@pytest.fixture
def make_rig(ros_context):
    """Return ``make(clock, **parameters) -> (plant, driver, spin)``, spun in one executor.

    ``spin(seconds)`` spins that long, ``spin(until=condition)`` until it holds (failing
    after 20 s).
    """
    executors, nodes = [], []

    def make(clock=time.monotonic, **values):
        overrides = [Parameter(k, value=v) for k, v in dict(PLANT_VALUES, **values).items()]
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


class Schedule:
    """A reference of piecewise-constant acceleration from rest at 0, exact at every step.

    ``levels`` lists (acceleration [m/s^2], steps); then the acceleration is 0.
    """

    def __init__(self, levels):
        self.levels = [a for a, steps in levels for _ in range(steps)]
        self._states = [(0.0, 0.0)]  # (p, v) at the start of every step so far

    def acceleration(self, step):
        """Return the acceleration over step ``step`` [m/s^2]."""
        return self.levels[step] if step < len(self.levels) else 0.0

    def at(self, step):
        """Return (p, v, a) at the start of step ``step``, summed step by step."""
        while len(self._states) <= step:
            p, v = self._states[-1]
            a = self.acceleration(len(self._states) - 1)
            self._states.append((p + v * DT + 0.5 * a * DT * DT, v + a * DT))
        return (*self._states[step], self.acceleration(step))


def run_schedule(plant, driver, spin, clock, schedule, steps, every=5, stalls=()):
    """Step the frozen clock through a schedule, a setpoint every ``every`` steps.

    ``stalls`` maps a step number to a stall [s]: the clock jumps that far at once, no
    setpoint arrives meanwhile, and the schedule goes on from the time reached.
    """
    k = 0
    while k < steps:
        if k in stalls:
            jump = round(stalls[k] / DT)
            target = plant.steps + plant.dropped_steps + jump
            clock.now += stalls[k]
            k += jump
            spin(until=lambda n=target: plant.steps + plant.dropped_steps >= n)
            continue
        if k % every == 0:
            driver.publish(*schedule.at(k))
            spin(until=lambda n=plant.setpoints: plant.setpoints > n)
        clock.now += DT
        spin(until=lambda n=plant.steps: plant.steps > n)
        k += 1
    spin(until=lambda: len(driver.states) >= plant.steps)


def test_trolley_follows_the_setpoints_and_the_angles_match_simulate(make_rig, manual_clock):
    """The trolley is on the setpoints exactly; the angles match the offline model.

    On a clock that moves step by step, each setpoint arrives at the start of a step, so
    the acceleration of every step is known. The offline run uses a 10 times finer grid,
    so it also checks the RK4 step of the node.
    """
    clock = manual_clock
    plant, driver, spin = make_rig(clock)
    del driver.states[:-1]  # from the last state at rest
    schedule = Schedule([(0.8, 150), (-0.5, 250), (0.3, 100)])
    run_schedule(plant, driver, spin, clock, schedule, 700)
    t, q, v = arrays(driver.states)
    steps = np.round((t - t[0]) / DT).astype(int)
    expected = np.array([schedule.at(k)[:2] for k in steps])
    np.testing.assert_allclose(q[:, 0], expected[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(v[:, 0], expected[:, 1], rtol=0, atol=1e-9)
    cfg = PlantConfig.from_values(PLANT_VALUES)
    p = Pendulum(cfg.masses, cfg.lengths, cfg.gravity, cfg.joint_damping)
    fine = np.linspace(0.0, DT, 11)
    reference = [make_state(p, u=q[0, 0], u_dot=v[0, 0], theta=q[0, 1:], omega=v[0, 1:])]
    for k in range(steps[-1]):
        a = schedule.acceleration(k)
        reference.append(simulate(p, fine, np.full(fine.size, a), state0=reference[-1])[-1])
    _, _, theta, _ = split_state(p, np.array(reference)[steps])
    assert np.max(np.abs(q[:, 1:])) > 0.02  # the pendulum did swing [rad]
    # RK4 at 1 ms against 0.1 ms: the difference is the node's step error, ~1e-9 rad.
    np.testing.assert_allclose(theta, q[:, 1:], rtol=0, atol=1e-7)


@pytest.mark.parametrize('drive', ['ideal', 'servo'])
def test_stalls_and_lost_setpoints_leave_no_drift(make_rig, drive, manual_clock):
    """Stalls of 50 to 200 ms without setpoints: every move still ends on its goal, at rest."""
    clock = manual_clock
    # The servo holds the trolley only as still as the swing's reaction lets it, so its
    # pendulum is a single one with a well damped swing (damping ratio 0.6), which dies
    # out within the test; the ideal drive runs the quintuple rig.
    servo = {'drive': 'servo', 'trolley_mass': 0.5, 'drive_bandwidth': 30.0,
             'masses': [1.0], 'lengths': [0.25], 'joint_damping': [0.5]}
    plant, driver, spin = make_rig(clock, **(servo if drive == 'servo' else {}))
    schedule = Schedule([(0.6, 300), (0.0, 200), (-0.6, 300)])  # 9 cm in 0.8 s
    goal = schedule.at(800)[0]
    stalls = {100: 0.05, 350: 0.2, 640: 0.12}
    run_schedule(plant, driver, spin, clock, schedule, 1000, every=2, stalls=stalls)
    assert plant.dropped_steps == 150 + 70  # the long stalls paused the simulation
    # At rest on the goal: setpoints every 50 ms, the servo waits for the swing to die out.
    for _ in range(5 if drive == 'ideal' else 60):
        driver.publish(goal, 0.0, 0.0)
        spin(until=lambda n=plant.setpoints: plant.setpoints > n)
        clock.now += 50 * DT
        spin(until=lambda n=plant.steps: plant.steps >= n + 50)
    spin(until=lambda: len(driver.states) >= plant.steps)
    _, q, v = arrays(driver.states)
    assert np.abs(q[:, 1:]).max() > 0.01  # a real move
    assert abs(q[-1, 0] - goal) < 1e-4 and abs(v[-1, 0]) < 1e-4
    if drive == 'ideal':
        assert q[-1, 0] == pytest.approx(goal, abs=1e-12) and v[-1, 0] == 0.0


def test_setpoints_hold_at_their_own_time_whatever_the_delivery_delay(make_rig, manual_clock):
    """Setpoints delivered 0 to 3 steps late put the trolley on the move exactly.

    Each one's own time is the move's start plus its time_from_start, the start taken from
    the least delayed one: so the trolley is on the move at every step, not a delay behind.
    """
    clock = manual_clock
    plant, driver, spin = make_rig(clock)
    schedule = Schedule([(0.5, 400)])
    delays = np.random.default_rng(7).integers(0, 4, size=80)
    delays[0] = 0  # the first setpoint anchors the move at its time at once
    del driver.states[:-1]
    pending = {}  # step of delivery -> sample step
    for k in range(400):
        if k % 5 == 0:
            pending[k + delays[k // 5]] = k
        if k in pending:
            sample = pending.pop(k)
            driver.publish(*schedule.at(sample), since=round(sample * DT * 1e9) + 10 ** 6)
            spin(until=lambda n=plant.setpoints: plant.setpoints > n)
        clock.now += DT
        spin(until=lambda n=plant.steps: plant.steps > n)
    spin(until=lambda: len(driver.states) >= plant.steps)
    t, q, v = arrays(driver.states)
    steps = np.round((t - t[0]) / DT).astype(int)
    expected = np.array([schedule.at(k)[:2] for k in steps])
    assert np.count_nonzero(delays) > 40
    np.testing.assert_allclose(q[:, 0], expected[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(v[:, 0], expected[:, 1], rtol=0, atol=1e-9)


def test_input_drops_to_zero_after_the_timeout_and_resumes(make_rig, manual_clock):
    """On a clock that moves only step by step, so that a busy machine changes nothing."""
    clock = manual_clock
    plant, driver, spin = make_rig(clock)

    def advance(steps, schedule=None):
        # One step at a time; a setpoint every 5 steps, delivered while the clock stands.
        for k in range(steps):
            if schedule is not None and k % 5 == 0:
                driver.publish(*schedule.at(k))
                spin(until=lambda n=plant.setpoints: plant.setpoints > n)
            clock.now += DT
            spin(until=lambda n=plant.steps: plant.steps > n)

    del driver.states[:-1]  # from the last state at rest
    advance(50, Schedule([(0.5, 50)]))  # the last setpoint 45 steps in
    advance(150)
    _, _, v = arrays(driver.states)
    applied = np.diff(v[:, 0]) / DT
    held = np.flatnonzero(applied)
    # Held from the first setpoint until a timeout after the last one, then exactly zero:
    # the reference and the trolley coast at the velocity reached then.
    assert np.all(applied[held] == pytest.approx(0.5, abs=1e-9))
    assert np.all(np.diff(held) == 1)
    assert abs(held.size - (45 + SETPOINT_TIMEOUT * RATE)) <= 1
    assert v[-1, 0] == pytest.approx(0.5 * held.size * DT, rel=1e-9)
    spin(until=lambda: driver.warnings('no setpoint'))
    assert not plant.receiving and not driver.infos('setpoints resumed')
    advance(20, Schedule([(-0.5, 20)]))
    spin(until=lambda: driver.infos('setpoints resumed'))
    advance(150)
    spin(until=lambda: len(driver.warnings('no setpoint')) == 2)
    spin(0.05)
    assert len(driver.warnings('no setpoint')) == 2
    assert len(driver.infos('setpoints resumed')) == 1


def test_invalid_setpoints_are_ignored_with_a_rate_limited_warning(rig):
    plant, driver, spin = rig
    driver.states.clear()
    driver.setpoint = (0.25, 0.0, 0.0)  # at rest at 0.25 m
    start = time.monotonic()
    bad = 0
    while time.monotonic() - start < 0.5:
        for value in (math.nan, math.inf, -math.inf):
            driver.publish(value, 0.0, 0.0)
            driver.publish(0.5, value, 0.0)
            driver.publish(0.5, 0.0, value)
        for name in ('positions', 'velocities', 'accelerations'):
            driver.publish(0.5, 0.0, 0.0, empty=name)
        bad += 12
        spin(0.01)
    driver.setpoint = None
    spin(0.05)
    _, q, v = arrays(driver.states)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    # The valid setpoints put the trolley on 0.25 m (from 0 before the first one); the
    # invalid ones never moved it.
    assert np.any(q[:, 0] == 0.25)
    assert np.all((q[:, 0] == 0.0) | (q[:, 0] == 0.25)) and np.all(v[:, 0] == 0.0)
    warnings = driver.warnings('ignoring setpoint')
    assert 1 <= len(warnings) <= 2 + (time.monotonic() - start)  # one per second at most
    assert bad > 100 * len(warnings)


def test_late_callbacks_catch_up_and_long_stalls_are_capped(make_rig, manual_clock):
    clock = manual_clock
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
    spin(until=lambda: driver.warnings('behind the clock'))
    assert '150 ms behind' in driver.warnings('behind the clock')[0]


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
