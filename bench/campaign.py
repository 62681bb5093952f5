"""Reliability campaign: the faults and floods that once broke the loop, run again.

Runs the installed ``shaper_node`` and ``plant_node`` as processes of their own, as a
user would, and this process as the operator (goals, a probe of setpoints, joint_states
and status). Each scenario prints one line of figures:

* ``soak``: N consecutive moves 0 <-> 0.55 m (PIC, quintuple rig): trolley error at every
  goal and the swing after every move (max |theta| over 1 s after it), first and last.
* ``flood``: 1000 goals/s for 5 s, per method (pic, zvd, torb): the time from the last
  goal until the shaper is at rest there, and the shaper's RSS before and after.
* ``sigstop``: the shaper stopped for 0.5 s mid-move: the largest position step between
  two setpoints after it resumes (a stall pauses the move instead of jumping).
* ``kill9``: the plant killed mid-move and started again: its trolley at the goal.
* ``race``: the plant started 3 s after the shaper, a goal 1 s after its first
  joint_states: the trolley at the goal and at rest.
* ``bad_requests``: a SetParameters request of type 99, 1000 natural frequencies, a goal
  of 1e9 m within wide limits: the shaper still streams, and how long each took.

Run after ``make setup``: ``python bench/campaign.py [--moves N] [--only soak,flood]
[--input trajectory]`` (``make bench`` runs it with the defaults: every scenario; the
soak's plant following ``setpoint``, or with ``--input trajectory`` the shaper's
``joint_trajectory``). ROS domain of its own (from the pid), localhost only. It takes
several minutes: it runs in real time.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LIB = ROOT / 'install' / 'shaped_cmd_ros' / 'lib' / 'shaped_cmd_ros'
PARAMS = ROOT / 'config' / 'quintuple_pendulum.yaml'
GOAL = 0.55
SWING_WINDOW = 1.0  # [s] after each move

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + (os.getpid() + 50) % 101))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


class Operator:
    """Goals out; setpoints, joint_states and the shaper's status in."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64
        from trajectory_msgs.msg import JointTrajectoryPoint

        rclpy.init()
        self.node = Node('campaign')
        self.setpoints, self.states, self.status = [], [], {}
        self.node.create_subscription(
            JointTrajectoryPoint, 'setpoint',
            lambda m: self.setpoints.append((time.monotonic(), m.positions[0],
                                             m.velocities[0])), 1000)
        self.node.create_subscription(
            JointState, 'joint_states',
            lambda m: self.states.append((time.monotonic(), m.position[0], m.velocity[0],
                                          max(abs(x) for x in m.position[1:]))), 1000)
        self.node.create_subscription(
            DiagnosticStatus, 'status', self._on_status,
            QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.goal_pub = self.node.create_publisher(Float64, 'goal', 1000)
        self.Float64 = Float64
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def _on_status(self, msg):
        self.status = {kv.key: kv.value for kv in msg.values}

    def spin(self, seconds: float, until=None) -> bool:
        """Spin for ``seconds`` or until ``until()``; False on a timeout."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.002)
            if until is not None and until():
                return True
        return until is None

    def send(self, goal: float) -> None:
        """Publish a goal [m]."""
        self.goal_pub.publish(self.Float64(data=float(goal)))

    def at_rest_at(self, goal: float) -> bool:
        """Return True when the shaper reports idle at ``goal``."""
        return (self.status.get('state') == 'idle'
                and abs(float(self.status.get('goal', 'nan')) - goal) < 1e-12)

    def close(self):
        """Destroy the node, shut rclpy down."""
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def start(exe: str, *args) -> subprocess.Popen:
    """Start an executable, its log to a file.

    A pipe that nobody reads fills up and blocks the node's logging, and with it the
    node: rclpy writes the log holding the interpreter's lock.
    """
    log = open(Path(os.environ.get('TMPDIR', '/tmp')) / f'campaign_{exe}.log', 'a')
    return subprocess.Popen([str(LIB / exe), '--ros-args', '--params-file', str(PARAMS),
                             *args], stdout=subprocess.DEVNULL, stderr=log, text=True)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=40)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def rss_mb(proc: subprocess.Popen) -> float:
    for line in Path(f'/proc/{proc.pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024
    return float('nan')


def connected(op: Operator, plant: bool = True) -> bool:
    return op.spin(60.0, lambda: op.goal_pub.get_subscription_count() > 0 and op.setpoints
                   and (op.states or not plant) and op.status)


def move_and_settle(op: Operator, goal: float, timeout: float = 30.0):
    """Send a goal, wait until at rest there, then SWING_WINDOW; return (error, swing)."""
    op.send(goal)
    if not op.spin(timeout, lambda: op.at_rest_at(goal)):
        raise RuntimeError(f'the shaper did not reach {goal} m')
    rest = time.monotonic()
    op.spin(SWING_WINDOW)
    window = [s for s in op.states if s[0] >= rest]
    return abs(window[-1][1] - goal), max(s[3] for s in window)


def soak(op: Operator, moves: int, plant_input: str = 'setpoint') -> str:
    shaper, plant = start('shaper_node'), start('plant_node', '-p', f'input:={plant_input}')
    try:
        connected(op)
        rows = [move_and_settle(op, GOAL * ((k + 1) % 2)) for k in range(moves)]
    finally:
        stop(shaper), stop(plant)
    err, swing = np.array(rows).T
    deg = np.degrees(swing)
    return (f'soak      {moves} moves, input {plant_input}: trolley error at the goal max '
            f'{err.max():.2e} m; swing after the move first {deg[0]:.3f} deg, last '
            f'{deg[-1]:.3f}, median {np.median(deg):.3f}, max {deg.max():.3f}')


def flood(op: Operator, method: str) -> str:
    shaper = start('shaper_node', '-p', f'method:={method}')
    try:
        connected(op, plant=False)
        before = rss_mb(shaper)
        rng = np.random.default_rng(0)
        end = time.monotonic() + 5.0
        goal = 0.0
        while time.monotonic() < end:
            goal = float(rng.uniform(-1.0, 1.0))
            op.send(goal)
            op.spin(0.001)
        sent = time.monotonic()
        reached = op.spin(120.0, lambda: op.at_rest_at(goal))
        after = rss_mb(shaper)
    finally:
        stop(shaper)
    took = f'{time.monotonic() - sent:.2f} s' if reached else 'not within 120 s'
    return (f'flood     {method}: 1000 goals/s for 5 s; at rest at the last goal {took} '
            f'after it; RSS {before:.0f} -> {after:.0f} MB')


def sigstop(op: Operator) -> str:
    shaper = start('shaper_node')
    try:
        connected(op, plant=False)
        op.send(GOAL)
        op.spin(1.5)
        mark = len(op.setpoints)
        shaper.send_signal(signal.SIGSTOP)
        time.sleep(0.5)
        shaper.send_signal(signal.SIGCONT)
        op.spin(30.0, lambda: op.at_rest_at(GOAL))
    finally:
        stop(shaper)
    p = np.array([s[1] for s in op.setpoints[mark:]])
    step = np.max(np.abs(np.diff(p)))
    return (f'sigstop   0.5 s mid-move: largest step between setpoints {step:.2e} m '
            f'(0.3 m/s at 500 Hz: 6.0e-04 m a period)')


def kill9(op: Operator) -> str:
    shaper, plant = start('shaper_node'), start('plant_node')
    try:
        connected(op)
        op.send(GOAL)
        op.spin(1.5)
        plant.kill()
        plant.wait()
        plant = start('plant_node')
        op.spin(30.0, lambda: op.at_rest_at(GOAL))
        mark = time.monotonic()
        op.spin(2.0)
        late = [s for s in op.states if s[0] >= mark]
    finally:
        stop(shaper), stop(plant)
    return (f'kill9     plant killed mid-move and restarted: trolley {late[-1][1]:.6f} m '
            f'(goal {GOAL}), velocity {late[-1][2]:.1e} m/s')


def race(op: Operator) -> str:
    shaper = start('shaper_node')
    plant = None
    try:
        connected(op, plant=False)
        time.sleep(3.0)
        op.states.clear()
        plant = start('plant_node')
        op.spin(60.0, lambda: op.states)
        op.spin(1.0)
        op.send(GOAL)
        op.spin(30.0, lambda: op.at_rest_at(GOAL))
        op.spin(1.0)
    finally:
        stop(shaper)
        if plant is not None:
            stop(plant)
    return (f'race      plant 3 s after the shaper, goal 1 s after its first state: trolley '
            f'{op.states[-1][1]:.6f} m, velocity {op.states[-1][2]:.1e} m/s')


def bad_requests(op: Operator) -> str:
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import SetParameters

    shaper = start('shaper_node', '-p', 'position_limits:=[-2.0e9, 2.0e9]')
    try:
        connected(op, plant=False)
        client = op.node.create_client(SetParameters, '/shaper/set_parameters')
        client.wait_for_service(timeout_sec=10.0)
        req = SetParameters.Request(parameters=[Parameter(
            name='max_velocity', value=ParameterValue(type=99))])
        future = client.call_async(req)
        op.spin(10.0, future.done)
        typed = future.done() and not future.result().results[0].successful
        req = SetParameters.Request(parameters=[Parameter(
            name='natural_frequencies',
            value=ParameterValue(type=8, double_array_value=list(np.linspace(1, 100, 1000))))])
        began = time.monotonic()
        future = client.call_async(req)
        op.spin(60.0, future.done)
        many = time.monotonic() - began
        before = rss_mb(shaper)
        began = time.monotonic()
        op.send(1e9)
        op.spin(20.0, lambda: op.status.get('state') == 'moving')
        far = time.monotonic() - began
        after = rss_mb(shaper)
        mark = len(op.setpoints)
        op.spin(1.0)
        alive = shaper.poll() is None and len(op.setpoints) - mark > 400
    finally:
        stop(shaper)
    return (f'requests  type 99 refused: {typed}; 1000 frequencies refused in {many:.2f} s; '
            f'goal 1e9 m moving after {far:.3f} s, RSS {before:.0f} -> {after:.0f} MB; '
            f'still streaming: {alive}')


SCENARIOS = ('bad_requests', 'sigstop', 'kill9', 'race', 'flood', 'soak')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--moves', type=int, default=150, help='moves of the soak')
    parser.add_argument('--only', default=','.join(SCENARIOS),
                        help='comma-separated scenarios to run (default: all): '
                        + ', '.join(SCENARIOS))
    parser.add_argument('--input', choices=('setpoint', 'trajectory'), default='setpoint',
                        help="the soak's plant input")
    args = parser.parse_args()
    only = args.only.split(',')
    unknown = sorted(set(only) - set(SCENARIOS))
    if unknown:
        parser.error(f"unknown scenario {unknown[0]!r}: expected {', '.join(SCENARIOS)}")
    if not (LIB / 'shaper_node').exists():
        print(f'{LIB} is missing: run make setup', file=sys.stderr)
        return 1
    op = Operator()
    lines = []
    try:
        for scenario in (bad_requests, sigstop, kill9, race):
            if scenario.__name__ in only:
                op.setpoints.clear(), op.states.clear()
                lines.append(scenario(op))
                print(lines[-1], flush=True)
        for method in ('pic', 'zvd', 'torb') if 'flood' in only else ():
            lines.append(flood(op, method))
            print(lines[-1], flush=True)
        if 'soak' in only:
            op.setpoints.clear(), op.states.clear()
            lines.append(soak(op, args.moves, args.input))
            print(lines[-1], flush=True)
    finally:
        op.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
