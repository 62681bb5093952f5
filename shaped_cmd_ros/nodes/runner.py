"""Running a node as an executable: the one ``main`` of ``shaper_node`` and ``plant_node``.

The minimal pattern of the rclpy examples (init, make the node, spin, destroy it, shut
down), with what a machine's nodes need on top:

* the parameter files are read before ``rclpy.init``, so a missing or malformed one gives
  one clear line instead of rcl's generic "Failed to parse global arguments";
* a bad parameter or an infeasible design ends the program with one line on stderr,
  ``<program>: error: <reason>``, and exit code 2;
* SIGINT and SIGTERM set an event that the spin loop checks (rclpy's own handlers are
  off): the loop ends first and the node is destroyed after its last callback, so no
  callback finds its publisher gone; the exit code is then 0;
* a node's ``interrupt`` event, if it has one, is set by the signal too, so that a long
  callback (a design) can give up at once;
* a node with ``wind_down()`` gets a bounded time to bring its machine to rest first:
  ``wind_down()`` starts it and returns how long to wait at most [s], and the node is
  spun until its ``at_rest`` is true, that time has passed, or a second signal comes.

A node may carry ``threaded_nodes``: nodes spun by executors of their own on threads of
their own (the shaper's setpoint stream), so that a long callback of the main node never
holds them up.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ..cli.tool import error_line
from ..config import ConfigError, parse_ros_args
from ..design import DesignError
from .params import asks_for_help

#: Longest time [s] before a spin loop notices SIGINT or SIGTERM.
SHUTDOWN_POLL = 0.1
#: Longest time [s] that a thread holding the GIL keeps it before a threaded node's
#: executor may run: Python's default of 5 ms would stall a 500 Hz stream for periods.
SWITCH_INTERVAL = 2.5e-4


def error(program: str, message: str) -> int:
    """Print ``program: error: message`` on one line to stderr; return exit code 2."""
    print(error_line(program, message), file=sys.stderr)
    return 2


@contextmanager
def stop_on_signals():
    """Turn SIGINT and SIGTERM into an event that the spin loops check, while in the block.

    Main thread only.

    Yields
    ------
    threading.Event
        Set by either signal; its attribute ``also``, a list of events, are set with it.

    """
    stop = threading.Event()
    stop.also = []

    def handler(*_):
        stop.set()
        for event in stop.also:
            event.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _spin(executor, stop: threading.Event, until=lambda: False) -> None:
    while not stop.is_set() and not until():
        executor.spin_once(timeout_sec=SHUTDOWN_POLL)


def _wind_down(node, executor, stop: threading.Event) -> None:
    """Give a node with ``wind_down`` its bounded time to come to rest after a signal."""
    if not hasattr(node, 'wind_down'):
        return
    stop.clear()  # a second signal ends the wait
    deadline = time.monotonic() + node.wind_down()
    _spin(executor, stop, lambda: node.at_rest or time.monotonic() >= deadline)


def run_node(program: str, node_name: str, make_node: Callable[[], object], argv=None,
             executor_class=SingleThreadedExecutor, help_text: str = '') -> int:
    """Run the node that ``make_node()`` builds until SIGINT or SIGTERM.

    Parameters
    ----------
    program : str
        The executable's name, for error lines.
    node_name : str
        The node's name: the sections of the parameter files that apply.
    make_node : callable
        Builds the node once rclpy is initialised; may raise
        :class:`~shaped_cmd_ros.config.ConfigError` or
        :class:`~shaped_cmd_ros.design.DesignError`.
    argv : list of str, optional
        The command line, program name first (``sys.argv`` by default).
    executor_class : type
        Executor of the main node.
    help_text : str
        Printed for ``-h`` or ``--help`` (outside ``--ros-args``), then exit code 0.

    Returns
    -------
    int
        0 after a signal or for help, 2 for bad parameters or an infeasible design.

    """
    argv = sys.argv if argv is None else argv
    if help_text and asks_for_help(argv[1:]):
        print(help_text)
        return 0
    with stop_on_signals() as stop:
        try:
            parse_ros_args(argv[1:], node_name)
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except ConfigError as exc:
            return error(program, str(exc))
        except RuntimeError as exc:  # rclpy's RCLError: rcl refused the arguments
            return error(program, str(exc).split(', at ')[0])
        executor = executor_class()
        side, threads, node, done = [], [], None, threading.Event()
        try:
            node = make_node()
            if hasattr(node, 'interrupt'):
                stop.also.append(node.interrupt)
            for extra in getattr(node, 'threaded_nodes', ()):
                sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL))
                side.append(SingleThreadedExecutor())
                side[-1].add_node(extra)
                threads.append(threading.Thread(target=_spin, args=(side[-1], done),
                                                name=extra.get_name(), daemon=True))
                threads[-1].start()
            executor.add_node(node)
            _spin(executor, stop)
            _wind_down(node, executor, stop)
        except (ConfigError, DesignError) as exc:
            return error(program, str(exc))
        finally:
            done.set()
            for thread in threads:
                thread.join()
            for ex in side + [executor]:
                ex.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0
