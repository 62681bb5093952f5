"""Parameter validation and ``--ros-args`` parsing shared by the nodes and the tools."""

import dataclasses
import math
import os

import pytest

from shaped_cmd_ros.config import (
    PLANT_PARAMS,
    SHAPER_PARAMS,
    ConfigError,
    PlantConfig,
    ShaperConfig,
    XYShaperConfig,
    load_params_file,
    parse_ros_args,
    ros_args_without_parameters,
)
from shaped_cmd_ros.planners import METHODS

BASE = {'natural_frequencies': [4.71, 10.3], 'max_acceleration': 0.9, 'max_velocity': 0.3}


def test_defaults_follow_the_interface():
    cfg = ShaperConfig.from_values(BASE)
    assert (cfg.sample_rate, cfg.method, cfg.damping_ratios, cfg.max_jerk) == \
        (500.0, 'pic', (0.0,), 0.0)
    assert (cfg.command_length, cfg.minimum_time, cfg.derivative_modes) == (0.0, False, ())
    assert (cfg.frequency_tolerance, cfg.residual_tolerance) == (0.0, 0.05)
    assert cfg.max_command_length == 60.0 and cfg.damping_tolerance == 0.0
    assert (cfg.initial_position, cfg.position_limits) == (0.0, ())
    assert (cfg.joint_name, cfg.trajectory_rate, cfg.points_rate) == ('trolley', 0.0, 500.0)
    assert cfg.velocity_timeout == 0.5  # every method takes it
    assert all(ShaperConfig.from_values(
        {**BASE, 'method': m, 'velocity_timeout': 0.0}).velocity_timeout == 0.0
        for m in METHODS)
    assert [p.name for p in SHAPER_PARAMS][:3] == ['sample_rate', 'method', 'natural_frequencies']
    assert {p.name for p in PLANT_PARAMS} == {
        'masses', 'lengths', 'gravity', 'joint_damping', 'rate', 'axes', 'initial_position',
        'initial_position_y', 'drive', 'trolley_mass', 'drive_bandwidth', 'drive_damping',
        'drive_feedforward', 'max_force', 'input'}
    plant = PlantConfig.from_values({'masses': [1.0], 'lengths': [1.0]})
    assert (plant.drive, plant.trolley_mass, plant.drive_bandwidth) == ('ideal', 0.0, 0.0)
    assert (plant.drive_damping, plant.drive_feedforward, plant.max_force) == (0.7, True, 0.0)
    assert plant.input == 'setpoint'
    assert (plant.axes, plant.initial_position_y, plant.initial_positions) == (1, 0.0, (0.0,))


def test_integers_are_accepted_for_doubles():
    cfg = ShaperConfig.from_values({**BASE, 'max_velocity': 1, 'natural_frequencies': [3, 7]})
    assert cfg.max_velocity == 1.0 and isinstance(cfg.max_velocity, float)


@pytest.mark.parametrize('change, name, words', [
    ({'max_velocity': -1.0}, 'max_velocity', 'must be > 0, got -1.0'),
    ({'max_velocity': 0}, 'max_velocity', 'must be > 0, got 0.0'),
    ({'residual_tolerance': 0.0}, 'residual_tolerance', 'must be > 0 and <= 1'),
    ({'frequency_tolerance': 0.9000000000000001}, 'frequency_tolerance',
     r'must be in \[0, 0.9\], got 0.9000000000000001'),  # repr: every digit
    ({'max_acceleration': 'fast'}, 'max_acceleration', 'expected a number'),
    ({'max_acceleration': True}, 'max_acceleration', 'expected a number'),
    ({'max_acceleration': math.nan}, 'max_acceleration', 'must be finite'),
    ({'natural_frequencies': None}, 'natural_frequencies', 'is required'),
    ({'natural_frequencies': []}, 'natural_frequencies', 'at least one mode'),
    ({'natural_frequencies': [1.0, math.inf]}, 'natural_frequencies', 'must be finite'),
    ({'natural_frequencies': 5.0}, 'natural_frequencies', 'expected a list'),
    ({'damping_ratios': [1.0]}, 'damping_ratios', '0 <= zeta < 1'),
    ({'damping_ratios': [0.1, 0.1, 0.1]}, 'damping_ratios', 'expected 1 or 2'),
    ({'method': 'magic'}, 'method', 'expected one of'),
    ({'derivative_modes': [3]}, 'derivative_modes', 'must be in 1..2'),
    ({'derivative_modes': [1.0]}, 'derivative_modes', 'list of integers'),
    ({'position_limits': [1.0]}, 'position_limits', r'\[min, max\]'),
    ({'position_limits': [1.0, 2.0]}, 'initial_position', 'outside position_limits'),
    ({'minimum_time': 'yes'}, 'minimum_time', 'true or false'),
    ({'minimum_time': True, 'command_length': 1.0}, 'minimum_time', 'command_length 0'),
    ({'sample_rate': 0.0}, 'sample_rate', 'must be in'),
    ({'frequency_tolerance': 0.1, 'command_length': 1.0}, 'frequency_tolerance',
     'command_length 0'),
    ({'frequency_tolerance': 0.1, 'method': 'zvd'}, 'frequency_tolerance', 'only by pic, wic'),
    ({'minimum_time': True, 'method': 'ruckig'}, 'minimum_time', 'only by pic, wic'),
    ({'max_jerk': 5.0}, 'max_jerk', "not used by method 'pic', only by ruckig"),
    ({'natural_frequencies': [1.0, 5000.0], 'sample_rate': 500.0}, 'natural_frequencies',
     r'Nyquist frequency pi \* sample_rate = 1570\.79'),
    ({'extra_frequencies': [1600.0]}, 'extra_frequencies', 'above the Nyquist'),
    ({'natural_frequencies': list(range(1, 32))}, 'natural_frequencies', 'at most 30'),
    ({'natural_frequencies': list(range(1, 30)), 'extra_frequencies': [40.0, 41.0]},
     'natural_frequencies', '2 extra frequencies: at most 30'),
    ({'command_length': 1.5, 'method': 'zv'}, 'command_length', 'only by pic, wic'),
    ({'derivative_modes': [1], 'method': 'torb'}, 'derivative_modes', 'default ()'),
    ({'max_velocityy': 1.0}, 'max_velocityy', 'unknown parameter'),
    ({'max_command_length': 0.0}, 'max_command_length', 'must be > 0'),
    ({'damping_tolerance': -0.1}, 'damping_tolerance', 'must be in'),
    ({'damping_tolerance': 0.1, 'command_length': 1.0}, 'damping_tolerance',
     'command_length 0'),
    ({'damping_tolerance': 0.1, 'method': 'zv'}, 'damping_tolerance', 'only by pic, wic'),
    ({'damping_tolerance': 0.1, 'minimum_time': True}, 'minimum_time', 'damping_tolerance'),
    ({'command_length': 61.0}, 'command_length', 'exceeds max_command_length 60 s'),
    ({'joint_name': ''}, 'joint_name', 'must not be empty'),
    ({'trajectory_rate': -1.0}, 'trajectory_rate', r'must be in \[0, 100000\]'),
    ({'joint_name': 3}, 'joint_name', 'expected a string'),
    ({'velocity_timeout': -0.1}, 'velocity_timeout', r'must be in \[0, inf\]'),
])
def test_bad_shaper_values_name_the_parameter(change, name, words):
    with pytest.raises(ConfigError, match=words) as info:
        ShaperConfig.from_values({**BASE, **change})
    assert info.value.name == name
    assert str(info.value).startswith(f"parameter '{name}': ")


@pytest.mark.parametrize('change, name', [
    ({'masses': []}, 'masses'), ({'lengths': [1.0]}, 'lengths'),
    ({'masses': [1.0, -1.0]}, 'masses'), ({'joint_damping': [0.1, 0.1, 0.1]}, 'joint_damping'),
    ({'joint_damping': [-0.1]}, 'joint_damping'), ({'rate': 0.0}, 'rate'),
    ({'gravity': 0.0}, 'gravity'), ({'drive': 'magic'}, 'drive'),
    ({'drive': 'servo', 'drive_bandwidth': 2.0}, 'trolley_mass'),
    ({'drive': 'servo', 'trolley_mass': 2.0}, 'drive_bandwidth'),
    ({'drive': 'servo', 'trolley_mass': 2.0, 'drive_bandwidth': 2.0, 'drive_damping': 0.0},
     'drive_damping'),
    ({'max_force': -1.0}, 'max_force'), ({'drive_feedforward': 1}, 'drive_feedforward'),
    ({'input': 'setpoints'}, 'input'), ({'input': 1.0}, 'input'),
    ({'axes': 3}, 'axes'), ({'axes': 0}, 'axes'), ({'axes': 2.0}, 'axes'),
    ({'initial_position_y': 0.5}, 'initial_position_y'),
])
def test_bad_plant_values(change, name):
    with pytest.raises(ConfigError) as info:
        PlantConfig.from_values({'masses': [1.0, 2.0], 'lengths': [1.0, 1.0], **change})
    assert info.value.name == name


def test_two_axes_and_their_errors():
    base = {'masses': [1.0], 'lengths': [1.0]}
    cfg = PlantConfig.from_values({**base, 'axes': 2, 'initial_position': 0.25,
                                   'initial_position_y': -0.5})
    assert (cfg.axes, cfg.initial_positions) == (2, (0.25, -0.5))
    with pytest.raises(ConfigError, match=r"^parameter 'axes': must be in \[1, 2\], got 3$"):
        PlantConfig.from_values({**base, 'axes': 3})
    with pytest.raises(ConfigError, match="^parameter 'initial_position_y': 0.5 m needs axes "
                       r'2 \(an x-y trolley\); with axes 1 leave it at 0.0$'):
        PlantConfig.from_values({**base, 'initial_position_y': 0.5})


def test_params_file_sections_and_overrides(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    max_velocity: 0.1\n    sample_rate: 100.0\n'
                    '/ns/shaper:\n  ros__parameters:\n    max_velocity: 0.2\n'
                    'plant:\n  ros__parameters:\n    masses: [1.0]\n')
    values, rest = parse_ros_args(['--goal', '2', '--ros-args', '--params-file', str(path),
                                   '-p', 'max_velocity:=0.25', '-p', 'method:=wic',
                                   '-p', 'natural_frequencies:=[1.0, 2.5]'], 'shaper')
    assert rest == ['--goal', '2']
    assert values == {'max_velocity': 0.25, 'sample_rate': 100.0, 'method': 'wic',
                      'natural_frequencies': [1.0, 2.5]}
    assert load_params_file(str(path), 'plant') == {'max_velocity': 0.1, 'sample_rate': 100.0,
                                                    'masses': [1.0]}


@pytest.mark.parametrize('text, words', [
    ('shaper: [1, 2', 'not valid YAML'),
    ('shaper:\n  max_velocity: 1.0\n', 'no ros__parameters'),
    ('- 1\n- 2\n', 'expected a mapping'),
])
def test_bad_params_files(tmp_path, text, words):
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=words):
        load_params_file(str(path), 'shaper')


def test_missing_file_and_bad_override():
    with pytest.raises(ConfigError, match='cannot read'):
        parse_ros_args(['--ros-args', '--params-file', '/nonexistent.yaml'], 'shaper')
    with pytest.raises(ConfigError, match='name:=value'):
        parse_ros_args(['--ros-args', '-p', 'max_velocity'], 'shaper')


def test_ros_arguments_without_parameters():
    argv = ['--goal', '1', '--ros-args', '--params-file', 'f.yaml', '-p', 'a:=1', '-r',
            'goal:=target', '--log-level', 'debug', '--', '--plot', 'x.png']
    assert ros_args_without_parameters(argv) == ['--ros-args', '-r', 'goal:=target',
                                                 '--log-level', 'debug', '--']


def test_a_running_node_may_leave_initial_position_outside_new_limits():
    values = {**BASE, 'position_limits': [1.0, 2.0]}
    with pytest.raises(ConfigError, match='initial_position'):
        ShaperConfig.from_values(values)
    assert ShaperConfig.from_values(values, start_within_limits=False).position_limits == \
        (1.0, 2.0)


# -- the two-axis shaper ------------------------------------------------------------------

XY = {'natural_frequencies': [4.71, 10.3], 'max_acceleration': [0.9], 'max_velocity': [0.3]}


def test_xy_one_value_serves_both_axes_and_y_takes_the_modes_of_x_by_default():
    cfg = XYShaperConfig.from_values(XY)
    # The axes differ in their joint names only.
    assert dataclasses.replace(cfg.y, joint_name='trolley_x') == cfg.x
    assert (cfg.x.max_acceleration, cfg.y.max_acceleration) == (0.9, 0.9)
    assert (cfg.x.max_velocity, cfg.y.max_velocity) == (0.3, 0.3)
    assert cfg.y.natural_frequencies == (4.71, 10.3) and cfg.y.damping_ratios == (0.0,)
    assert cfg.joint_names == ('trolley_x', 'trolley_y')
    assert (cfg.x.initial_position, cfg.y.initial_position) == (0.0, 0.0)
    assert cfg.x.position_limits == cfg.y.position_limits == ()
    # A single number is the one value for both, as the ROS parameter may be given.
    assert XYShaperConfig.from_values({**XY, 'max_velocity': 0.3}) == cfg


PER_AXIS = {**XY, 'max_acceleration': [0.9, 0.5], 'max_velocity': [0.3, 0.25],
            'natural_frequencies_y': [3.13], 'damping_ratios_y': [0.02],
            'initial_position': [0.1, -0.2], 'position_limits': [-1.0, 1.0, -0.5, 0.5],
            'joint_names': ['bridge', 'trolley']}


def test_xy_values_per_axis():
    cfg = XYShaperConfig.from_values(PER_AXIS)
    assert (cfg.x.max_acceleration, cfg.y.max_acceleration) == (0.9, 0.5)
    assert (cfg.x.max_velocity, cfg.y.max_velocity) == (0.3, 0.25)
    assert cfg.x.natural_frequencies == (4.71, 10.3) and cfg.x.damping_ratios == (0.0,)
    assert cfg.y.natural_frequencies == (3.13,) and cfg.y.damping_ratios == (0.02,)
    assert (cfg.x.initial_position, cfg.y.initial_position) == (0.1, -0.2)
    assert (cfg.x.position_limits, cfg.y.position_limits) == ((-1.0, 1.0), (-0.5, 0.5))
    assert cfg.joint_names == ('bridge', 'trolley') and cfg.axes == (cfg.x, cfg.y)


@pytest.mark.parametrize('values', [XY, PER_AXIS, {**PER_AXIS, 'method': 'zv'},
                                    {**XY, 'natural_frequencies_y': [4.71, 10.3]}])
def test_xy_values_give_back_the_configuration(values):
    cfg = XYShaperConfig.from_values(values)
    back = cfg.values()
    assert XYShaperConfig.from_values(back) == cfg
    # The y modes are named only where they differ from those of x.
    assert bool(back['natural_frequencies_y']) == (cfg.y.natural_frequencies
                                                   != cfg.x.natural_frequencies)


@pytest.mark.parametrize('change, name, words', [
    ({'max_velocity': [0.3, 0.2, 0.1]}, 'max_velocity', r'expected \[x, y\] or one value'),
    ({'max_acceleration': [0.9, -1.0]}, 'max_acceleration', 'must be > 0'),
    ({'max_velocity': [0.0, 0.3]}, 'max_velocity', 'must be > 0'),
    ({'natural_frequencies_y': [-1.0]}, 'natural_frequencies_y', r'\(axis y\)'),
    ({'damping_ratios_y': [1.5]}, 'damping_ratios_y', r'\(axis y\)'),
    ({'damping_ratios': [0.1, 0.1, 0.1]}, 'damping_ratios', r'\(axis x\)'),
    # The y modes take x's damping ratios when damping_ratios_y is []: y's to mend.
    ({'natural_frequencies': [1.0, 2.0], 'damping_ratios': [0.1, 0.2],
      'natural_frequencies_y': [3.0]}, 'damping_ratios_y',
     r'expected 1 value \(one per mode\), got 2 \(axis y; damping_ratios_y is \[\], so the y '
     r'modes take damping_ratios\)'),
    ({'position_limits': [-1.0, 1.0]}, 'position_limits',
     r'expected \[x_min, x_max, y_min, y_max\]'),
    ({'position_limits': [-1.0, 1.0, 0.5, -0.5]}, 'position_limits', r'min < max.*\(axis y\)'),
    ({'position_limits': [0.5, 1.0, -1.0, 1.0]}, 'initial_position', r'\(axis x\)'),
    ({'initial_position': [0.0]}, 'initial_position', r'expected \[x, y\]'),
    ({'joint_names': ['a']}, 'joint_names', r'expected \[x, y\]'),
    ({'joint_names': ['a', 'a']}, 'joint_names', 'two different names'),
    ({'joint_names': ['a', '']}, 'joint_names', 'two different names'),
    ({'velocity_timeout': 0.5}, 'velocity_timeout', 'unknown parameter'),
])
def test_bad_xy_values_name_the_parameter_and_the_axis(change, name, words):
    with pytest.raises(ConfigError, match=words) as info:
        XYShaperConfig.from_values({**XY, **change})
    assert info.value.name == name
    assert str(info.value).startswith(f"parameter '{name}': ")


def test_the_gantry_file_is_a_valid_two_axis_configuration():
    gantry = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                          'config', 'xy_gantry.yaml')
    cfg = XYShaperConfig.from_values(load_params_file(gantry, 'shaper_xy'))
    assert (cfg.x.max_velocity, cfg.y.max_velocity) == (0.3, 0.25)
    assert cfg.x.natural_frequencies == cfg.y.natural_frequencies
