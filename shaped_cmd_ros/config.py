"""Parameters of the nodes and tools, validated into immutable configurations.

One table per node declares every parameter (name, type, default, description with
units, range). The ROS nodes declare their parameters from it, the ``design`` and
``demo`` tools read the same names from ``--ros-args``, and both turn the values into the
same dataclass with the same checks, so a file that ``design`` accepts is one the node
accepts.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from itertools import pairwise

import yaml

from .modes import Modes
from .planners.registry import METHODS, OPTIONS, REGISTRY, taking

REQUIRED = None  # default of a parameter that has none
#: Most design modes (natural and extra frequencies together). The designs are verified
#: up to 30 modes (the square conditions reach a condition number of 6e17 there); a
#: thousand would take minutes of design for a system nobody can identify anyway.
MAX_DESIGN_MODES = 30


class ConfigError(ValueError):
    """A bad parameter value; ``str()`` names the parameter and the reason."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"parameter '{name}': {reason}")
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class Param:
    """One declared parameter.

    ``kind`` is one of ``double``, ``int``, ``double[]``, ``int[]``, ``string``,
    ``string[]``, ``bool``; ``low`` and ``high`` bound a double or an int (inclusive),
    ``above`` from below (exclusive: the value must be greater), for the checks and the
    ROS descriptor (see :func:`rule`). ``one_for_all`` lets a ``double[]`` take a single
    number too, as the list of that one value (``max_acceleration: 0.9`` for both axes).
    """

    name: str
    kind: str
    default: object
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    above: float | None = None
    one_for_all: bool = False


DRIVES = ('ideal', 'servo')
#: What the plant follows: the setpoint stream, or the latest joint_trajectory.
INPUTS = ('setpoint', 'trajectory')

SHAPER_PARAMS = (
    Param('sample_rate', 'double', 500.0, 'setpoints published per second [Hz]', 1.0, 1e5,
          read_only=True),
    Param('method', 'string', 'pic', 'command: ' + ', '.join(METHODS)),
    Param('natural_frequencies', 'double[]', REQUIRED, 'modes to cancel [rad/s]'),
    Param('damping_ratios', 'double[]', [0.0],
          'damping ratio of each mode, or one for all [-], 0 <= zeta < 1'),
    Param('max_acceleration', 'double', REQUIRED, 'acceleration limit [m/s^2]', above=0.0),
    Param('max_velocity', 'double', REQUIRED, 'velocity limit [m/s]', above=0.0),
    Param('max_jerk', 'double', 0.0, 'jerk limit of the ruckig method [m/s^3], 0: unlimited',
          0.0, math.inf),
    Param('command_length', 'double', 0.0,
          'tau of the accelerate and decelerate segments [s], 0: the shortest', 0.0, math.inf),
    Param('max_command_length', 'double', 60.0,
          'longest command length any method may use [s]', above=0.0),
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
          high=1.0, above=0.0),
    Param('velocity_timeout', 'double', 0.5,
          'operator assist: with no velocity_command for this long, a shaped stop [s], '
          '0: none', 0.0, math.inf),
    Param('initial_position', 'double', 0.0, 'position at start-up [m]', read_only=True),
    Param('position_limits', 'double[]', [], '[min, max] goal positions [m], []: none'),
    Param('joint_name', 'string', 'trolley',
          'joint name in joint_trajectory (the ros2_control joint of the trolley)'),
    Param('trajectory_rate', 'double', 0.0,
          'points per second of joint_trajectory in shaped segments [Hz], 0: sample_rate',
          0.0, 1e5),
)

#: The shaper's parameters that the two-axis shaper takes as they are, for both axes.
_XY_SHARED = ('sample_rate', 'method', 'natural_frequencies', 'damping_ratios', 'max_jerk',
              'command_length', 'max_command_length', 'minimum_time', 'derivative_modes',
              'extra_frequencies', 'frequency_tolerance', 'damping_tolerance',
              'residual_tolerance', 'trajectory_rate')
#: The axes of a gantry, in the order of the two-axis lists, setpoints, plant states and
#: joint_states.
AXES = ('x', 'y')

XY_SHAPER_PARAMS = tuple(p for p in SHAPER_PARAMS if p.name in _XY_SHARED) + (
    Param('natural_frequencies_y', 'double[]', [],
          'modes of the y axis [rad/s], []: those of x (natural_frequencies)'),
    Param('damping_ratios_y', 'double[]', [],
          'damping ratios of the y modes, or one for all [-], []: damping_ratios'),
    Param('max_acceleration', 'double[]', REQUIRED,
          'acceleration limit [x, y], or one for both [m/s^2]', one_for_all=True),
    Param('max_velocity', 'double[]', REQUIRED,
          'velocity limit [x, y], or one for both [m/s]', one_for_all=True),
    Param('initial_position', 'double[]', [0.0, 0.0], 'position [x, y] at start-up [m]',
          read_only=True),
    Param('position_limits', 'double[]', [],
          '[x_min, x_max, y_min, y_max] goal positions [m], []: none'),
    Param('joint_names', 'string[]', ['trolley_x', 'trolley_y'],
          'joint names [x, y] of joint_trajectory (ros2_control joints); setpoint lists x, y '
          'in this order'),
)

PLANT_PARAMS = (
    Param('masses', 'double[]', REQUIRED, 'point masses, top to bottom [kg]', read_only=True),
    Param('lengths', 'double[]', REQUIRED, 'cable lengths, top to bottom [m]', read_only=True),
    Param('gravity', 'double', 9.81, 'gravitational acceleration [m/s^2]', above=0.0,
          read_only=True),
    Param('joint_damping', 'double[]', [0.0],
          'viscous damping at each joint, or one for all [N m s/rad]', read_only=True),
    Param('rate', 'double', 1000.0, 'integration and publishing rate [Hz]', 1.0, 1e5,
          read_only=True),
    Param('axes', 'int', 1, 'trolley axes: 1 (x), 2 (an x-y trolley, one planar pendulum '
          'per axis)', 1, 2, read_only=True),
    Param('initial_position', 'double', 0.0, 'trolley position at start-up [m] (x with axes 2)',
          read_only=True),
    Param('initial_position_y', 'double', 0.0, 'trolley y position at start-up [m], axes 2',
          read_only=True),
    Param('drive', 'string', 'ideal', 'trolley drive: ' + ', '.join(DRIVES), read_only=True),
    Param('trolley_mass', 'double', 0.0, 'trolley mass [kg], required with drive servo',
          0.0, math.inf, read_only=True),
    Param('drive_bandwidth', 'double', 0.0,
          'servo loop bandwidth on the total mass [rad/s], required with drive servo',
          0.0, math.inf, read_only=True),
    Param('drive_damping', 'double', 0.7, 'servo loop damping ratio [-], > 0', 0.0, math.inf,
          read_only=True),
    Param('drive_feedforward', 'bool', True, 'servo: feed the setpoint acceleration forward',
          read_only=True),
    Param('max_force', 'double', 0.0, 'servo drive force limit [N], 0: none', 0.0, math.inf,
          read_only=True),
    Param('input', 'string', 'setpoint', 'what the trolley follows: ' + ', '.join(INPUTS)
          + ' (joint_trajectory, sampled on the plant clock)', read_only=True),
)


def check_value(param: Param, value):
    """Return ``value`` converted to the parameter's type and checked against its range.

    Raises
    ------
    ConfigError
        A missing value, a value of another type (see :func:`convert_value`), or a
        double outside the parameter's range.

    """
    if value is None:
        raise ConfigError(param.name, 'is required (no default)')
    value = convert_value(param, value)
    if param.kind in ('double', 'int') and not _within(param, value):
        raise ConfigError(param.name, f'must be {rule(param)}, got {value!r}')
    return value


def _within(param: Param, value: float) -> bool:
    return ((param.low is None or value >= param.low)
            and (param.high is None or value <= param.high)
            and (param.above is None or value > param.above))


def rule(param: Param) -> str:
    """Return the range of a double as text: ``in [0, 0.9]``, ``> 0``, ``> 0 and <= 1``.

    An empty string for a parameter without one.
    """
    low, high, above = param.low, param.high, param.above
    if low is not None and high is not None:
        return f'in [{low:g}, {high:g}]'
    parts = [f'> {above:g}' if above is not None else '',
             f'>= {low:g}' if low is not None else '', f'<= {high:g}' if high is not None else '']
    return ' and '.join(p for p in parts if p)


def convert_value(param: Param, value):
    """Return ``value`` as the parameter's type, or raise :class:`ConfigError`.

    Integers are accepted for doubles (YAML writes 1 for 1.0); booleans are not numbers.
    Lists become tuples.
    """
    name, kind = param.name, param.kind
    if kind == 'double':
        return _number(name, value)
    if kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(name, f'expected an integer, got {value!r}')
        return value
    if param.one_for_all and not isinstance(value, (list, tuple)):
        return (_number(name, value),)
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
    if kind == 'string[]':
        if not all(isinstance(x, str) for x in value):
            raise ConfigError(name, f'expected a list of strings, got {value!r}')
        return tuple(value)
    raise AssertionError(kind)


def _number(name, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(name, f'expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(name, f'must be finite, got {value!r}')
    return value


_DEFAULTS = {p.name: check_value(p, p.default) for p in SHAPER_PARAMS
             if p.default is not REQUIRED}


def _ignored_options(values: dict) -> set:
    """Return the options set away from their defaults that ``values['method']`` ignores."""
    taken = REGISTRY[values['method']].options
    return {name for name in OPTIONS - taken if values[name] != _DEFAULTS[name]}


#: ROS's own parameters, which rclpy declares on every node (``ros2 param dump`` lists
#: them): the tools take them and ignore them.
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def is_ros_parameter(name: str) -> bool:
    """Return True for a parameter that ROS itself declares (or reads: QoS overrides)."""
    return name in ROS_PARAMETERS or name.startswith('qos_overrides.')


def check_names(params, names) -> None:
    """Raise :class:`ConfigError` for the first name unknown to the table ``params``.

    ROS's own parameters (:func:`is_ros_parameter`) are known to every table.
    """
    known = {p.name for p in params}
    unknown = sorted(n for n in set(names) - known if not is_ros_parameter(n))
    if unknown:
        raise unknown_parameter(params, unknown[0])


def unknown_parameter(params, name: str) -> ConfigError:
    """Return the error for ``name``, unknown to the table ``params``: it lists them."""
    return ConfigError(name, 'unknown parameter; expected one of '
                       + ', '.join(sorted(p.name for p in params)))


def _checked(params, values: dict) -> dict:
    check_names(params, values)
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
    velocity_timeout: float = 0.5
    initial_position: float = 0.0
    position_limits: tuple = field(default=())
    joint_name: str = 'trolley'
    trajectory_rate: float = 0.0

    @classmethod
    def from_values(cls, values: dict, start_within_limits: bool = True,
                    any_method: bool = False) -> ShaperConfig:
        """Validate a mapping of parameter names to values (types, ranges, consistency).

        ``start_within_limits`` checks ``initial_position`` against ``position_limits``:
        right at start-up; a running node checks where it stands instead. With
        ``any_method`` an option that the method does not take is not an error: for a
        configuration meant for every method, each through :meth:`for_method`.
        """
        v = _checked(SHAPER_PARAMS, values)
        if v['method'] not in METHODS:
            raise ConfigError('method', f"expected one of {', '.join(METHODS)}, "
                              f"got {v['method']!r}")
        ignored = [] if any_method else sorted(_ignored_options(v))
        if ignored:
            raise ConfigError(ignored[0], f"is not used by method {v['method']!r}, only by "
                              f"{', '.join(taking(ignored[0]))}: leave it at its default "
                              f'{_DEFAULTS[ignored[0]]!r} or choose one of those')
        cfg = cls(**v)
        try:
            modes = cfg.modes
        except ValueError as exc:
            name, _, reason = str(exc).partition(': ')
            raise ConfigError(name, reason) from None
        n = len(modes)
        if n + len(cfg.extra_frequencies) > MAX_DESIGN_MODES:
            raise ConfigError('natural_frequencies', f'{n} modes and '
                              f'{len(cfg.extra_frequencies)} extra frequencies: at most '
                              f'{MAX_DESIGN_MODES} in all')
        nyquist = math.pi * cfg.sample_rate
        for name in ('natural_frequencies', 'extra_frequencies'):
            high = [w for w in getattr(cfg, name) if w >= nyquist]
            if high:
                raise ConfigError(name, f'{high[0]!r} rad/s is at or above the Nyquist '
                                  f'frequency pi * sample_rate = {nyquist!r} rad/s: setpoints '
                                  'held for a sample period cannot cancel it; raise '
                                  'sample_rate or leave the mode out')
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
        if not cfg.joint_name:
            raise ConfigError('joint_name', 'must not be empty')
        return cfg

    @property
    def points_rate(self) -> float:
        """Return the rate of the joint_trajectory points [Hz] (``sample_rate`` for 0)."""
        return self.trajectory_rate if self.trajectory_rate > 0.0 else self.sample_rate

    def same_planner(self, other: ShaperConfig) -> bool:
        """Return True if ``other`` differs at most in what no design depends on."""
        return dataclasses.replace(other, joint_name=self.joint_name,
                                   trajectory_rate=self.trajectory_rate) == self

    def for_method(self, method: str) -> ShaperConfig:
        """Return this configuration for ``method``, the options it does not take reset.

        For running every method on one configuration (``design --compare``, the demo):
        each gets the options that apply to it.
        """
        values = dataclasses.asdict(self)
        values['method'] = method
        for name in _ignored_options(values):
            values[name] = _DEFAULTS[name]
        return ShaperConfig.from_values(values, start_within_limits=False)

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
class XYShaperConfig:
    """The validated parameters of the two-axis shaper (see :data:`XY_SHAPER_PARAMS`).

    One :class:`ShaperConfig` per axis, validated by the same checks as the one-axis
    shaper's: the shared options, the axis's own modes, limits, start and position
    limits, its joint name.
    """

    x: ShaperConfig
    y: ShaperConfig

    @classmethod
    def from_values(cls, values: dict, start_within_limits: bool = True,
                    any_method: bool = False) -> XYShaperConfig:
        """Validate a mapping of the two-axis parameter names to values.

        An axis's error names the two-axis parameter (``natural_frequencies_y``,
        ``max_velocity``, ...) and the axis.
        """
        v = _checked(XY_SHAPER_PARAMS, values)
        for name in ('max_acceleration', 'max_velocity'):
            if len(v[name]) not in (1, 2):
                raise ConfigError(name, f'expected [x, y] or one value for both, got '
                                  f'{list(v[name])}')
        for name, size, what in (('initial_position', (2,), '[x, y]'),
                                 ('position_limits', (0, 4), '[x_min, x_max, y_min, y_max]'),
                                 ('joint_names', (2,), '[x, y]')):
            if len(v[name]) not in size:
                raise ConfigError(name, f'expected {what}, got {list(v[name])}')
        names = v['joint_names']
        if not all(names) or names[0] == names[1]:
            raise ConfigError('joint_names', f'expected two different names, got {list(names)}')
        axes = []
        for i, axis in enumerate(AXES):
            own = {name: v[name] for name in _XY_SHARED}
            own.update(max_acceleration=v['max_acceleration'][-1 if i else 0],
                       max_velocity=v['max_velocity'][-1 if i else 0],
                       initial_position=v['initial_position'][i],
                       position_limits=v['position_limits'][2 * i:2 * i + 2],
                       joint_name=names[i])
            renamed, hint = {}, ''
            if axis == 'y' and v['natural_frequencies_y']:
                own['natural_frequencies'] = v['natural_frequencies_y']
                renamed['natural_frequencies'] = 'natural_frequencies_y'
            if axis == 'y' and v['damping_ratios_y']:
                own['damping_ratios'] = v['damping_ratios_y']
                renamed['damping_ratios'] = 'damping_ratios_y'
            elif axis == 'y' and v['natural_frequencies_y']:
                # The y modes take x's damping ratios: an error in them is y's to mend.
                renamed['damping_ratios'] = 'damping_ratios_y'
                hint = '; damping_ratios_y is [], so the y modes take damping_ratios'
            try:
                axes.append(ShaperConfig.from_values(own, start_within_limits, any_method))
            except ConfigError as exc:
                name = renamed.get(exc.name, exc.name)
                raise ConfigError(name, f'{exc.reason} (axis {axis}'
                                  f"{hint if name == 'damping_ratios_y' else ''})") from None
        return cls(*axes)

    @property
    def axes(self) -> tuple[ShaperConfig, ShaperConfig]:
        """Return the (x, y) configurations."""
        return self.x, self.y

    @property
    def joint_names(self) -> tuple[str, str]:
        """Return the (x, y) joint names."""
        return self.x.joint_name, self.y.joint_name

    def for_method(self, method: str) -> XYShaperConfig:
        """Return this configuration for ``method`` (see :meth:`ShaperConfig.for_method`)."""
        return XYShaperConfig(self.x.for_method(method), self.y.for_method(method))

    def values(self) -> dict:
        """Return the parameter values (:data:`XY_SHAPER_PARAMS`) of this configuration.

        The inverse of :meth:`from_values` (``from_values(cfg.values()) == cfg``), for
        starting a node with exactly this configuration; the y axis's modes are named
        (``natural_frequencies_y``, ``damping_ratios_y``) only where they differ from x's.
        """
        x, y = self.axes
        values = {name: getattr(x, name) for name in _XY_SHARED}
        for name in ('natural_frequencies', 'damping_ratios'):
            values[f'{name}_y'] = () if getattr(y, name) == getattr(x, name) else getattr(y, name)
        values.update(max_acceleration=(x.max_acceleration, y.max_acceleration),
                      max_velocity=(x.max_velocity, y.max_velocity),
                      initial_position=(x.initial_position, y.initial_position),
                      position_limits=x.position_limits + y.position_limits,
                      joint_names=self.joint_names)
        return values

@dataclass(frozen=True)
class PlantConfig:
    """The validated parameters of the plant (see :data:`PLANT_PARAMS` for units)."""

    masses: tuple
    lengths: tuple
    gravity: float = 9.81
    joint_damping: tuple = (0.0,)
    rate: float = 1000.0
    axes: int = 1
    initial_position: float = 0.0
    initial_position_y: float = 0.0
    drive: str = 'ideal'
    trolley_mass: float = 0.0
    drive_bandwidth: float = 0.0
    drive_damping: float = 0.7
    drive_feedforward: bool = True
    max_force: float = 0.0
    input: str = 'setpoint'

    @classmethod
    def from_values(cls, values: dict) -> PlantConfig:
        """Validate a mapping of parameter names to values."""
        # Imported here: the plant's compiled kernels cost the shaper's tools 0.4 s of import.
        from .plant.pendulum import Pendulum

        cfg = cls(**_checked(PLANT_PARAMS, values))
        try:  # the model's own checks: masses, lengths, one damping for all or one a joint
            Pendulum(cfg.masses, cfg.lengths, cfg.gravity, cfg.joint_damping)
        except ValueError as exc:
            name, _, reason = str(exc).partition(': ')
            raise ConfigError(name, reason) from None
        if cfg.drive not in DRIVES:
            raise ConfigError('drive', f"expected one of {', '.join(DRIVES)}, got {cfg.drive!r}")
        if cfg.drive == 'servo':
            for name in ('trolley_mass', 'drive_bandwidth'):
                if getattr(cfg, name) <= 0.0:
                    raise ConfigError(name, 'must be > 0 with drive servo')
        if cfg.drive_damping <= 0.0:
            raise ConfigError('drive_damping', 'must be > 0')
        if cfg.input not in INPUTS:
            raise ConfigError('input', f"expected one of {', '.join(INPUTS)}, got {cfg.input!r}")
        if cfg.axes == 1 and cfg.initial_position_y != 0.0:
            raise ConfigError('initial_position_y', f'{cfg.initial_position_y!r} m needs axes 2 '
                              '(an x-y trolley); with axes 1 leave it at 0.0')
        return cfg

    @property
    def initial_positions(self) -> tuple:
        """Return the trolley's start-up position on each axis [m]: (x,) or (x, y)."""
        return (self.initial_position, self.initial_position_y)[:self.axes]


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

    The values are the ones rcl gives the node ``node_name``, renamed and moved by
    ``-r __node:=NAME`` and ``-r __ns:=/NAMESPACE`` as rcl does:

    * every file and every ``-p`` adds to one ordered list of sections, in command-line
      order: a file's section that was seen before keeps its place (its values updated),
      a new one goes last; ``-p name:=value`` belongs to the section ``/**``;
    * the sections whose key matches the node's fully qualified name apply in that
      order, a later one overriding an earlier one (see :func:`node_matches`).

    So ``-p`` overrides a file unless the file has a section ``/**`` ahead of the node's
    own section, and a file given after ``-p`` overrides it: both as rcl does.

    Params files of which none has a section for the node are an error (rcl would
    start the node without their values).

    Returns
    -------
    (dict, list)
        The parameter values, and the arguments outside ``--ros-args``.

    Raises
    ------
    ConfigError
        For an unreadable file, files without a section for the node, or a malformed
        override.

    """
    tokens = list(_ros_tokens(argv))
    fqn = node_fqn(node_name, [a for kind, args in tokens if kind == 'ros' for a in args])
    sections, file_keys = {}, set()
    for kind, args in tokens:
        if kind == 'file':
            for key, params in read_params_file(args[0]).items():
                file_keys.add(key)
                sections.setdefault(key, {}).update(params)
        elif kind == 'param':
            name, _, text = args[0].partition(':=')
            try:
                value = parse_value(text)
            except yaml.YAMLError as exc:
                where = ' '.join(str(exc).split())
                raise ConfigError(name, f'cannot parse value {text!r}: {where}') from None
            if value is None:
                raise ConfigError(name, 'no value after :=')
            sections.setdefault('/**', {})[name] = value
    files = [args[0] for kind, args in tokens if kind == 'file']
    if files and not any(node_matches(key, fqn) for key in file_keys):
        raise ConfigError('--params-file', f"no section for {fqn} in {', '.join(files)} "
                          f"(its sections: {', '.join(sorted(file_keys))})")
    return _values_for(sections, fqn), arguments_outside_ros(argv)


def node_fqn(node_name: str, ros_args=()) -> str:
    """Return the node's fully qualified name after the remaps in ``ros_args``.

    ``-r __ns:=/NAMESPACE`` and ``-r __node:=NAME`` (also ``__name``), each optionally
    prefixed ``node_name:`` to apply to this node only, as rcl applies them.

    Raises
    ------
    ConfigError
        For a namespace that is not absolute (rcl refuses it too).

    """
    namespace, name = '', node_name
    for option, rule in pairwise(ros_args):
        if option not in ('-r', '--remap') or ':=' not in rule:
            continue
        match, _, value = rule.partition(':=')
        target, _, what = match.rpartition(':')
        if target not in ('', node_name):
            continue
        if what == '__ns':
            if not value.startswith('/'):
                raise ConfigError('-r', f'__ns must be an absolute namespace, got {value!r}')
            namespace = value.rstrip('/')
        elif what in ('__node', '__name'):
            name = value
    return f'{namespace}/{name}'


def node_matches(key: str, fqn: str) -> bool:
    """Return True if the params-file section ``key`` applies to the node named ``fqn``.

    rcl's rules: a key without a leading slash is absolute all the same; a token ``*``
    stands for exactly one name, ``**`` for any number of them (none included), so
    ``/**/shaper`` is the node ``shaper`` in any namespace and ``/**`` every node.
    """
    pattern = ''.join('(?:/[^/]+)*' if token == '**' else '/[^/]+' if token == '*'
                      else '/' + re.escape(token) for token in key.strip('/').split('/'))
    return re.fullmatch(pattern, fqn) is not None


def _values_for(sections: dict, fqn: str) -> dict:
    values = {}
    for key, params in sections.items():
        if node_matches(key, fqn):
            values.update(params)
    return values


def arguments_outside_ros(argv) -> list:
    """Return the arguments of argv outside ``--ros-args ... [--]`` (the program's own)."""
    return [a for kind, args in _ros_tokens(argv) if kind == 'plain' for a in args]


def ros_args_without_parameters(argv) -> list:
    """Return the ROS arguments of argv (remaps, log level, ...) without the parameters."""
    return [a for kind, args in _ros_tokens(argv) if kind == 'ros' for a in args]


_RCL_TRUE = frozenset('Y y yes Yes YES true True TRUE on On ON'.split())
_RCL_FALSE = frozenset('N n no No NO false False FALSE off Off OFF'.split())
_RCL_SPECIAL = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan,
                **{f'{sign}{inf}': (-math.inf if sign == '-' else math.inf)
                   for sign in ('', '+', '-') for inf in ('.inf', '.Inf', '.INF')}}
# C's strtol with base 0 (0x hexadecimal, a leading 0 octal) and strtod (decimal or
# hexadecimal mantissa, inf, infinity, nan(...)), whole string: what rcl tries, in order.
_C_INTEGER = re.compile(r'([+-]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_C_DECIMAL = re.compile(r'[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?')
_C_HEXADECIMAL = re.compile(r'[+-]?0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)'
                            r'([pP][+-]?\d+)?')
_C_INF_NAN = re.compile(r'([+-]?)(inf|infinity|nan(\([0-9A-Za-z_]*\))?)', re.IGNORECASE)
_INT64 = 2 ** 63


def rcl_scalar(text: str):
    """Return an unquoted YAML scalar as rcl types a parameter value.

    rcl does not use YAML's types: ``Y``, ``yes``, ``on``, ``true`` (each also
    capitalised or upper case) are true, their ``N``/``no``/``off``/``false`` false; then
    an int64 if C's ``strtol`` (base 0: ``0x1F`` hexadecimal, ``017`` octal) reads the
    whole text; then a double if ``.nan``, ``.inf`` (signed) or C's ``strtod`` reads it
    whole and in range (``1e-6``, ``5.``, ``0x1p-3``, ``inf``; an overflow or a
    subnormal result, such as ``1e400`` or ``1e-310``, sets ERANGE: not a number); else
    the text is a string (``1_000``, ``null`` and ``~`` included).
    """
    if text in _RCL_TRUE or text in _RCL_FALSE:
        return text in _RCL_TRUE
    match = _C_INTEGER.fullmatch(text)
    if match:
        digits = match.group(2)
        base = 16 if digits[:2] in ('0x', '0X') else 8 if digits[0] == '0' else 10
        value = int(digits, base) * (-1 if match.group(1) == '-' else 1)
        if -_INT64 <= value < _INT64:
            return value
    if text in _RCL_SPECIAL:
        return _RCL_SPECIAL[text]
    special = _C_INF_NAN.fullmatch(text)
    if special:
        value = math.nan if special.group(2)[:3].lower() == 'nan' else math.inf
        return -value if special.group(1) == '-' else value
    decimal, hexadecimal = _C_DECIMAL.fullmatch(text), _C_HEXADECIMAL.fullmatch(text)
    if decimal or hexadecimal:
        value = float(text) if decimal else float.fromhex(text)
        mantissa = (decimal or hexadecimal).group(1)
        # strtod's ERANGE: overflow to infinity, or underflow to a subnormal or to zero.
        underflow = abs(value) < 2.2250738585072014e-308 and \
            any(c not in '0.' for c in mantissa)
        if math.isfinite(value) and not underflow:
            return value
    return text


class _RclLoader(yaml.SafeLoader):
    """A YAML loader that types scalars as rcl does (:func:`rcl_scalar`).

    None of YAML 1.1's own typing (``1:30`` is not 90, ``1_000`` not 1000, ``null`` not
    None); quoted scalars are strings; a list must hold values of one type, as rcl
    requires.
    """


_RclLoader.yaml_implicit_resolvers = {}  # every untagged scalar reaches _rcl_scalar


def _rcl_scalar(loader, node):
    if node.style in ("'", '"'):
        return node.value
    return None if node.value == '' else rcl_scalar(node.value)


def _rcl_sequence(loader, node):
    values = loader.construct_sequence(node, deep=True)
    kinds = {bool if isinstance(v, bool) else int if isinstance(v, int) else type(v)
             for v in values}
    if len(kinds) > 1 or kinds & {list, dict, type(None)}:
        raise yaml.constructor.ConstructorError(
            None, None, f'a list must hold values of one type (rcl), got {values!r}',
            node.start_mark)
    return values


_RclLoader.add_constructor('tag:yaml.org,2002:str', _rcl_scalar)
_RclLoader.add_constructor('tag:yaml.org,2002:seq', _rcl_sequence)


def parse_value(text: str):
    """Return the value of ``-p name:=text`` as rcl reads it (see :func:`rcl_scalar`).

    Raises
    ------
    yaml.YAMLError
        For text that is not YAML, or a list of mixed types.

    """
    return yaml.load(text, Loader=_RclLoader)


def read_params_file(path: str) -> dict:
    """Return ``{section key: {name: value}}`` of a ROS 2 params file, in file order.

    A section is the path of mapping keys down to a ``ros__parameters`` key, joined
    with ``/`` (``crane1: {shaper: {ros__parameters: ...}}`` is ``crane1/shaper``);
    nested mappings under ``ros__parameters`` give dotted names (``a: {b: 1}`` is
    ``a.b``), as rcl reads them.

    Raises
    ------
    ConfigError
        An unreadable file, invalid YAML, a section without ``ros__parameters``, or a
        key with a wildcard inside a name (rcl refuses the file).

    """
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.load(f, Loader=_RclLoader) or {}
    except OSError as exc:
        raise ConfigError('--params-file', f'cannot read {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        where = ' '.join(str(exc).split())  # one line: the CLIs print one error line
        raise ConfigError('--params-file', f'{path} is not valid YAML: {where}') from None
    if not isinstance(data, dict):
        raise ConfigError('--params-file', f'{path}: expected a mapping of node names')
    sections = {}
    for key, section in data.items():
        _add_sections(sections, path, str(key), section)
    return sections


def _add_sections(sections: dict, path: str, key: str, section) -> None:
    """Add the section ``key`` and those nested in it, depth first: the file's order."""
    if any('*' in token and token not in ('*', '**') for token in key.split('/')):
        raise ConfigError('--params-file', f'{path}: invalid node name {key!r} '
                          '(* and ** stand for whole names)')
    if not isinstance(section, dict) or not section:
        raise ConfigError('--params-file', f'{path}: section {key!r} has no ros__parameters')
    for sub, value in section.items():
        if sub == 'ros__parameters':
            params = _flatten(value or {})
            empty = [name for name, v in params.items() if v is None]
            if empty:
                raise ConfigError(empty[0], f'no value in {path}')
            sections.setdefault(key, {}).update(params)
        else:
            _add_sections(sections, path, f'{key}/{sub}', value)


def _flatten(params: dict, prefix: str = '') -> dict:
    out = {}
    for name, value in params.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{name}.'))
        else:
            out[prefix + str(name)] = value
    return out


def load_params_file(path: str, node_name: str) -> dict:
    """Return the ``ros__parameters`` of a params file that apply to a node.

    ``node_name`` is the node's fully qualified name (``/crane1/shaper``), or a bare
    name for the node in the root namespace (``shaper``).
    """
    fqn = node_name if node_name.startswith('/') else '/' + node_name
    return _values_for(read_params_file(path), fqn)
