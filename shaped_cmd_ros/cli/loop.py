"""What every form of the closed-loop demo shares.

rclpy set up for its runs, and the methods designed once before them.
"""

from __future__ import annotations

import contextlib

import rclpy
from rclpy.signals import SignalHandlerOptions

from ..config import ConfigError, ros_args_without_parameters
from ..design import DesignError
from ..nodes.runner import stop_on_signals


@contextlib.contextmanager
def closed_loop(argv):
    """Initialise rclpy for the demo's runs; yield (context, stop event); shut down."""
    with stop_on_signals() as stop:
        # Warnings and errors only, unless the command line sets --log-level (it comes later).
        rclpy.init(args=['demo', '--ros-args', '--log-level', 'warn',
                         *ros_args_without_parameters(argv)],
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            yield rclpy.get_default_context(), stop
        finally:
            rclpy.try_shutdown()


def design_each(methods, design) -> tuple[dict, list[str]]:
    """Return ``{method: design(method)}`` and a note for each method that cannot be had.

    A method whose configuration or design is refused (``ConfigError``, ``DesignError``)
    is left out of the runs with ``<method>: skipped: <reason>``; the others run.
    """
    designed, notes = {}, []
    for method in methods:
        try:
            designed[method] = design(method)
        except (ConfigError, DesignError) as exc:
            notes.append(f'{method}: skipped: {exc}')
    return designed, notes
