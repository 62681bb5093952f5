"""Console entry points: a signal that arrives while the modules still import is quiet.

Importing rclpy, numpy and scipy takes about half a second; a SIGINT in that time would
print Python's KeyboardInterrupt traceback, and a SIGTERM would kill the process with
-15. Here both end it with exit code 0 until the executable's ``main`` (or rclpy.init)
installs its own handlers.
"""

import importlib
import signal


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _launch(module: str) -> int:
    signal.signal(signal.SIGTERM, _interrupt)  # rclpy.init replaces it for the nodes
    try:
        main = importlib.import_module(module).main
    except KeyboardInterrupt:
        return 0
    return main()


def shaper_node() -> int:
    """Run ``shaper_node``."""
    return _launch('shaped_cmd_ros.nodes.shaper')


def shaper_xy_node() -> int:
    """Run ``shaper_xy_node``."""
    return _launch('shaped_cmd_ros.nodes.shaper_xy')


def plant_node() -> int:
    """Run ``plant_node``."""
    return _launch('shaped_cmd_ros.nodes.plant')


def design() -> int:
    """Run ``design``."""
    return _launch('shaped_cmd_ros.cli.design')


def demo() -> int:
    """Run ``demo``."""
    return _launch('shaped_cmd_ros.cli.demo')


def identify() -> int:
    """Run ``identify``."""
    return _launch('shaped_cmd_ros.cli.identify')
