"""ROS isolation, rclpy fixtures and markers shared by the whole suite.

Imported by pytest before any test module, so the environment below is in place before
anything imports or initialises rclpy, and the executables that tests start inherit it:

* ``ROS_DOMAIN_ID`` in 1..101 (0 is everybody's default), held by an exclusive lock on a
  file for the whole run (:func:`_claim_domain`), so that two test runs on one machine
  never share one, whatever their pids;
* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and no static peers, so that nothing leaves
  the machine.

Fixtures
--------
``ros_context``, ``ros_module_context``
    A fresh, initialised :class:`rclpy.context.Context` per test or per module, shut down
    afterwards. Pass it to every node (``Node(..., context=ros_context)``) and executor.
``spin_in_background``
    ``spin_in_background(*nodes, threads=1)`` spins the nodes in an executor on a
    background thread (a ``MultiThreadedExecutor`` for ``threads`` > 1) until the test
    ends; returns the executor. Call it once per executor wanted. After the test every
    executor is stopped first, then every node is destroyed. Request the context fixture
    before this one, so that the context outlives the executors.
``manual_clock``
    A :class:`ManualClock`: monotonic seconds that move only when the test moves them
    (``clock.now += dt``), for the nodes' and the stream's injectable clocks.
``wait_until``
    ``wait_until(condition, timeout=10.0, message='')`` polls ``condition()`` and fails
    the test if it is not true within ``timeout`` seconds (for conditions, never for
    timings).

Markers (registered in ``pytest.ini``)
--------------------------------------
``ros``
    The test needs the ROS middleware or the colcon install. Every test that uses a ROS
    fixture is marked here; the node modules mark themselves, and a test that runs an
    installed executable carries it too.
``slow``
    The test takes more than about a second. ``pytest -m "not slow and not ros"`` is the
    core lane, seconds long; ``make test`` runs everything.

After every test every matplotlib figure is closed, and the process-wide default log
level is set back to INFO: ``rclpy.init(args=[..., '--log-level', 'warn'])`` in one test
(a tool's ``main`` run in-process) would otherwise silence the INFO lines of every later
test.
"""

import fcntl
import os
import sys
import tempfile
import threading
import time

import pytest

#: The ROS fixtures: a test that uses one (directly or through another fixture) is ``ros``.
ROS_FIXTURES = {'ros_context', 'ros_module_context', 'spin_in_background'}
_held_locks = []


def _claim_domain() -> int:
    """Return a ROS domain in 1..101 that no other test run on this machine holds.

    Each run keeps an exclusive lock on one file per domain for as long as it lives (the
    kernel drops it when the process ends, however it ends). Starting from the pid
    spreads the runs; a domain held by another run is skipped.
    """
    start = os.getpid() % 101
    for k in range(101):
        domain = 1 + (start + k) % 101
        path = os.path.join(tempfile.gettempdir(), f'shaped_cmd_ros.ros_domain.{domain}.lock')
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held_locks.append(fd)
        return domain
    raise RuntimeError('every ROS domain 1..101 is held by another test run')


os.environ['ROS_DOMAIN_ID'] = str(_claim_domain())
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; it would override the range


def pytest_collection_modifyitems(config, items):
    """Mark every test that uses a ROS fixture as ``ros``."""
    for item in items:
        if ROS_FIXTURES & set(getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.ros)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    if 'matplotlib.pyplot' in sys.modules:
        sys.modules['matplotlib.pyplot'].close('all')


def _context():
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    return context


@pytest.fixture(autouse=True)
def _default_log_level():
    yield
    if 'rclpy' in sys.modules:
        from rclpy.logging import LoggingSeverity, set_logger_level

        set_logger_level('', LoggingSeverity.INFO)


@pytest.fixture
def ros_context():
    """Return an initialised rclpy context of its own for one test."""
    context = _context()
    yield context
    context.try_shutdown()


@pytest.fixture(scope='module')
def ros_module_context():
    """Return an initialised rclpy context shared by the tests of one module."""
    context = _context()
    yield context
    context.try_shutdown()


class _BackgroundSpin:
    def __init__(self, nodes, threads):
        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

        context = nodes[0].context
        self.nodes = nodes
        self.executor = (MultiThreadedExecutor(num_threads=threads, context=context)
                         if threads > 1 else SingleThreadedExecutor(context=context))
        for node in nodes:
            self.executor.add_node(node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException, ShutdownException

        try:
            self.executor.spin()
        except (ExternalShutdownException, ShutdownException):
            pass  # the context or the executor went first: nothing left to spin

    def stop(self):
        self.executor.shutdown(timeout_sec=5.0)
        self.thread.join(timeout=10.0)


@pytest.fixture
def spin_in_background():
    """Return ``start(*nodes, threads=1) -> executor``; everything stops after the test."""
    spins = []

    def start(*nodes, threads=1):
        spin = _BackgroundSpin(nodes, threads)
        spins.append(spin)
        return spin.executor

    yield start
    for spin in reversed(spins):
        spin.stop()
    for spin in reversed(spins):
        for node in spin.nodes:
            node.destroy_node()  # harmless if the test (or another node) did it already


class ManualClock:
    """Monotonic seconds [s] that only move when the test moves them."""

    def __init__(self, now: float = 1000.0):
        self.now = now

    def __call__(self) -> float:
        """Return the time [s]."""
        return self.now


@pytest.fixture
def manual_clock():
    """Return a fresh :class:`ManualClock`."""
    return ManualClock()


@pytest.fixture
def wait_until():
    """Return ``wait(condition, timeout=10.0, message='')`` that fails on timeout."""
    def wait(condition, timeout=10.0, message=''):
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                pytest.fail(f'condition not met within {timeout:g} s: {message}')
            time.sleep(0.005)

    return wait
