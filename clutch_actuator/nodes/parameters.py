# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
ROS parameters of the nodes: declared with a descriptor each and validated on every set.

:class:`ParamSpec` and :func:`declare_params` / :func:`declare_node_params`;
the plant model's tree as ROS parameters ``model.*`` (:func:`model_param_specs`,
:func:`model_params_from_values`); params-file keys nobody declared
(:func:`unknown_parameter_overrides`).

Strict configuration: :func:`declare_node_params` refuses (with
:class:`~clutch_actuator.core.config.UnknownParameterError`) a key of a
params-file block the node reads that it does not declare, and a ``-p`` that a
params-file block overrides (:func:`clutch_actuator.core.config.check_entries`),
unless the node's ``strict_parameters`` is false (then it logs a warning). The
command line the process gave ``rclpy.init`` is known through
:func:`remember_arguments`, so messages name the file and line.
"""

from dataclasses import dataclass, fields, is_dataclass
import functools
import math
from typing import Any, Callable, Optional, Tuple
import weakref

from clutch_actuator.core import config
from clutch_actuator.core.config import (
    ALWAYS_KNOWN, ALWAYS_KNOWN_PREFIXES, check_entries, ParamEntry, STRICT_PARAMETER,
    unknown_parameter_message, UnknownParameterError)
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter


# -- Parameters ---------------------------------------------------------------

# Overrides every node receives or that rclpy handles itself.
_ALWAYS_KNOWN = ALWAYS_KNOWN
_ALWAYS_KNOWN_PREFIXES = ALWAYS_KNOWN_PREFIXES


@dataclass(frozen=True)
class ParamSpec:
    """
    One ROS parameter: its default, its meaning and what values it accepts.

    The parameter type follows the default: ``bool``, ``int`` (with
    ``integer=True``), ``float``, ``str``, a list of floats (``double_array``;
    a tuple default is declared as a list) or a non-empty list of strings
    (``string_array``).

    :param name: dotted ROS parameter name, e.g. ``model.motor.resistance``
    :param default: value when no override is given
    :param description: one sentence on what it is
    :param unit: SI unit, ``-`` or ``''`` for none
    :param range: ``(lo, hi)`` inclusive, or None; for a list, each element's range
    :param read_only: refuse changes after declaration (rates, CAN ids)
    :param integer: the parameter is an integer
    :param validator: ``callable(value) -> None`` when fine, else a string saying
        what was expected (the reason reads ``<name> = <value>: expected <string>``)
    """

    name: str
    default: Any
    description: str
    unit: str = ''
    range: Optional[Tuple[float, float]] = None  # noqa: A003 (the ROS descriptor term)
    read_only: bool = False
    integer: bool = False
    validator: Optional[Callable[[Any], Optional[str]]] = None

    def __post_init__(self):
        if (self.kind == 'integer' and isinstance(self.default, float) and
                self.default.is_integer()):
            object.__setattr__(self, 'default', int(self.default))
        if self.range is not None:
            lo, hi = self.range
            if not lo <= hi:
                raise ValueError(f'{self.name}: range {self.range} has lo > hi')
        problem = _problem(self, _plain(self.default))
        if problem is not None:
            raise ValueError(f'{self.name}: default {self.default!r} is not {problem}')

    @property
    def kind(self):
        """Return the ROS type name: bool, integer, double, string or double_array."""
        if isinstance(self.default, bool):
            return 'bool'  # before integer: a bool is an int in Python
        if self.integer:
            return 'integer'
        if isinstance(self.default, (list, tuple)):
            if self.default and all(isinstance(v, str) for v in self.default):
                return 'string_array'
            return 'double_array'
        if isinstance(self.default, str):
            return 'string'
        if isinstance(self.default, (int, float)):
            return 'double'
        raise TypeError(f'{self.name}: unsupported default {self.default!r} '
                        f'(bool, int, float, str or a list of floats)')

    def ros_default(self):
        """Return the default as the ROS type stores it (float, list of floats, ...)."""
        return _coerce(self, self.default)

    def range_words(self):
        """Return the range in words, e.g. ``from 0.001 to 100.0 ohm``, or ''."""
        if self.range is None:
            return ''
        lo, hi = self.range
        unit = f' {self.unit}' if self.unit and self.unit != '-' else ''
        return f'from {lo} to {hi}{unit}'

    def descriptor(self):
        """Build the ParameterDescriptor: description with unit and range, range, read_only."""
        words = [self.description.rstrip('.') + '.']
        if self.unit and self.unit != '-':
            words.append(f'Unit: {self.unit}.')
        if self.range is not None:
            each = 'each element ' if self.kind == 'double_array' else ''
            words.append(f'Range: {each}{self.range_words()} (inclusive).')
        if self.read_only:
            words.append('Read-only: set it in the params file or with -p.')
        descriptor = ParameterDescriptor(description=' '.join(words), read_only=self.read_only)
        if self.kind in ('double', 'double_array'):
            descriptor.additional_constraints = 'finite numbers only'
        if self.range is not None and self.kind == 'double':
            # FloatingPointRange also rejects NaN and inf.
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.range[0]), to_value=float(self.range[1]), step=0.0)]
        elif self.range is not None and self.kind == 'integer':
            descriptor.integer_range = [IntegerRange(
                from_value=int(self.range[0]), to_value=int(self.range[1]), step=0)]
        return descriptor


def _plain(value):
    """Return a parameter value as plain Python (array.array and tuples become lists)."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    try:
        return list(value)
    except TypeError:
        return value


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number_problem(spec, value, what):
    """Check one number; return what was expected or None."""
    words = spec.range_words()
    expected = f'{what} {words}' if words else what
    if not _is_number(value) or not math.isfinite(value):
        return expected
    if spec.range is not None and not spec.range[0] <= value <= spec.range[1]:
        return expected
    return None


def _problem(spec, value):
    """
    Say what was expected if ``value`` does not fit ``spec``, else return None.

    An int is accepted for a double (and ints inside a list of floats).

    :param spec: the parameter's ParamSpec
    :param value: the proposed value, as plain Python
    """
    kind = spec.kind
    if kind == 'bool':
        if not isinstance(value, bool):
            return 'true or false'
    elif kind == 'string':
        if not isinstance(value, str):
            return 'a string'
    elif kind == 'integer':
        if not isinstance(value, int) or isinstance(value, bool):
            return _number_problem(spec, None, 'an integer')
        problem = _number_problem(spec, value, 'an integer')
        if problem is not None:
            return problem
    elif kind == 'double':
        problem = _number_problem(spec, value, 'a finite number')
        if problem is not None:
            return problem
    elif kind == 'string_array':
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            return 'a list of strings'
    else:
        if not isinstance(value, list):
            each = f', each {spec.range_words()}' if spec.range else ''
            return f'a list of finite numbers{each}'
        for index, item in enumerate(value):
            problem = _number_problem(spec, item, 'a finite number')
            if problem is not None:
                return f'a list of finite numbers; element {index} = {item!r} is not {problem}'
    if spec.validator is not None:
        message = spec.validator(_coerce(spec, value))
        if message:
            return str(message)
    return None


def _coerce(spec, value):
    """Convert an accepted value to the ROS type of ``spec`` (int -> float for doubles)."""
    kind = spec.kind
    if kind == 'double' and _is_number(value):
        return float(value)
    if kind == 'double_array' and isinstance(value, (list, tuple)):
        return [float(v) if _is_number(v) else v for v in value]
    return value


# One pre-set callback per node turns an integer into a double where a double
# is declared (``ros2 param set ... 20`` sends an INTEGER, which rclpy's type
# check would refuse before any on-set callback sees it). rclpy concatenates
# the lists every pre-set callback returns, so a node must have only one.
_DOUBLE_SPECS = weakref.WeakKeyDictionary()


def _integers_to_doubles(table, parameters):
    out = []
    for param in parameters:
        spec = table.get(param.name)
        if spec is not None and param.type_ == Parameter.Type.INTEGER and spec.kind == 'double':
            param = Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
        elif (spec is not None and param.type_ == Parameter.Type.INTEGER_ARRAY and
              spec.kind == 'double_array'):
            param = Parameter(param.name, Parameter.Type.DOUBLE_ARRAY,
                              [float(v) for v in param.value])
        out.append(param)
    return out


def _register_doubles(node, specs):
    table = _DOUBLE_SPECS.get(node)
    if table is None:
        table = {}
        _DOUBLE_SPECS[node] = table
        node.add_pre_set_parameters_callback(functools.partial(_integers_to_doubles, table))
    table.update({s.name: s for s in specs if s.kind in ('double', 'double_array')})


def _overrides(node):
    # Private but stable across rclpy releases: the parameters this node got from
    # --params-file, -p and the constructor's parameter_overrides.
    overrides = getattr(node, '_parameter_overrides', None)
    return overrides if isinstance(overrides, dict) else {}


def _declare_one(node, spec, override):
    value, ignore_override = spec.ros_default(), False
    proposed = value if override is None else _plain(override.value)
    if override is not None and (
            (spec.kind == 'double' and override.type_ == Parameter.Type.INTEGER) or
            (spec.kind == 'double_array' and override.type_ == Parameter.Type.INTEGER_ARRAY)):
        # An integer given for a double: declare the converted value ourselves.
        value, ignore_override = _coerce(spec, proposed), True
    try:
        param = node.declare_parameter(spec.name, value, spec.descriptor(),
                                       ignore_override=ignore_override)
    except (InvalidParameterTypeException, InvalidParameterValueException) as err:
        expected = _problem(spec, proposed) or str(err)
        raise ParameterError(spec.name, proposed, expected) from None
    current = _plain(param.value)
    problem = _problem(spec, current)
    if problem is not None:
        raise ParameterError(spec.name, current, problem)
    return _coerce(spec, current)


def declare_params(node, specs, on_change=None):
    """
    Declare parameters with descriptors and validate every later change.

    Each parameter gets a ParameterDescriptor (description with unit and range
    in words, ``FloatingPointRange``/``IntegerRange``, ``read_only``). One
    ``add_on_set_parameters_callback`` then checks each proposed value (type,
    an int being fine for a double; finite; range; the spec's validator) and
    refuses a bad one with ``SetParametersResult(successful=False, reason=
    '<name> = <value>: expected ...')``, so rclpy keeps the old value. Accepted
    changes go to ``on_change`` before rclpy stores them; it may refuse them by
    returning a reason string.

    rclpy applies the descriptor before any on-set callback: a read-only
    parameter, a value of another type or a double outside its
    ``FloatingPointRange`` (NaN and inf included) is refused with rclpy's own
    reason (the range one names the parameter, the type one does not). So
    that an int for a double gets through that type check, one pre-set
    callback per node converts it to a double first.

    :param node: the rclpy node
    :param specs: iterable of :class:`ParamSpec`
    :param on_change: ``callable(dict name -> new value) -> None or str``; called
        with the accepted changes of one set request
    :return: dict of parameter name to current value (overrides applied)
    :raises ParameterError: an override (params file, ``-p``) is of the wrong
        type, non-finite, out of range or refused by the validator
    """
    specs = list(specs)
    by_name = {}
    for spec in specs:
        if spec.name in by_name:
            raise ValueError(f'parameter {spec.name!r} specified twice')
        by_name[spec.name] = spec
    overrides = _overrides(node)
    values = {spec.name: _declare_one(node, spec, overrides.get(spec.name)) for spec in specs}
    _register_doubles(node, specs)

    def on_set(parameters):
        accepted = {}
        for param in parameters:
            spec = by_name.get(param.name)
            if spec is None:
                continue
            value = _plain(param.value)
            problem = _problem(spec, value)
            if problem is not None:
                return SetParametersResult(
                    successful=False, reason=f'{param.name} = {value!r}: expected {problem}')
            accepted[param.name] = _coerce(spec, value)
        if accepted and on_change is not None:
            error = on_change(dict(accepted))
            if error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


STRICT_SPEC = ParamSpec(
    STRICT_PARAMETER, True, 'refuse to start when a params-file block this node reads has a '
    'key no node of clutch_actuator declares, or when a -p override is overridden by a '
    'params-file block (false: log a warning and go on; for files shared with other '
    'packages)', '-', None, read_only=True)
"""Declared by every node through :func:`declare_node_params`."""

# The parameter entries of the command line each context was initialised with
# (from run_nodes), so that a node can say which file and line a key came from.
_ARGUMENTS = weakref.WeakKeyDictionary()


def remember_arguments(context, entries):
    """
    Record the parameter entries of the command line ``context`` was initialised with.

    :param context: an initialised rclpy Context
    :param entries: :func:`clutch_actuator.core.config.ros_argument_entries` of its arguments
    """
    _ARGUMENTS[context] = list(entries)


def with_strict_spec(specs):
    """Return ``specs`` with :data:`STRICT_SPEC` added unless one is named so already."""
    specs = list(specs)
    if not any(spec.name == STRICT_PARAMETER for spec in specs):
        specs.append(STRICT_SPEC)
    return specs


def check_node_overrides(node, declared_names):
    """
    List what ``node`` would silently ignore among the values it was given.

    The values of the command line its context was initialised with are
    checked with their file and line (:func:`clutch_actuator.core.config.check_entries`);
    any other override the node received (its own ``cli_args``, constructor
    overrides) is reported when no node of the package declares it.

    :param node: the rclpy node, its parameters declared
    :param declared_names: names it declared
    :return: list of one-line messages
    """
    from clutch_actuator.nodes.cli import package_parameter_names
    declared = set(declared_names) | {
        name for name in _overrides(node) if node.has_parameter(name)}
    fqn = node.get_fully_qualified_name()
    entries = _ARGUMENTS.get(node.context, [])
    problems = check_entries(entries, fqn, declared, package_parameter_names)
    attributed = {entry.name for entry in entries if entry.matches(fqn)}
    for name in unknown_parameter_overrides(node, declared):
        if name not in attributed and name not in package_parameter_names():
            problems.append(unknown_parameter_message(
                ParamEntry(name, None, ''), f'node {fqn}',
                declared | package_parameter_names()))
    return problems


def declare_node_params(node, specs, on_change=None):
    """
    Declare a node's parameters (and ``strict_parameters``); refuse what it would ignore.

    After :func:`declare_params`, :func:`check_node_overrides`: with
    ``strict_parameters`` true (the default) the first problem is raised,
    otherwise each one is logged as a warning.

    :param node: the rclpy node
    :param specs: its :class:`ParamSpec` list
    :param on_change: as for :func:`declare_params`
    :return: dict name -> value
    :raises UnknownParameterError: an unknown key or an overridden ``-p``, strictly
    """
    values = declare_params(node, with_strict_spec(specs), on_change=on_change)
    problems = check_node_overrides(node, values)
    if problems and values[STRICT_PARAMETER]:
        raise UnknownParameterError(problems)
    for problem in problems:
        node.get_logger().warning(problem)
    return values


def _model_leaves(obj, prefix=''):
    for f in fields(obj):
        value = getattr(obj, f.name)
        if is_dataclass(value):
            yield from _model_leaves(value, prefix + f.name + '.')
        else:
            yield prefix + f.name, value, f.metadata


def model_param_specs(runtime_settable=('drivetrain.engine_speed',)):
    """
    Build one ParamSpec ``model.<dotted>`` per leaf of the :class:`ModelParams` tree.

    Defaults, units, ranges and descriptions come from the dataclass metadata;
    tuples become lists of floats, ``allow_self_locking`` a bool. Every one is
    read-only except those named in ``runtime_settable``.

    :param runtime_settable: dotted names (with or without ``model.``) that may
        change at run time
    :raises ValueError: a name in ``runtime_settable`` is not a model parameter
    """
    leaves = list(_model_leaves(ModelParams()))
    known = {name for name, _, _ in leaves}
    settable = {name[len('model.'):] if name.startswith('model.') else name
                for name in runtime_settable}
    unknown = sorted(settable - known)
    if unknown:
        raise ValueError(f'not model parameters: {", ".join(unknown)}')
    specs = []
    for name, value, meta in leaves:
        default = [float(v) for v in value] if isinstance(value, tuple) else value
        description = meta.get('description', name)
        if meta.get('source'):
            description = f'{description} (source: {meta["source"]})'
        specs.append(ParamSpec(
            name='model.' + name, default=default, description=description,
            unit=meta.get('unit', ''), range=meta.get('range'),
            read_only=name not in settable, integer=bool(meta.get('integer'))))
    return specs


def model_params_from_values(values):
    """
    Build a validated ModelParams from the ``model.*`` parameter values.

    :func:`clutch_actuator.core.config.model_params_from_values` (the closed loop
    without ROS builds its nodes' models with it too) on the values as plain Python.

    :param values: dict of parameter name to value, as :func:`declare_params` returns
    :raises ParameterError: a value is missing, of the wrong type or out of range
    :raises DesignError: condition (22) is violated without ``allow_self_locking``
    """
    return config.model_params_from_values({name: _plain(value)
                                            for name, value in values.items()})


def unknown_parameter_overrides(node, declared_names, ignore_prefixes=()):
    """
    List the parameter overrides this node received but did not declare.

    Overrides come from ``--params-file``, ``-p`` and the constructor; a
    misspelled key in a params file shows up here. ``use_sim_time``,
    ``start_type_description_service`` and ``qos_overrides.*`` are never
    reported, nor parameters the node has declared by other means.

    :param node: the rclpy node
    :param declared_names: names the node declared (e.g. the keys
        :func:`declare_params` returned)
    :param ignore_prefixes: further name prefixes not to report, e.g. ``('model.',)``
        for a node that takes none of the shared model parameters
    :return: sorted list of names
    """
    declared = set(declared_names)
    prefixes = _ALWAYS_KNOWN_PREFIXES + tuple(ignore_prefixes)
    return sorted(name for name in _overrides(node)
                  if name not in declared and name not in _ALWAYS_KNOWN and
                  not name.startswith(prefixes) and not node.has_parameter(name))
