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
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_cmd_ros.config import PlantConfig, ShaperConfig, load_params_file, parse_ros_args
from shaped_cmd_ros.nodes.plant import MAX_CATCH_UP, SETPOINT_TIMEOUT, PlantNode, Trajectory
from shaped_cmd_ros.planners.xy import build
from shaped_cmd_ros.plant.drive import Reference, plant_from_config
from shaped_cmd_ros.plant.pendulum import Pendulum, make_state, simulate, split_state
from shaped_cmd_ros.plant.xy import simulate_xy
from shaped_cmd_ros.trajectory import points

pytestmark = pytest.mark.ros  # the nodes, the middleware and the install

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
PLANT_VALUES = parse_ros_args(['--ros-args', '--params-file', QUINTUPLE], 'plant')[0]
RATE = PLANT_VALUES['rate']
DT = 1.0 / RATE
# Every message is one step, so the queues hold a few stalls' worth of them.
DEEP = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Driver(Node):
    """Test node: publishes setpoints from a schedule, records joint_states and plant logs."""

    def __init__(self, context):
        super().__init__('plant_driver', context=context)
        self.states = []
        self.logs = []
        self.setpoint = None  # (p, v, a) published every 5 ms while not None
        self._pub = self.create_publisher(JointTrajectoryPoint, 'setpoint', DEEP)
        self.trajectory = self.create_publisher(JointTrajectory, 'joint_trajectory', LATCHED)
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

        A value or a list of them (one per axis); ``since`` is its time_from_start [ns].
        """
        fields = {'positions': np.atleast_1d(position).tolist(),
                  'velocities': np.atleast_1d(velocity).tolist(),
                  'accelerations': np.atleast_1d(acceleration).tolist(),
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
    ({'axes': 3}, "parameter 'axes': must be in [1, 2], got 3"),
    ({'initial_position_y': 0.5}, "parameter 'initial_position_y': 0.5 m needs axes 2"),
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


# -- two axes (axes: 2, an x-y trolley) ---------------------------------------------------

XY = dict(axes=2, initial_position_y=0.1)
NAMES_XY = (['trolley_x', 'trolley_y'] + [f'theta_x_{i}' for i in range(1, 6)]
            + [f'theta_y_{i}' for i in range(1, 6)])
SHAPER = ShaperConfig.from_values(load_params_file(QUINTUPLE, 'shaper'))
#: Length [s] of the short interval that closes each held step of the offline input.
EPS = 1e-9


def xy_move(goal):
    """Return the straight PIC move from rest at (0, 0.1) to goal, the rig's modes on x, y."""
    return build(SHAPER, SHAPER).plan((0.0, 0.1), goal)


def stream_xy(plant, driver, spin, clock, move, steps, every=2):
    """Stream the move's setpoints [x, y], one every ``every`` steps, on the frozen clock.

    Each setpoint is sampled at the start of the step it arrives at, with the
    time_from_start of its sample (plus 1 ms, as a stream's), so it holds from there.

    Returns
    -------
    list of tuple
        The reference (x, y) of each step at its start: the latest setpoint extrapolated.

    """
    references = []
    for k in range(steps):
        if k % every == 0:
            sample = [r[0] for r in move.sample(np.array([k * DT]))]
            driver.publish(*sample, since=round(k * DT * 1e9) + 10 ** 6)
            spin(until=lambda n=plant.setpoints: plant.setpoints > n)
            held = [Reference(*axis) for axis in zip(*sample, strict=True)]
        references.append(tuple(r.advanced((k % every) * DT) for r in held))
        clock.now += DT
        spin(until=lambda n=plant.steps: plant.steps > n)
    spin(until=lambda: len(driver.states) >= plant.steps)
    return references


def held_grid(references):
    """Return (t, p, v, a) of the references, each (2K + 1, axes), as held over each step.

    At the start of step k its reference, EPS before its end the same extrapolated, so
    the offline models' piecewise-linear input holds it over the step (the node holds
    the acceleration of the step's start).
    """
    k = len(references)
    t = np.repeat(np.arange(k + 1) * DT, 2)[1:-1] - np.tile([0.0, EPS], k)
    t = np.append(t, k * DT)
    rows = [r.advanced(dt) for step in references for dt in (0.0, DT - EPS) for r in step]
    rows += [r.advanced(DT) for r in references[-1]]
    values = np.array(rows).reshape(2 * k + 1, len(references[0]), 3)
    return (t, *np.moveaxis(values, -1, 0))


def after_each_step(states):
    """Return the rows of the held grid at the end of every step (from the first one).

    The offline models' states there; of a reference, its value at the next step's start.
    """
    return states[2::2]


def test_two_axes_joint_states_names_sizes_and_rest(make_rig, manual_clock):
    plant, driver, spin = make_rig(manual_clock, **XY)
    assert plant.states.shape == (2, 12)
    for m in driver.states:
        assert list(m.name) == NAMES_XY and len(m.position) == 12 and len(m.velocity) == 12
    # At rest without setpoints: on (initial_position, initial_position_y), hanging.
    assert list(driver.states[-1].position) == [0.0, 0.1] + [0.0] * 10
    assert list(driver.states[-1].velocity) == [0.0] * 12


def test_two_axis_setpoints_match_two_planar_pendulums(make_rig, manual_clock):
    """The node's states are simulate_xy's under the same held accelerations.

    A diagonal PIC move of the rig (the shaper section of quintuple_pendulum.yaml) as
    a 500 Hz setpoint stream into the 1 kHz plant; the offline run takes 10 RK4 steps
    per step of the node, so the comparison also bounds the node's own RK4 error.
    """
    plant, driver, spin = make_rig(manual_clock, **XY)
    move = xy_move((0.25, 0.3))
    del driver.states[:-1]  # from the last state at rest
    references = stream_xy(plant, driver, spin, manual_clock, move,
                           round((move.duration + 0.3) / DT))
    _, q, v = arrays(driver.states)
    # The ideal drive puts the trolley on the extrapolated setpoint: to rounding.
    end = np.array([[r.advanced(DT)[:2] for r in step] for step in references])
    np.testing.assert_allclose(q[1:, :2], end[:, :, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v[1:, :2], end[:, :, 1], rtol=0, atol=1e-12)
    assert q[-1, :2] == pytest.approx([0.25, 0.3], abs=1e-12)
    pendulum = plant.pendulum
    t, _, _, a_ref = held_grid(references)
    x, y = simulate_xy(pendulum, t, a_ref[:, 0], a_ref[:, 1], substeps=10)
    offline = np.stack([after_each_step(s) for s in (x, y)], axis=1)  # (K, axis, state)
    angles, rates = slice(2, 2 + pendulum.n), slice(2 + pendulum.n, None)
    assert np.max(np.abs(q[:, 2:])) > 0.02  # both planes swing [rad]
    assert np.max(np.abs(q[:, 7:])) > 0.02
    # RK4 at 1 ms against 0.1 ms: the node's step error, 9e-10 rad measured.
    np.testing.assert_allclose(q[1:, 2:], offline[:, :, angles].reshape(-1, 10), rtol=0,
                               atol=1e-7)
    np.testing.assert_allclose(v[1:, 2:], offline[:, :, rates].reshape(-1, 10), rtol=0,
                               atol=1e-6)


def test_an_x_only_move_leaves_the_y_plane_exactly_at_rest(make_rig, manual_clock):
    plant, driver, spin = make_rig(manual_clock, **XY)
    move = xy_move((0.2, 0.1))
    del driver.states[:-1]
    references = stream_xy(plant, driver, spin, manual_clock, move, 1200)
    _, q, v = arrays(driver.states)
    assert np.max(np.abs(q[:, 2:7])) > 0.02  # x swings
    assert np.all(q[:, 1] == 0.1) and np.all(q[:, 7:] == 0.0)
    assert np.all(v[:, 1] == 0.0) and np.all(v[:, 7:] == 0.0)
    # And x is the one-axis plant's: the pendulum under the x accelerations alone.
    t, _, _, a_ref = held_grid(references)
    x = after_each_step(simulate(plant.pendulum, t, a_ref[:, 0], substeps=10))
    np.testing.assert_allclose(q[1:, 2:7], x[:, 2:7], rtol=0, atol=1e-7)


def test_two_axis_setpoints_need_both_entries(make_rig, manual_clock):
    plant, driver, spin = make_rig(manual_clock, **XY)
    clock = manual_clock

    def step(*setpoint, **fields):
        taken = plant.setpoints + plant._ignored
        driver.publish(*setpoint, **fields)
        spin(until=lambda: plant.setpoints + plant._ignored > taken)
        clock.now += DT
        spin(until=lambda n=plant.steps: plant.steps > n)

    for bad in ([0.5], [0.5, math.nan], [math.inf, 0.5]):
        step(bad, [0.0, 0.0], [0.0, 0.0])
        step([0.5, 0.5], [0.0, 0.0], [0.0, math.nan])
        step([0.5, 0.5], [0.0], [0.0, 0.0])
        step([0.5, 0.5], [0.0, 0.0], [0.0, 0.0], empty='accelerations')
    assert plant.setpoints == 0 and plant._ignored == 12
    step([0.25, -0.05], [0.0, 0.0], [0.0, 0.0])  # a valid one: taken at once
    spin(until=lambda: len(driver.states) >= plant.steps)
    positions = np.array([m.position[:2] for m in driver.states])
    assert np.all(positions[:-1] == [0.0, 0.1]) and list(positions[-1]) == [0.25, -0.05]
    spin(until=lambda: driver.warnings('ignoring setpoint'))  # the first one is never held
    assert driver.warnings('ignoring setpoint')[0] == (
        'ignoring setpoint with positions [0.5], expected [x, y] (1 ignored so far)')


def xy_trajectory(move, names, rate=50.0):
    """Return the move as a JointTrajectory of two joints (x, y), starting at its arrival.

    The points of both axes' one-axis trajectories (trajectory.points), each axis
    sampled at all of them.
    """
    t = np.union1d(points(move.x, rate)[0], points(move.y, rate)[0])
    p, v, a = move.sample(t)
    return JointTrajectory(joint_names=names, points=[JointTrajectoryPoint(
        positions=pk.tolist(), velocities=vk.tolist(), accelerations=ak.tolist(),
        time_from_start=Duration(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9))
        for ns, pk, vk, ak in zip(np.round(t * 1e9).astype(int).tolist(), p, v, a,
                                  strict=True)])


def test_the_two_axis_plant_samples_a_trajectory_of_two_joints(make_rig, manual_clock):
    plant, driver, spin = make_rig(manual_clock, input='trajectory', **XY)
    move = xy_move((0.25, 0.3))
    good = xy_trajectory(move, ['bridge', 'trolley'])  # any names: the first is x
    one = xy_trajectory(move, ['bridge', 'trolley'])
    one.joint_names = ['bridge']
    short = xy_trajectory(move, ['bridge', 'trolley'])
    short.points[3].velocities = [0.0]
    for bad, words in ((one, r"^expected two joints \(x, y\), got \['bridge'\]$"),
                       (short, '^a point without position, velocity or acceleration of '
                        'each joint$')):
        with pytest.raises(ValueError, match=words):
            Trajectory(bad, 0, axes=2)
        driver.trajectory.publish(bad)  # the node ignores it
        spin(until=lambda n=plant._ignored: plant._ignored > n)
    assert plant.trajectories == 0 and not plant.receiving
    driver.trajectory.publish(good)
    spin(until=lambda: plant.trajectories == 1)
    start, mark = plant._trajectory.start, len(driver.states)
    end = plant.steps + round((move.duration + 0.05) / DT)
    while plant.steps < end:
        manual_clock.now += 10 * DT  # ten steps a callback
        spin(until=lambda n=plant.steps: plant.steps > n)
    spin(until=lambda: len(driver.states) >= plant.steps)
    states = driver.states[mark:]
    t = np.array([(m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec - plant._anchor
                   - start) * 1e-9 for m in states])
    q = np.array([m.position for m in states])
    v = np.array([m.velocity for m in states])
    p_exact, v_exact, _ = move.sample(t)
    # As one axis's (test_ros_interfaces): the 50 Hz spline is the move to under 1e-6 m.
    np.testing.assert_allclose(q[:, :2], p_exact, rtol=0, atol=2e-6)
    np.testing.assert_allclose(v[:, :2], v_exact, rtol=0, atol=2e-5)
    assert q[-1, :2] == pytest.approx([0.25, 0.3], abs=1e-9) and plant.receiving
    assert np.max(np.abs(q[:, 2:7])) > 1e-3 and np.max(np.abs(q[:, 7:])) > 1e-3


def test_following_a_trajectory_the_plant_catches_up_exactly_on_a_stall(make_rig,
                                                                        manual_clock):
    """A stall of the plant shorter than MAX_TRAJECTORY_CATCH_UP changes nothing.

    The same move three times on manual clocks, ten steps a callback; the second run has
    one callback 0.6 s late in the middle of the move (all of it integrated at once), the
    third one 1.5 s late (0.5 s of it dropped: the simulation pauses, as for setpoints).
    """
    move = xy_move((0.25, 0.3))
    runs = []
    for late in (10, 600, 1500):  # steps of the late callback
        clock = type(manual_clock)()
        plant, driver, spin = make_rig(clock, input='trajectory', **XY)
        driver.trajectory.publish(xy_trajectory(move, ['x', 'y']))
        # The earlier runs' drivers reach this plant too: the same trajectory, taken at
        # the same clock time (the clock stands until the loop), so any copy is this one.
        spin(until=lambda p=plant: p.trajectories >= 1)
        spin(0.2)
        start = plant.steps
        end = start + round((move.duration + 2.0) / DT)
        while plant.steps < end:
            steps = late if plant.steps - start == 400 else 10
            clock.now += min(steps, end - plant.steps) * DT
            spin(until=lambda p=plant, n=plant.steps: p.steps > n)
        runs.append((plant.states, plant.dropped_steps, plant.stalls))
    (exact, *_), (caught_up, dropped, stalls), (paused, dropped_long, stalls_long) = runs
    assert dropped == stalls == 0 and (dropped_long, stalls_long) == (500, 1)
    np.testing.assert_allclose(caught_up, exact, rtol=0, atol=1e-12)
    # The pause skipped 0.5 s of the accelerating trajectory: the load swings (0.05 rad).
    assert np.max(np.abs(paused[:, 2:] - exact[:, 2:])) > 1e-2


def test_a_servo_drive_on_each_axis(make_rig, manual_clock):
    """Servo drive, axes 2: each axis is the offline servo plant under its own reference."""
    servo = {'drive': 'servo', 'trolley_mass': 0.5, 'drive_bandwidth': 30.0,
             'masses': [1.0], 'lengths': [0.25], 'joint_damping': [0.5]}
    plant, driver, spin = make_rig(manual_clock, **XY, **servo)
    assert not plant.plant.ideal
    move = xy_move((0.25, 0.3))
    del driver.states[:-1]
    references = stream_xy(plant, driver, spin, manual_clock, move, 1500)
    _, q, v = arrays(driver.states)
    t, p_ref, v_ref, a_ref = held_grid(references)
    offline = plant_from_config(PlantConfig.from_values(dict(PLANT_VALUES, **XY, **servo)))
    n = plant.pendulum.n
    for axis in range(2):
        states = after_each_step(offline.simulate(
            t, p_ref[:, axis], v_ref[:, axis], a_ref[:, axis], state0=make_state(
                offline.pendulum, u=q[0, axis]), substeps=10))
        node = np.column_stack([q[1:, axis], v[1:, axis], q[1:, 2 + axis * n],
                                v[1:, 2 + axis * n]])
        # The servo loop lags its reference: not the trolley on the setpoint ...
        assert np.max(np.abs(node[:, 0] - after_each_step(p_ref)[:, axis])) > 1e-4
        # ... but the offline servo plant, to the node's RK4 error (3e-8 rad/s measured).
        np.testing.assert_allclose(node, states, rtol=0, atol=1e-6)
