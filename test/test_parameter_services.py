"""Parameter changes over the nodes' services, as ``ros2 param set/get/describe`` make them.

A refused change changes nothing (value, type, descriptor; no parameter event), is
answered, logged once and reported in ``last_rejection`` in one style, whoever refused
it; an integer for a double is taken as that double; a request that rclpy cannot read
does not stop the node. The values sent are what ros2param sends for a command-line
string (:func:`rclpy.parameter.get_parameter_value`, the same guess).
"""

import math

import numpy as np
import pytest
from rcl_interfaces.msg import Log, ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.node import Node
from rclpy.parameter import Parameter, get_parameter_value
from rclpy.qos import QoSProfile
from test_params_files import QUINTUPLE, call, overrides
from trajectory_msgs.msg import JointTrajectoryPoint

from shaped_cmd_ros.config import (
    PLANT_PARAMS,
    SHAPER_PARAMS,
    ConfigError,
    check_value,
    load_params_file,
)
from shaped_cmd_ros.nodes.params import ROS_TYPES, descriptor
from shaped_cmd_ros.nodes.plant import PlantNode
from shaped_cmd_ros.nodes.shaper import ShaperNode

KINDS = {p.name: p.kind for p in SHAPER_PARAMS}


class Client(Node):
    """Calls the parameter services of one node; records refusals, events, the stream."""

    def __init__(self, context, target, wait_until):
        super().__init__('param_client', context=context)
        self.target, self.wait_until = target, wait_until
        self.logs, self.events, self.setpoints = [], [], []
        deep = QoSProfile(depth=1000)
        self.create_subscription(Log, '/rosout', self._on_log, deep)
        self.create_subscription(ParameterEvent, '/parameter_events', self._on_event, deep)
        self.create_subscription(JointTrajectoryPoint, 'setpoint', self.setpoints.append, deep)

    def _on_log(self, msg):
        if msg.name == self.target.lstrip('/') and msg.msg.startswith('parameter change'):
            assert msg.level == Log.WARN
            self.logs.append(msg.msg)

    def _on_event(self, msg):
        if msg.node == self.target:
            self.events.append(msg)

    def set(self, name, text):
        """``ros2 param set target name text``: return the result."""
        return self.set_values([(name, get_parameter_value(text))])[0]

    def set_values(self, values, atomically=False):
        """Send ``[(name, ParameterValue)]`` in one SetParameters(Atomically) request."""
        srv, suffix = ((SetParametersAtomically, 'set_parameters_atomically') if atomically
                       else (SetParameters, 'set_parameters'))
        request = srv.Request(parameters=[ParameterMsg(name=n, value=v) for n, v in values])
        response = call(self, srv, f'{self.target}/{suffix}', request, self.wait_until)
        return [response.result] if atomically else list(response.results)

    def get(self, name):
        """``ros2 param get``: return (type, value) of the ParameterValue."""
        value = call(self, GetParameters, f'{self.target}/get_parameters',
                     GetParameters.Request(names=[name]), self.wait_until).values[0]
        return value.type, Parameter.from_parameter_msg(ParameterMsg(value=value)).value

    def describe(self, name):
        """``ros2 param describe``: return the descriptor."""
        return call(self, DescribeParameters, f'{self.target}/describe_parameters',
                    DescribeParameters.Request(names=[name]), self.wait_until).descriptors[0]


@pytest.fixture
def shaper(ros_context, spin_in_background, wait_until):
    """Return (node, client) for a spinning shaper on the quintuple config."""
    node = ShaperNode(context=ros_context, parameter_overrides=overrides(
        load_params_file(QUINTUPLE, 'shaper')))
    client = Client(ros_context, '/shaper', wait_until)
    spin_in_background(node.stream_node)
    spin_in_background(node)
    spin_in_background(client)
    wait_until(lambda: len(client.setpoints) > 10, 20.0, 'the stream')
    return node, client


def same(a, b):
    return list(a) == list(b) if isinstance(a, (list, tuple)) or hasattr(a, 'tolist') \
        else a == b


@pytest.mark.parametrize('name, text, words', [
    ('max_velocity', 'true', "parameter 'max_velocity': expected a number, got True"),
    ('max_velocity', 'fast', "parameter 'max_velocity': expected a number, got 'fast'"),
    ('max_velocity', '0', "parameter 'max_velocity': must be > 0, got 0.0"),
    ('command_length', '-1.0', "parameter 'command_length': must be in [0, inf], got -1.0"),
    ('frequency_tolerance', '0.9000001',  # rclpy's own range check would let it pass
     "parameter 'frequency_tolerance': must be in [0, 0.9], got 0.9000001"),
    ('sample_rate', '100.0', "parameter 'sample_rate': read only"),
    ('comand_length', '1.5', "parameter 'comand_length': unknown parameter; expected one"),
    ('method', 'fast', "parameter 'method': expected one of"),
    ('natural_frequencies', '[]', "parameter 'natural_frequencies': at least one mode"),
    ('derivative_modes', '[1.5]', "parameter 'derivative_modes': expected a list of int"),
    ('command_length', '0.8', 'command_length 0.8 s needs'),  # the design refuses
])
def test_a_refused_set_changes_nothing_and_says_why_once(shaper, wait_until, name, text,
                                                         words):
    node, client = shaper
    declared = node.has_parameter(name)
    before = (client.get(name), client.describe(name)) if declared else None
    result = client.set(name, text)
    assert not result.successful and words in result.reason, result.reason
    line = f'parameter change {name} refused: {result.reason}'
    wait_until(lambda: client.logs, 10.0, 'the warning')
    wait_until(lambda: node.last_rejection == line, 10.0, 'last_rejection')
    if declared:  # the value, its type and the descriptor as they were
        (kind, value), d = client.get(name), client.describe(name)
        assert kind == before[0][0] == ROS_TYPES[KINDS[name]] == d.type
        assert same(value, before[0][1]) and d == before[1]
    assert client.set('residual_tolerance', '0.04').successful  # a later change goes ...
    wait_until(lambda: client.events, 10.0, 'the parameter event')
    assert [p.name for e in client.events for p in e.changed_parameters] == [
        'residual_tolerance']
    assert client.logs == [line]  # ... and the refusal was told once, as answered


def test_an_integer_for_a_double_is_taken_as_that_double(shaper):
    node, client = shaper
    assert client.set('max_velocity', '1').successful  # ros2param sends an INTEGER
    assert client.get('max_velocity') == (ParameterType.PARAMETER_DOUBLE, 1.0)
    assert node.config.max_velocity == 1.0
    assert client.set('extra_frequencies', '[40, 50]').successful  # integers for doubles
    assert client.get('extra_frequencies') == (ParameterType.PARAMETER_DOUBLE_ARRAY,
                                               pytest.approx([40.0, 50.0], abs=0))
    assert client.set('extra_frequencies', '[]').successful  # ros2param: a bool array
    assert client.get('extra_frequencies')[0] == ParameterType.PARAMETER_DOUBLE_ARRAY


def test_a_request_rclpy_cannot_read_is_refused_and_the_node_goes_on(shaper, wait_until):
    node, client = shaper
    unknown = ParameterValue(type=99, double_value=2.0)
    good = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.25)
    # SetParameters answers each parameter on its own, as rclpy does.
    results = client.set_values([('max_velocity', good), ('max_jerk', unknown)])
    assert results[0].successful and not results[1].successful
    assert results[1].reason == "parameter 'max_jerk': unknown parameter type 99"
    wait_until(lambda: 'max_jerk' in node.last_rejection, 10.0, 'last_rejection')
    assert node.config.max_velocity == 0.25
    # SetParametersAtomically: all or nothing.
    good.double_value = 0.2
    result, = client.set_values([('max_velocity', good), ('max_jerk', unknown)],
                                atomically=True)
    assert not result.successful and 'unknown parameter type 99' in result.reason
    assert client.get('max_velocity')[1] == 0.25 and client.get('max_jerk')[1] == 0.0
    wait_until(lambda: len(client.logs) == 2, 10.0, 'two warnings')
    assert client.logs[1] == ("parameter change max_velocity, max_jerk refused: "
                              "parameter 'max_jerk': unknown parameter type 99")
    mark = len(client.setpoints)  # still streaming
    wait_until(lambda: len(client.setpoints) > mark + 50, 10.0, 'the stream after')
    assert client.set('max_velocity', '0.3').successful


def test_the_plant_refuses_in_the_same_style(ros_context, spin_in_background, wait_until):
    node = PlantNode(context=ros_context, parameter_overrides=overrides(
        load_params_file(QUINTUPLE, 'plant')))
    client = Client(ros_context, '/plant', wait_until)
    spin_in_background(node, client)
    result = client.set('rate', '500.0')
    assert not result.successful
    assert result.reason == "parameter 'rate': read only: set it at start-up"
    assert not client.set('mases', '[1.0]').successful
    unknown = client.set_values([('gravity', ParameterValue(type=99))], atomically=True)[0]
    assert not unknown.successful
    wait_until(lambda: len(client.logs) == 3, 10.0, 'three warnings')
    assert client.logs[0] == f'parameter change rate refused: {result.reason}'
    assert "'mases': unknown parameter" in client.logs[1]
    assert client.get('rate') == (ParameterType.PARAMETER_DOUBLE, 1000.0)


@pytest.mark.parametrize('param', [p for p in SHAPER_PARAMS + PLANT_PARAMS
                                   if p.kind == 'double'], ids=lambda p: p.name)
def test_descriptor_ranges_are_exactly_what_the_checks_accept(param):
    """A descriptor's range is the check's whole rule: both ends in, just outside out.

    Where the rule is not a closed interval (``> 0``), there is no range, and the
    constraints state the rule.
    """
    d = descriptor(param)

    def accepted(x):
        try:
            check_value(param, x)
        except ConfigError:
            return False
        return True

    if d.floating_point_range:
        r = d.floating_point_range[0]
        for end, outside in ((r.from_value, -math.inf), (r.to_value, math.inf)):
            if math.isfinite(end):
                assert accepted(end) and not accepted(np.nextafter(end, outside))
    if param.above is not None:
        assert not d.floating_point_range
        assert not accepted(param.above) and accepted(np.nextafter(param.above, math.inf))
        assert f'> {param.above:g}' in d.additional_constraints
