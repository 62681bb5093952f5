"""Params files as rcl reads them: section keys, their order, namespaces, dumps.

The offline tools read params files with :mod:`shaped_cmd_ros.config`, the nodes through
rcl: the tests here hold the first against the second (rclpy in this process) rather
than against hand-written expectations, so that what ``design`` computes is what
``shaper_node`` runs with.
"""

import json
import math
import os
import subprocess

import installed
import numpy as np
import pytest
import rclpy
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from shaped_cmd_ros.cli import design
from shaped_cmd_ros.config import (
    PLANT_PARAMS,
    SHAPER_PARAMS,
    XY_SHAPER_PARAMS,
    PlantConfig,
    ShaperConfig,
    load_params_file,
    node_matches,
    parse_ros_args,
)
from shaped_cmd_ros.nodes.params import read_config, to_python
from shaped_cmd_ros.nodes.plant import PlantNode
from shaped_cmd_ros.nodes.shaper import ShaperNode

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
KEYS = ['shaper', '/shaper', 'crane1/shaper', '/crane1/shaper', '/*/shaper', '/**',
        '/*', '/crane1/*', '/**/shaper', '/a/**', '/a/**/shaper', '/*/*', '/**/b/shaper',
        '/**/plant']
NAMESPACES = ['/', '/crane1', '/a/b', '/a']
DYNAMIC = ParameterDescriptor(dynamic_typing=True)  # whatever type the file gives


def section(key, **values):
    """Return the YAML text of one params-file section."""
    return f'"{key}":\n  ros__parameters:\n' + ''.join(
        f'    {name}: {value}\n' for name, value in values.items())


def rclpy_value(args, name='k', node_name='shaper', namespace='/'):
    """Return the value rclpy gives parameter ``name`` of a node under ``args`` (or None)."""
    context = rclpy.Context()
    rclpy.init(context=context, args=['test', '--ros-args', *args])
    try:
        node = Node(node_name, namespace=namespace, context=context)
        try:
            return node.declare_parameter(name, None, DYNAMIC).value
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.parametrize('key', KEYS)
def test_section_keys_apply_to_the_nodes_rclpy_applies_them_to(tmp_path, key):
    path = tmp_path / 'p.yaml'
    path.write_text(section(key, k=1))
    for namespace in NAMESPACES:
        fqn = namespace.rstrip('/') + '/shaper'
        ours = load_params_file(str(path), fqn).get('k')
        assert ours == rclpy_value(['--params-file', str(path)], namespace=namespace), fqn
        assert node_matches(key, fqn) == (ours == 1)


# One command line: files of two sections each ('/**' and the node's own, in either
# order, with their values) and -p overrides, in any order.
ARGUMENT = st.one_of(
    st.tuples(st.just('file'), st.permutations(['/**', '/**/shaper', 'shaper']),
              st.integers(0, 99)),
    st.tuples(st.just('param'), st.integers(100, 199)))


@settings(max_examples=30, deadline=None)
@given(st.lists(ARGUMENT, min_size=1, max_size=4))
def test_files_and_overrides_combine_in_rcl_order(tmp_path_factory, arguments):
    folder = tmp_path_factory.mktemp('order')
    args = []
    for i, (kind, *what) in enumerate(arguments):
        if kind == 'param':
            args += ['-p', f'k:={what[0]}']
            continue
        keys, value = what
        path = folder / f'f{i}.yaml'
        # Two of the three keys, each its own value, so every section's place shows.
        path.write_text(''.join(section(key, k=value + j) for j, key in enumerate(keys[:2])))
        args += ['--params-file', str(path)]
    ours = parse_ros_args(['--ros-args', *args], 'shaper')[0]['k']
    assert ours == rclpy_value(args), args


def test_nested_namespaces_and_parameter_groups_read_as_rcl_reads_them(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('crane1:\n  shaper:\n    ros__parameters:\n      k: 3\n'
                    '      group:\n        inner: 2.5\n')
    args = ['--params-file', str(path)]
    assert load_params_file(str(path), '/crane1/shaper') == {'k': 3, 'group.inner': 2.5}
    assert rclpy_value(args, namespace='/crane1') == 3
    assert rclpy_value(args, 'group.inner', namespace='/crane1') == 2.5
    assert load_params_file(str(path), '/shaper') == {}


def test_remaps_of_namespace_and_name_select_the_sections(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(section('/**/shaper', k=1) + section('/crane2/shaper', k=2)
                    + section('/**/other', k=3))
    for remaps, namespace, name in [
            (['-r', '__ns:=/crane2'], '/crane2', 'shaper'),
            (['-r', 'shaper:__ns:=/crane2'], '/crane2', 'shaper'),
            (['-r', 'plant:__ns:=/crane2'], '/', 'shaper'),
            (['-r', '__node:=other'], '/', 'other')]:
        args = ['--params-file', str(path), *remaps]
        expected = rclpy_value(args)
        assert parse_ros_args(['--ros-args', *args], 'shaper')[0]['k'] == expected
        # ... and the remapped node is where the test expects it.
        assert expected == rclpy_value(['--params-file', str(path)], node_name=name,
                                       namespace=namespace)


class TwoCranes(Node):
    """Records the joint states of both cranes and sends goals to one of them."""

    def __init__(self, context):
        super().__init__('two_cranes', context=context)
        self.states = {ns: [] for ns in ('crane1', 'crane2')}
        for ns, states in self.states.items():
            self.create_subscription(JointState, f'/{ns}/joint_states',
                                     lambda m, s=states: s.append(m.position[0]), 100)
        self.goal = self.create_publisher(Float64, '/crane1/goal', 10)


@pytest.fixture
def crane_args(tmp_path):
    """Return the ROS arguments: the shipped file, then one that slows crane2's shaper."""
    extra = tmp_path / 'crane2.yaml'
    extra.write_text(section('/crane2/shaper', max_velocity=0.2))
    return ['--ros-args', '--params-file', QUINTUPLE, '--params-file', str(extra)]


@pytest.fixture
def crane_context(crane_args):
    """Return a context initialised with ``crane_args``: the files reach nodes via rcl."""
    context = rclpy.Context()
    rclpy.init(context=context, args=['test', *crane_args])
    yield context
    context.try_shutdown()


def test_two_shaper_plant_pairs_in_two_namespaces_at_once(
        crane_context, spin_in_background, wait_until):
    shapers = {ns: ShaperNode(context=crane_context, namespace=ns) for ns in ('crane1', 'crane2')}
    plants = {ns: PlantNode(context=crane_context, namespace=ns) for ns in ('crane1', 'crane2')}
    probe = TwoCranes(crane_context)
    for node in shapers.values():
        spin_in_background(node.stream_node)
    spin_in_background(*shapers.values(), *plants.values(), probe)
    assert shapers['crane1'].config.max_velocity == 0.3
    assert shapers['crane2'].config.max_velocity == 0.2
    assert plants['crane1'].pendulum.n == plants['crane2'].pendulum.n == 5
    wait_until(lambda: all(len(s) > 10 for s in probe.states.values())
               and probe.goal.get_subscription_count() > 0, 20.0, 'both plants')
    probe.goal.publish(Float64(data=0.1))
    wait_until(lambda: probe.states['crane1'][-1] > 0.01, 20.0, 'crane1 moving')
    assert np.all(np.array(probe.states['crane2']) == 0.0)  # the other crane stays


def test_design_reads_the_section_of_its_namespace(capsys, crane_args):
    speeds = {}
    for ns in ('crane1', 'crane2'):
        assert design.main(['--json', *crane_args, '-r', f'__ns:=/{ns}']) == 0
        speeds[ns] = json.loads(capsys.readouterr().out)['cruise_velocity']
    assert speeds == pytest.approx({'crane1': 0.3, 'crane2': 0.2}, rel=1e-12)


# -- ros2 param dump, and back ------------------------------------------------------------

def call(node, srv_type, name, request, wait_until):
    """Call a service from ``node`` (spinning elsewhere) and return the response."""
    client = node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=10.0), name
    future = client.call_async(request)
    wait_until(future.done, 10.0, name)
    node.destroy_client(client)
    return future.result()


def param_dump(node, fqn, wait_until):
    """Return ``ros2 param dump fqn`` as ros2param writes it, over the node's services.

    ros2param lists the names (list_parameters), gets each value (get_parameters), nests
    dotted names, and writes ``{fqn: {ros__parameters: ...}}`` with ``yaml.dump``.
    """
    names = sorted(call(node, ListParameters, f'{fqn}/list_parameters',
                        ListParameters.Request(), wait_until).result.names)
    values = call(node, GetParameters, f'{fqn}/get_parameters',
                  GetParameters.Request(names=names), wait_until).values
    params = {}
    for name, value in zip(names, values, strict=True):
        *groups, last = name.split('.')
        target = params
        for group in groups:
            target = target.setdefault(group, {})
        target[last] = to_python(parameter_value_to_python(value))  # ros2param: list()
    return yaml.dump({fqn: {'ros__parameters': params}}, default_flow_style=False)


def overrides(values):
    """Return rclpy parameter overrides for ``{name: value}``."""
    return [Parameter(k, value=v) for k, v in values.items()]


def test_a_dump_loads_back_into_both_nodes_and_design(
        ros_context, spin_in_background, wait_until, tmp_path, capsys):
    shaper_values = load_params_file(QUINTUPLE, 'shaper')
    plant_values = load_params_file(QUINTUPLE, 'plant')
    # Empty lists among the values (rcl reads [] without a type), integers for doubles.
    shaper = ShaperNode(context=ros_context, parameter_overrides=overrides(
        dict(shaper_values, max_acceleration=1, position_limits=[], derivative_modes=[])))
    plant = PlantNode(context=ros_context, parameter_overrides=overrides(plant_values))
    probe = Node('dumper', context=ros_context)
    spin_in_background(shaper.stream_node)
    spin_in_background(shaper, plant, probe)
    for node, table, config_class in ((shaper, SHAPER_PARAMS, ShaperConfig),
                                      (plant, PLANT_PARAMS, PlantConfig)):
        text = param_dump(probe, node.get_fully_qualified_name(), wait_until)
        dumped = yaml.safe_load(text)[node.get_fully_qualified_name()]['ros__parameters']
        assert {'use_sim_time', 'start_type_description_service'} <= set(dumped)
        path = tmp_path / f'{node.get_name()}.yaml'
        path.write_text(text)
        # A node started from the dump through rcl, as --params-file gives it.
        context = rclpy.Context()
        rclpy.init(context=context, args=['test', '--ros-args', '--params-file', str(path)])
        try:
            again = type(node)(context=context)
            try:
                assert read_config(again, table, config_class) == \
                    read_config(node, table, config_class)
                # The same types, the table's; ROS's own too (the QoS overrides, nested
                # in the dump, are dotted names again).
                names = load_params_file(str(path), node.get_fully_qualified_name())
                assert {n for n in names if n.startswith('qos_overrides.')}
                for name in names:
                    assert again.get_parameter(name).type_ == node.get_parameter(name).type_
                    assert again.get_parameter(name).value == node.get_parameter(name).value
            finally:
                again.destroy_node()
        finally:
            context.try_shutdown()
    assert shaper.get_parameter('max_acceleration').value == 1.0
    assert shaper.get_parameter('position_limits').type_ == Parameter.Type.DOUBLE_ARRAY
    assert 'max_acceleration: 1.0' in (tmp_path / 'shaper.yaml').read_text()
    # design from the dump: the same command.
    assert design.main(['--json', '--ros-args', '--params-file',
                        str(tmp_path / 'shaper.yaml')]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['command_length'] == shaper.planner.command_length


# -- the executables: --help, and a file without the node's section ---------------------

@pytest.mark.ros
@pytest.mark.parametrize('exe, table, topics', [
    ('shaper_node', SHAPER_PARAMS, ('goal', 'setpoint', 'status')),
    ('shaper_xy_node', XY_SHAPER_PARAMS, ('goal_xy', 'setpoint', 'joint_trajectory', 'status')),
    ('plant_node', PLANT_PARAMS, ('setpoint', 'joint_states'))])
def test_help_lists_parameters_and_topics(exe, table, topics):
    proc = subprocess.run([installed.executable(exe), '--help'], env=installed.env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stderr == '', proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith(f'usage: {exe} ')
    for param in table:  # name, type, default (or required) and the units of the table
        line = next(line for line in lines if line.split()[:1] == [param.name])
        row = line.split()
        assert row[1] == param.kind and param.description.split()[0] in row
        default = ('required' if param.default is None else
                   str(param.default).lower().replace("'", ''))  # a list has spaces
        assert line.split(f'  {param.kind}  ', 1)[1].lstrip().startswith(default + '  ')
    for topic in topics:
        assert any(line.split()[:1] == [topic] for line in lines), topic


@pytest.mark.ros
@pytest.mark.parametrize('exe', ['shaper_node', 'shaper_xy_node', 'plant_node'])
def test_a_malformed_override_is_one_error_line(exe):
    proc = subprocess.run([installed.executable(exe), '--ros-args', '-p', 'rate'],
                          env=installed.env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == f"{exe}: error: parameter '-p': expected name:=value\n"


@pytest.mark.ros
@pytest.mark.parametrize('exe, config, fqn', [
    ('plant_node', 'sloshing_container.yaml', '/plant'),  # shaper only
    ('shaper_xy_node', 'quintuple_pendulum.yaml', '/shaper_xy'),  # one-axis sections only
    ('shaper_node', 'quintuple_pendulum.yaml', '/crane1/other')])
def test_a_params_file_without_the_nodes_section_is_one_error_line(exe, config, fqn):
    extra = ['-r', '__ns:=/crane1', '-r', '__node:=other'] if fqn.startswith('/crane1') else []
    proc = subprocess.run(
        [installed.executable(exe), '--ros-args', '--params-file',
         os.path.join(installed.CONFIG, config), *extra],
        env=installed.env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count('\n') == 1, proc.stderr
    assert f'no section for {fqn} in ' in proc.stderr and '(its sections: /**/' in proc.stderr


# -- values: rcl's types, not YAML's ----------------------------------------------------

SCALARS = ['1e-6', '-2.5E+3', '5.', '.5', '08', '010', '0x1F', '-0x10', '+12', '0x1p-3',
           '1e400', '1e-310', '4.9e-324', '0e999', '9223372036854775807',
           '9223372036854775808', 'inf', '-Infinity', 'nan(12)', '.nan', '-.Inf', '+.INF',
           'y', 'N', 'yes', 'Off', 'TRUE', 'null', '~', '1_000', '1:30', '0o17', '0x',
           '"1.5"', "'2'", 'fast', '[1, 2]', '[1.5, 2.5]', '[]', '[true, false]', '[a, b]']


def rcl_values(texts, as_file, tmp_path):
    """Return what rclpy gives parameters p0, p1, ... set to ``texts`` (-p or a file)."""
    if as_file:
        path = tmp_path / 'values.yaml'
        path.write_text(section('/**', **{f'p{i}': t for i, t in enumerate(texts)}))
        args = ['--params-file', str(path)]
    else:
        args = [a for i, t in enumerate(texts) for a in ('-p', f'p{i}:={t}')]
    context = rclpy.Context()
    rclpy.init(context=context, args=['test', '--ros-args', *args])
    try:
        node = Node('values', context=context)
        values = [node.declare_parameter(f'p{i}', None, DYNAMIC).value
                  for i in range(len(texts))]
        node.destroy_node()
        return [[] if v is None else v for v in values]  # rcl: [] has no type, so unset
    finally:
        context.try_shutdown()


def same_value(a, b):
    """Return True for the same type and value (nan equal to nan)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(map(same_value, a, b))
    if type(a) is not type(b):
        return False
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize('as_file', [False, True], ids=['-p', 'file'])
def test_values_are_typed_as_rcl_types_them(tmp_path, as_file):
    if as_file:
        path = tmp_path / 'ours.yaml'
        path.write_text(section('/**', **{f'p{i}': t for i, t in enumerate(SCALARS)}))
        ours = load_params_file(str(path), 'values')
        ours = [ours[f'p{i}'] for i in range(len(SCALARS))]
    else:
        values = parse_ros_args(['--ros-args'] + [a for i, t in enumerate(SCALARS)
                                                  for a in ('-p', f'p{i}:={t}')], 'x')[0]
        ours = [values[f'p{i}'] for i in range(len(SCALARS))]
    for text, mine, theirs in zip(SCALARS, ours, rcl_values(SCALARS, as_file, tmp_path),
                                  strict=True):
        assert same_value(mine, theirs), (text, mine, theirs)


def plain_scalar(text):
    """Return True if YAML reads ``text`` as one plain scalar, the text itself."""
    try:
        node = yaml.compose(text)
    except yaml.YAMLError:
        return False
    return isinstance(node, yaml.ScalarNode) and node.style is None and node.value == text


NUMBERISH = st.text(alphabet='0123456789.+-eExXpPinfatyINFAY_', min_size=1, max_size=9)


@settings(max_examples=25, deadline=None)
@given(st.lists(NUMBERISH.filter(plain_scalar) | st.floats().map(repr)
                | st.integers(-2 ** 64, 2 ** 64).map(str), min_size=1, max_size=20))
def test_any_number_is_read_as_rcl_reads_it(tmp_path_factory, texts):
    values = parse_ros_args(['--ros-args'] + [a for i, t in enumerate(texts)
                                              for a in ('-p', f'p{i}:={t}')], 'x')[0]
    theirs = rcl_values(texts, False, tmp_path_factory.mktemp('numbers'))
    for i, text in enumerate(texts):
        assert same_value(values[f'p{i}'], theirs[i]), (text, values[f'p{i}'], theirs[i])
