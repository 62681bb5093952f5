"""ROS 2 parameters from the tables of :mod:`shaped_cmd_ros.config`, for every node.

A node is a :class:`TableNode` of its table: it declares the table (:func:`declare_params`),
reads the values (overrides from ``--ros-args`` applied) with :func:`read_config` into the
configuration class (``ShaperConfig.from_values``, ``PlantConfig.from_values``), and
checks the values of a change together with :func:`validate_changes` in its
``add_on_set_parameters_callback``::

    class PlantNode(TableNode):
        def __init__(self, **kwargs):
            super().__init__('plant', PLANT_PARAMS, **kwargs)   # raises ConfigError
            config = read_config(self, PLANT_PARAMS, PlantConfig)

Every parameter is declared with the table's type, statically: a change never changes
a parameter's type (``ros2 param describe`` and ``dump`` always show the table's). Two
values of another type are taken for what they mean, at start-up and at run time alike:
an integer for a double (``max_acceleration: 1`` in a file, ``ros2 param set ... 1``)
becomes that double, and an empty list, which rcl reads as a value without a type (it
cannot infer one from no elements), becomes the empty list of the table's array type.
The descriptor carries the description, the range where it is a closed interval
(the rule as text otherwise) and ``read_only``.

A change is checked parameter by parameter in the table's words before rclpy sees it
(:func:`refusal`), then as a whole by the node's callback; a refusal changes nothing
and is answered, logged once and handed to :meth:`TableNode.parameter_refused` in one
style, ``parameter change NAMES refused: parameter 'NAME': why``, for a name that was
never declared and for a request that rclpy cannot read too.

ROS's own parameters are the nodes' too: ``use_sim_time`` (read at start-up only, see
:meth:`TableNode.uses_sim_time`) and the QoS overrides of every publisher and
subscription made with :meth:`TableNode.publisher` and :meth:`TableNode.subscription`:
``qos_overrides.<topic>.<publisher|subscription>.<history|depth|reliability>``, with the
topic's fully qualified name (``qos_overrides./crane1/setpoint.publisher.depth``), read
only, as rclpy declares them.
"""

from __future__ import annotations

import array
import copy
import math
from collections.abc import Callable, Iterable
from typing import NamedTuple

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.qos_overriding_options import InvalidQosOverridesError, QoSOverridingOptions

from ..config import (
    REQUIRED,
    ConfigError,
    Param,
    arguments_outside_ros,
    check_names,
    check_value,
    convert_value,
    rule,
    unknown_parameter,
)

#: The ROS parameter type of each kind of :class:`~shaped_cmd_ros.config.Param`.
ROS_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'int': ParameterType.PARAMETER_INTEGER,
    'double[]': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'int[]': ParameterType.PARAMETER_INTEGER_ARRAY,
    'string': ParameterType.PARAMETER_STRING,
    'string[]': ParameterType.PARAMETER_STRING_ARRAY,
    'bool': ParameterType.PARAMETER_BOOL,
}


def descriptor(param: Param) -> ParameterDescriptor:
    """Return the ROS descriptor of a table entry.

    The type is the table's (static: no change alters it), the description (with units)
    the table's. A double whose range is a closed interval gets it as its
    ``FloatingPointRange`` (an infinite end stays infinite), which is then the whole
    rule; any other range (``> 0``) cannot be one, so it is only stated, in
    ``additional_constraints``, with what the type does not say: that an integer is
    taken for a double, and whether a value is required.
    """
    constraints = []
    if param.kind in ('double', 'int') and rule(param):
        constraints.append(rule(param))
    if param.kind.startswith('double'):
        constraints.append('an integer is taken for a double')
    if param.one_for_all:
        constraints.append('a single number is taken as the list of that one value')
    if param.default is REQUIRED:
        constraints.append('required: no default, must be given at start-up')
    d = ParameterDescriptor(
        name=param.name, type=ROS_TYPES[param.kind], description=param.description,
        additional_constraints='; '.join(constraints), read_only=param.read_only)
    if param.kind == 'double' and param.above is None and (param.low is not None
                                                           or param.high is not None):
        low = -math.inf if param.low is None else param.low
        high = math.inf if param.high is None else param.high
        d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    if param.kind == 'int' and param.low is not None and param.high is not None:
        d.integer_range = [IntegerRange(from_value=param.low, to_value=param.high, step=1)]
    return d


def to_python(value):
    """Return a parameter value as the tables expect it: arrays become lists.

    rclpy hands array parameters over as ``array.array`` when they come from a message
    (a ``set_parameters`` request), which the tables' checks do not take for a list.
    """
    if isinstance(value, array.array):
        return value.tolist()
    return value


def as_table_type(param: Param, parameter: Parameter) -> Parameter:
    """Return ``parameter`` converted to the table's type if its value means one.

    An integer for a double, integers for doubles, an empty list of any type for an
    array: converted. Anything else is returned unchanged, for the checks to refuse.
    """
    if parameter.type_ == Parameter.Type.NOT_SET:
        return parameter  # in a set request: "delete", which a declared parameter refuses
    try:
        return _typed(param, convert_value(param, to_python(parameter.value)))
    except ConfigError:
        return parameter


def _typed(param: Param, value) -> Parameter:
    value = list(value) if param.kind.endswith('[]') else value
    return Parameter(param.name, Parameter.Type(ROS_TYPES[param.kind]), value)


def declare_params(node: Node, table: Iterable[Param]) -> None:
    """Declare every parameter of ``table`` on ``node`` with its type, overrides applied.

    An override is checked against the table (type and range) and converted to the
    table's type (:func:`as_table_type`). A required parameter (default ``None``)
    without an override is declared unset rather than failing here: the configuration
    class then reports it as required, by name. Changes at run time are converted the
    same way, by a pre-set callback registered here.

    Raises
    ------
    ConfigError
        An override for a name that is neither the table's nor ROS's own (a typo in the
        node's section of a params file, or in ``-p``), or of the wrong type, or outside
        the range, with the table's message (the one ``design`` gives).

    """
    table = tuple(table)
    overrides = node._parameter_overrides  # rclpy's: the files' and -p values for the node
    # rclpy ignores an override that no declaration asks for: a typo would go unnoticed.
    check_names(table, overrides)
    for param in table:
        value = param.default
        if param.name in overrides:
            override = overrides[param.name]
            # rcl reads an empty list as a value without a type: it has no element to
            # infer one from. It is the empty list, of whatever type the table says.
            unset = override.type_ == Parameter.Type.NOT_SET
            value = check_value(param, [] if unset else to_python(override.value))
        if value is REQUIRED:
            parameter = Parameter(param.name, Parameter.Type.NOT_SET, None)
        else:
            parameter = _typed(param, value)
        # What declare_parameter does, but with the table's type: declare_parameter would
        # infer the type from the value, and takes an empty list for a byte array.
        node._declare_parameter_common([parameter], {param.name: descriptor(param)})
    by_name = {p.name: p for p in table}
    node.add_pre_set_parameters_callback(lambda parameters: [
        as_table_type(by_name[p.name], p) if p.name in by_name else p for p in parameters])


def read_params(node: Node, table: Iterable[Param]) -> dict:
    """Return ``{name: value}`` of the table's parameters; an unset one gives ``None``."""
    values = {}
    for p in table:
        try:
            values[p.name] = to_python(node.get_parameter(p.name).value)
        except ParameterUninitializedException:  # a required one that was not given
            values[p.name] = None
    return values


def read_config(node: Node, table: Iterable[Param], config_class):
    """Return ``config_class.from_values`` of the node's values of ``table``.

    Raises
    ------
    ConfigError
        Naming the first invalid (or missing required) parameter.

    """
    return config_class.from_values(read_params(node, table))


class Validation(NamedTuple):
    """The outcome of :func:`validate_changes`.

    Attributes
    ----------
    result : SetParametersResult
        What the ``on_set_parameters`` callback returns.
    built : object
        What ``build`` returned for the values after the change, or ``None`` if the
        change was refused or touched none of the table's parameters.

    """

    result: SetParametersResult
    built: object


def validate_changes(node: Node, table: Iterable[Param], changes: Iterable[Parameter],
                     build: Callable[[dict], object],
                     errors: tuple[type[Exception], ...] = (ConfigError,)) -> Validation:
    """Check a set of parameter changes as a whole against a configuration class.

    Parameters
    ----------
    node : Node
        Its current values are the ones the changes apply to.
    table : iterable of Param
        The node's parameter table; changes to other parameters (``use_sim_time``) are
        left to rclpy.
    changes : iterable of Parameter
        As given to an ``add_on_set_parameters_callback`` callback.
    build : callable
        ``build(values)`` validates the complete values after the change, e.g.
        ``ShaperConfig.from_values``, or a function that also designs from them.
    errors : tuple of exception types
        What ``build`` raises for a value it refuses; ``str()`` of the exception is the
        reason given to the caller (``ros2 param set`` prints it).

    Returns
    -------
    Validation
        ``result.successful`` False with the reason when ``build`` refused; the old
        values stay (rclpy does not set any of them).

    """
    table = tuple(table)
    names = {p.name for p in table}
    updates = {p.name: to_python(p.value) for p in changes if p.name in names}
    if not updates:
        return Validation(SetParametersResult(successful=True), None)
    values = read_params(node, table)
    values.update(updates)
    try:
        built = build(values)
    except errors as exc:
        return Validation(SetParametersResult(successful=False, reason=str(exc)), None)
    return Validation(SetParametersResult(successful=True), built)


def refusal(node: Node, table: Iterable[Param], parameters: Iterable[Parameter]) -> str:
    """Return why a set of ``parameters`` must be refused before rclpy sees it, or ''.

    Each parameter on its own, in the table's words: a name the node has not declared,
    a parameter of the table that is read only, unset (a delete) or of a wrong type or
    range. What is left to check (the values together) is the configuration's, in the
    ``on_set_parameters`` callback; parameters outside the table (``use_sim_time``) are
    left to rclpy.
    """
    table = {p.name: p for p in table}
    for parameter in parameters:
        param = table.get(parameter.name)
        if not node.has_parameter(parameter.name):
            return str(unknown_parameter(table.values(), parameter.name))
        if parameter.name in START_ONLY:
            return str(ConfigError(parameter.name, START_ONLY[parameter.name]))
        if param is None:
            continue
        if param.read_only:
            return str(ConfigError(param.name, 'read only: set it at start-up'))
        if parameter.type_ == Parameter.Type.NOT_SET:
            return str(ConfigError(param.name, 'cannot be deleted (unset)'))
        try:
            check_value(param, to_python(parameter.value))
        except ConfigError as exc:
            return str(exc)
    return ''


#: ROS's own parameters that the nodes read at start-up only, and why.
START_ONLY = {'use_sim_time': 'read only: set it at start-up (the node chose its clocks then)'}
#: Everything rclpy raises for a QoS override it cannot apply: a policy name it does not
#: know (RuntimeError), a value of the wrong type or range.
_QOS_ERRORS = (RuntimeError, ValueError, TypeError, ParameterException,
               InvalidQosOverridesError)
#: The parameter types that rclpy reads from a request: any other fails to convert.
_KNOWN_TYPES = frozenset(t.value for t in Parameter.Type)


class TableNode(Node):
    """A node whose parameters are a table of :mod:`shaped_cmd_ros.config`.

    It declares the table (:func:`declare_params`), and sees every parameter change
    before rclpy does: a change that :func:`refusal` or rclpy (the node's own
    ``on_set_parameters`` callbacks) refuses changes nothing, and its reason goes to
    :meth:`parameter_refused`, whoever refused it, in one style: ``parameter change
    NAMES refused: parameter 'NAME': why``. A set request that rclpy cannot read (a
    parameter type it does not know, which raises inside rclpy's parameter service) is
    refused the same way and the node goes on.

    Parameters
    ----------
    node_name : str
        As for :class:`rclpy.node.Node`.
    table : iterable of Param
        The node's parameters.
    **kwargs
        Passed to :class:`rclpy.node.Node`.

    Raises
    ------
    ConfigError
        An override that the table refuses (see :func:`declare_params`).

    """

    def __init__(self, node_name: str, table: Iterable[Param], **kwargs):
        super().__init__(node_name, **kwargs)
        self._table = tuple(table)
        declare_params(self, self._table)
        for service in self.services:
            if service.srv_type in (SetParameters, SetParametersAtomically):
                service.callback = self._readable_only(service.srv_type, service.callback)

    def debug(self, text: str, *args) -> None:
        """Log ``text % args`` at debug level, formatted only if debug is enabled."""
        logger = self.get_logger()
        if logger.is_enabled_for(LoggingSeverity.DEBUG):
            logger.debug(text % args if args else text)

    def uses_sim_time(self) -> bool:
        """Return the ``use_sim_time`` of the start: the node follows /clock if True."""
        return bool(self.get_parameter('use_sim_time').value)

    def publisher(self, msg_type, topic: str, qos: QoSProfile):
        """Return ``create_publisher`` with rclpy's QoS overrides enabled for the topic.

        ``qos`` is the default (copied: rclpy writes the overrides into the profile it
        is given). A bad override raises :class:`ConfigError` naming it.
        """
        return self._with_qos('publisher', topic, lambda q, o: self.create_publisher(
            msg_type, topic, q, qos_overriding_options=o), qos)

    def subscription(self, msg_type, topic: str, callback, qos: QoSProfile):
        """Return ``create_subscription`` with QoS overrides, as :meth:`publisher`."""
        return self._with_qos('subscription', topic, lambda q, o: self.create_subscription(
            msg_type, topic, callback, q, qos_overriding_options=o), qos)

    def _with_qos(self, kind: str, topic: str, create, qos: QoSProfile):
        try:
            return create(copy.copy(qos), QoSOverridingOptions.with_default_policies())
        except _QOS_ERRORS as exc:
            name = f'qos_overrides.{self.resolve_topic_name(topic)}.{kind}'
            raise ConfigError(name, f'cannot apply: {exc}') from None

    def parameter_refused(self, reason: str) -> None:
        """Log a refused parameter change as a warning (override to report it more)."""
        self.get_logger().warning(reason)

    def set_parameters(self, parameter_list):
        """Set parameters one by one, each as :meth:`set_parameters_atomically`."""
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def set_parameters_atomically(self, parameter_list):
        """Set parameters all or none; a refusal is reported, an unknown name included.

        rclpy raises for a name it has not declared (and names none of them in the
        message); here that is a refusal like any other.
        """
        reason = refusal(self, self._table, parameter_list)
        result = (SetParametersResult(successful=False, reason=reason) if reason
                  else super().set_parameters_atomically(parameter_list))
        if not result.successful:
            self._refused(parameter_list, result.reason)
        return result

    def _refused(self, names, reason: str) -> None:
        names = ', '.join(getattr(p, 'name', p) for p in names)
        self.parameter_refused(f'parameter change {names} refused: {reason}')

    def _readable_only(self, srv_type, callback):
        """Wrap a set service callback: parameters of a type rclpy cannot read are refused.

        SetParameters answers each parameter on its own, SetParametersAtomically all or
        none, as rclpy's service does.
        """
        def guarded(request, response):
            bad = [p.name for p in request.parameters if p.value.type not in _KNOWN_TYPES]
            if not bad:
                return callback(request, response)
            types = {p.name: p.value.type for p in request.parameters}
            if srv_type is SetParametersAtomically:
                reason = str(ConfigError(bad[0], f'unknown parameter type {types[bad[0]]}'))
                self._refused(request.parameters, reason)
                response.result = SetParametersResult(successful=False, reason=reason)
                return response
            for p in request.parameters:
                if p.name in bad:
                    reason = str(ConfigError(p.name, f'unknown parameter type {types[p.name]}'))
                    self._refused([p], reason)
                    response.results.append(SetParametersResult(successful=False,
                                                                reason=reason))
                else:
                    one = callback(SetParameters.Request(parameters=[p]),
                                   SetParameters.Response())
                    response.results.extend(one.results)
            return response

        return guarded



def asks_for_help(argv) -> bool:
    """Return True if the arguments outside ``--ros-args`` include ``-h`` or ``--help``.

    Malformed ROS arguments are no request for help: reading them reports them.
    """
    try:
        return any(a in ('-h', '--help') for a in arguments_outside_ros(argv))
    except ConfigError:
        return False


class Topic(NamedTuple):
    """One topic of a node, for :func:`usage`: relative name, type, role and meaning."""

    name: str
    type: str
    role: str
    meaning: str


def _default(value) -> str:
    if value is REQUIRED:
        return 'required'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_default(v) for v in value) + ']'
    return str(value)


def usage(prog: str, summary: str, node_name: str, table: Iterable[Param],
          topics: Iterable[Topic]) -> str:
    """Return the ``--help`` text of a node: how to run it, its parameters and topics.

    Parameters
    ----------
    prog : str
        The executable (``shaper_node``).
    summary : str
        What the node does, one line.
    node_name : str
        The node's name, for the params-file section.
    table : iterable of Param
        Its parameters: name, type, default, description with units, range, read only.
    topics : iterable of Topic
        Its topics.

    """
    table, topics = tuple(table), tuple(topics)
    lines = [f'usage: {prog} [--ros-args [--params-file FILE] [-p NAME:=VALUE] '
             '[-r __ns:=/NAMESPACE] ...]', '', summary, '',
             f'parameters (a params file keys its section /**/{node_name}; -p overrides '
             'a value):']
    width = max(len(p.name) for p in table)
    for p in table:
        notes = [p.description] + ([rule(p)] if p.kind in ('double', 'int') and rule(p) else []) \
            + (['read only'] if p.read_only else [])
        lines.append(f'  {p.name:{width}}  {p.kind:8}  {_default(p.default):10}  '
                     + '; '.join(notes))
    lines += ['', 'topics (relative: namespaces and remaps apply):']
    width = max(len(t.name) for t in topics)
    kind = max(len(t.type) for t in topics)
    lines += [f'  {t.name:{width}}  {t.type:{kind}}  {t.role:10}  {t.meaning}'
              for t in topics]
    lines += ['', 'QoS of every topic, at start-up: -p qos_overrides.<TOPIC>.<publisher|'
              'subscription>.<history|depth|reliability>:=VALUE, TOPIC fully qualified '
              '(qos_overrides./setpoint.publisher.reliability:=best_effort); use_sim_time:=true '
              'follows /clock.',
              '', 'A bad parameter gives one error line and exit code 2; SIGINT and SIGTERM '
              'end the node with exit code 0.']
    return '\n'.join(lines)
