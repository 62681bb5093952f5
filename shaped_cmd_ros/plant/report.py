"""Print the linear modes of a configured plant with its drive, as a design-style table.

``python -m shaped_cmd_ros.plant.report --ros-args --params-file FILE [-p name:=value]``
reads the ``plant`` parameters as ``plant_node`` does, prints the closed-loop modes
(:func:`~shaped_cmd_ros.plant.drive.format_modes`: frequency, damping ratio, share of the
swing) and, for a servo drive, the ideal drive's beside them, and exits 0; a bad
parameter gives one error line and exit code 2. No ROS needed.
"""

from __future__ import annotations

import sys

from ..config import ConfigError, PlantConfig, parse_ros_args
from .drive import format_modes, plant_from_config


def main(argv=None) -> int:
    """Print the table for the arguments (default ``sys.argv[1:]``); return the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        values, _ = parse_ros_args(argv, 'plant')
        cfg = PlantConfig.from_values(values)
    except ConfigError as exc:
        print(f'plant modes: error: {exc}', file=sys.stderr)
        return 2
    print(format_modes(plant_from_config(cfg)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
