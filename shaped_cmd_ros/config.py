"""Parameters of the nodes and tools, validated into immutable configurations.

One table per node declares every parameter (name, type, default, description with
units, range). The ROS nodes declare their parameters from it, the ``design`` and
``demo`` tools read the same names from ``--ros-args``, and both turn the values into the
same dataclass with the same checks, so a file that ``design`` accepts is one the node
accepts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import yaml

from .modes import Modes

REQUIRED = None  # default of a parameter that has none


class ConfigError(ValueError):
    """A bad parameter value; ``str()`` names the parameter and the reason."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"parameter '{name}': {reason}")
        self.name = name


@dataclass(frozen=True)
class Param:
    """One declared parameter.

    ``kind`` is one of ``double``, ``double[]``, ``int[]``, ``string``, ``bool``; ``low``
    and ``high`` bound a double (inclusive) for the ROS descriptor and the checks.
    """

    name: str
    kind: str
    default: object
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False


METHODS = ('pic', 'wic', 'torb', 'zv', 'zvd', 'ei', 'ruckig')

SHAPER_PARAMS = (
    Param('sample_rate', 'double', 500.0, 'setpoints published per second [Hz]', 1.0, 1e5,
          read_only=True),
    Param('method', 'string', 'pic', 'command: ' + ', '.join(METHODS)),
    Param('natural_frequencies', 'double[]', REQUIRED, 'modes to cancel [rad/s]'),
    Param('damping_ratios', 'double[]', [0.0],
          'damping ratio of each mode, or one for all [-], 0 <= zeta < 1'),
    Param('max_acceleration', 'double', REQUIRED, 'acceleration limit [m/s^2]', 0.0, math.inf),
    Param('max_velocity', 'double', REQUIRED, 'velocity limit [m/s]', 0.0, math.inf),
    Param('max_jerk', 'double', 0.0, 'jerk limit of the ruckig method [m/s^3], 0: unlimited',
          0.0, math.inf),
    Param('command_length', 'double', 0.0,
          'tau of the accelerate and decelerate segments [s], 0: the shortest', 0.0, math.inf),
    Param('max_command_length', 'double', 60.0,
          'longest command length any design may use [s], > 0', 0.0, math.inf),
    Param('minimum_time', 'bool', False,
          'with command_length 0: shortest command using excess terms'),
    Param('derivative_modes', 'int[]', [],
          '1-based modes that also get zero-derivative (robust) constraints'),
    Param('extra_frequencies', 'double[]', [], 'virtual design frequencies [rad/s]'),
    Param('frequency_tolerance', 'double', 0.0,
          'relative band over which every mode may be off (0.15 = +-15 %), 0: none', 0.0, 0.9),
    Param('damping_tolerance', 'double', 0.0,
          'absolute band on every damping ratio for the band design (0.02 = zeta +- 0.02), '
          '0: none', 0.0, 0.99),
    Param('residual_tolerance', 'double', 0.05,
          'allowed residual of every mode over that of an unshaped velocity step [-]',
          0.0, 1.0),
    Param('initial_position', 'double', 0.0, 'position at start-up [m]', read_only=True),
    Param('position_limits', 'double[]', [], '[min, max] goal positions [m], []: none'),
)

PLANT_PARAMS = (
    Param('masses', 'double[]', REQUIRED, 'point masses, top to bottom [kg]', read_only=True),
    Param('lengths', 'double[]', REQUIRED, 'cable lengths, top to bottom [m]', read_only=True),
    Param('gravity', 'double', 9.81, 'gravitational acceleration [m/s^2]', 0.0, math.inf,
          read_only=True),
    Param('joint_damping', 'double[]', [0.0],
          'viscous damping at each joint, or one for all [N m s/rad]', read_only=True),
    Param('rate', 'double', 1000.0, 'integration and publishing rate [Hz]', 1.0, 1e5,
          read_only=True),
    Param('initial_position', 'double', 0.0, 'trolley position at start-up [m]',
          read_only=True),
)


def check_value(param: Param, value):
    """Return ``value`` converted to the parameter's type, or raise :class:`ConfigError`.

    Integers are accepted for doubles (YAML writes 1 for 1.0); booleans are not numbers.
    """
    name, kind = param.name, param.kind
    if value is None:
        raise ConfigError(name, 'is required (no default)')
    if kind == 'double':
        value = _number(name, value)
        if param.low is not None and value < param.low or \
                param.high is not None and value > param.high:
            raise ConfigError(name, f'must be in [{param.low:g}, {param.high:g}], got {value:g}')
        return value
    if kind == 'string':
        if not isinstance(value, str):
            raise ConfigError(name, f'expected a string, got {value!r}')
        return value
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ConfigError(name, f'expected true or false, got {value!r}')
        return value
    if not isinstance(value, (list, tuple)):
        raise ConfigError(name, f'expected a list, got {value!r}')
    if kind == 'double[]':
        return tuple(_number(name, x) for x in value)
    if kind == 'int[]':
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in value):
            raise ConfigError(name, f'expected a list of integers, got {value!r}')
        return tuple(value)
    raise AssertionError(kind)


def _number(name, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(name, f'expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(name, f'must be finite, got {value}')
    return value


def _checked(params, values: dict) -> dict:
    known = {p.name for p in params}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(unknown[0], 'unknown parameter; expected one of '
                          + ', '.join(sorted(known)))
    return {p.name: check_value(p, values.get(p.name, p.default)) for p in params}


@dataclass(frozen=True)
class ShaperConfig:
    """The validated parameters of the shaper (see :data:`SHAPER_PARAMS` for units)."""

    natural_frequencies: tuple
    max_acceleration: float
    max_velocity: float
    sample_rate: float = 500.0
    method: str = 'pic'
    damping_ratios: tuple = (0.0,)
    max_jerk: float = 0.0
    command_length: float = 0.0
    max_command_length: float = 60.0
    minimum_time: bool = False
    derivative_modes: tuple = ()
    extra_frequencies: tuple = ()
    frequency_tolerance: float = 0.0
    damping_tolerance: float = 0.0
    residual_tolerance: float = 0.05
    initial_position: float = 0.0
    position_limits: tuple = field(default=())

    @classmethod
    def from_values(cls, values: dict, start_within_limits: bool = True) -> ShaperConfig:
        """Validate a mapping of parameter names to values (types, ranges, consistency).

        ``start_within_limits`` checks ``initial_position`` against ``position_limits``:
        right at start-up; a running node checks where it stands instead.
        """
        v = _checked(SHAPER_PARAMS, values)
        if v['method'] not in METHODS:
            raise ConfigError('method', f"expected one of {', '.join(METHODS)}, "
                              f"got {v['method']!r}")
        for name in ('max_acceleration', 'max_velocity', 'max_command_length'):
            if v[name] <= 0.0:
                raise ConfigError(name, f'must be > 0, got {v[name]:g}')
        if v['residual_tolerance'] <= 0.0:
            raise ConfigError('residual_tolerance', 'must be > 0')
        cfg = cls(**v)
        try:
            modes = cfg.modes
        except ValueError as exc:
            name, _, reason = str(exc).partition(': ')
            raise ConfigError(name, reason) from None
        n = len(modes)
        bad = [k for k in cfg.derivative_modes if not 1 <= k <= n]
        if bad:
            raise ConfigError('derivative_modes', f'mode numbers must be in 1..{n}, got {bad}')
        if len(set(cfg.derivative_modes)) != len(cfg.derivative_modes):
            raise ConfigError('derivative_modes', 'duplicate mode numbers')
        if any(w <= 0.0 for w in cfg.extra_frequencies):
            raise ConfigError('extra_frequencies', 'must be > 0 rad/s')
        if cfg.position_limits:
            lims = cfg.position_limits
            if len(lims) != 2 or not lims[0] < lims[1]:
                raise ConfigError('position_limits', 'expected [min, max] with min < max, got '
                                  f'{list(cfg.position_limits)}')
            if start_within_limits and not cfg.within_limits(cfg.initial_position):
                raise ConfigError('initial_position', 'outside position_limits')
        if cfg.command_length > cfg.max_command_length:
            raise ConfigError('command_length', f'{cfg.command_length:g} s exceeds '
                              f'max_command_length {cfg.max_command_length:g} s')
        if cfg.minimum_time and cfg.command_length > 0.0:
            raise ConfigError('minimum_time', 'needs command_length 0 (it chooses the length)')
        # The band design: a frequency band, a damping band, or both.
        band = next((name for name in ('frequency_tolerance', 'damping_tolerance')
                     if getattr(cfg, name) > 0.0), None)
        if cfg.minimum_time and band:
            raise ConfigError('minimum_time', f'cannot be combined with {band}')
        if band and cfg.command_length > 0.0:
            raise ConfigError(band, 'needs command_length 0 (it chooses the length)')
        if (cfg.minimum_time or band) and cfg.method not in ('pic', 'wic'):
            name = 'minimum_time' if cfg.minimum_time else band
            raise ConfigError(name, f"applies to the pic and wic methods, not {cfg.method!r}")
        return cfg

    @property
    def modes(self):
        """Return the design :class:`~shaped_cmd_ros.modes.Modes` (physical modes only)."""
        return Modes(self.natural_frequencies, self.damping_ratios)

    def within_limits(self, position: float) -> bool:
        """Return True if ``position`` [m] is allowed by ``position_limits``."""
        if not self.position_limits:
            return True
        return self.position_limits[0] <= position <= self.position_limits[1]


@dataclass(frozen=True)
class PlantConfig:
    """The validated parameters of the plant (see :data:`PLANT_PARAMS` for units)."""

    masses: tuple
    lengths: tuple
    gravity: float = 9.81
    joint_damping: tuple = (0.0,)
    rate: float = 1000.0
    initial_position: float = 0.0

    @classmethod
    def from_values(cls, values: dict) -> PlantConfig:
        """Validate a mapping of parameter names to values."""
        cfg = cls(**_checked(PLANT_PARAMS, values))
        if not cfg.masses:
            raise ConfigError('masses', 'at least one mass is required')
        if len(cfg.lengths) != len(cfg.masses):
            raise ConfigError('lengths', f'expected {len(cfg.masses)} values (one per mass), '
                              f'got {len(cfg.lengths)}')
        for name in ('masses', 'lengths'):
            if any(x <= 0.0 for x in getattr(cfg, name)):
                raise ConfigError(name, 'must be > 0')
        if cfg.gravity <= 0.0:
            raise ConfigError('gravity', 'must be > 0')
        if len(cfg.joint_damping) not in (1, len(cfg.masses)):
            raise ConfigError('joint_damping', f'expected 1 or {len(cfg.masses)} values')
        if any(c < 0.0 for c in cfg.joint_damping):
            raise ConfigError('joint_damping', 'must be >= 0')
        return cfg


#: ROS options that take a value and that the offline tools pass on or ignore.
_ROS_OPTIONS_WITH_VALUE = ('-r', '--remap', '--log-level', '-e', '--enclave')


def _ros_tokens(argv):
    """Yield (kind, arguments) for argv: ``file``, ``param``, ``ros`` or ``plain``.

    ``ros`` is any other ROS argument (``--ros-args`` and ``--`` included, an option
    together with its value), ``plain`` an argument outside ``--ros-args``.
    """
    i, in_ros = 0, False
    while i < len(argv):
        arg = argv[i]
        value = argv[i + 1: i + 2]
        if arg == '--ros-args':
            in_ros = True
            yield 'ros', [arg]
        elif arg == '--' and in_ros:
            in_ros = False
            yield 'ros', [arg]
        elif not in_ros:
            yield 'plain', [arg]
        elif arg == '--params-file':
            if not value:
                raise ConfigError('--params-file', 'needs a file name')
            yield 'file', value
            i += 1
        elif arg in ('-p', '--param'):
            if not value or ':=' not in value[0]:
                raise ConfigError(arg, 'expected name:=value')
            yield 'param', value
            i += 1
        elif arg in _ROS_OPTIONS_WITH_VALUE:
            yield 'ros', [arg] + value
            i += 1
        else:
            yield 'ros', [arg]
        i += 1


def parse_ros_args(argv, node_name: str) -> tuple[dict, list]:
    """Read ``--ros-args --params-file FILE -p name:=value`` as ``ros2 run`` passes them.

    Files apply in order, then ``-p`` overrides, as rcl does; in a file, the sections
    ``/**``, ``node_name`` and any ``.../node_name`` apply. Values of ``-p`` are YAML.

    Returns
    -------
    (dict, list)
        The parameter values, and the arguments outside ``--ros-args``.

    Raises
    ------
    ConfigError
        For an unreadable file or a malformed override.

    """
    tokens = list(_ros_tokens(argv))
    values = {}
    for kind, args in tokens:
        if kind == 'file':
            values.update(load_params_file(args[0], node_name))
    for kind, args in tokens:
        if kind == 'param':
            name, _, text = args[0].partition(':=')
            try:
                values[name] = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise ConfigError(name, f'cannot parse value {text!r}: {exc}') from None
    return values, [a for kind, args in tokens if kind == 'plain' for a in args]


def ros_args_without_parameters(argv) -> list:
    """Return the ROS arguments of argv (remaps, log level, ...) without the parameters."""
    return [a for kind, args in _ros_tokens(argv) if kind == 'ros' for a in args]


def load_params_file(path: str, node_name: str) -> dict:
    """Return the ``ros__parameters`` that apply to ``node_name`` in a ROS 2 params file."""
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f) or {}
    except OSError as exc:
        raise ConfigError('--params-file', f'cannot read {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        where = ' '.join(str(exc).split())  # one line: the CLIs print one error line
        raise ConfigError('--params-file', f'{path} is not valid YAML: {where}') from None
    if not isinstance(data, dict):
        raise ConfigError('--params-file', f'{path}: expected a mapping of node names')
    values = {}
    for key in sorted(data, key=lambda k: k != '/**'):  # wildcard first, node section wins
        section = data[key]
        if key in ('/**', node_name, '/' + node_name) or str(key).endswith('/' + node_name):
            if not isinstance(section, dict) or 'ros__parameters' not in section:
                raise ConfigError('--params-file', f'{path}: section {key!r} has no '
                                  'ros__parameters')
            values.update(section['ros__parameters'] or {})
    return values
