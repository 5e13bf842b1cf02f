# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Node parameters as rclpy keeps them, for both backends: descriptors, types, checks, a store.

A parameter is declared once, with its default and a :class:`Descriptor` (description,
inclusive range, allowed strings, read-only). The rclpy backend turns the descriptor into
rcl_interfaces' ``ParameterDescriptor``, so ``ros2 param describe`` explains it; the DDS
backend keeps the same declarations in a :class:`ParameterStore` and serves them with
rclpy's six parameter services (:mod:`~qrl_nav.transport.dds_params`).

The rules are rclpy's, plus one: an integer given for a float parameter (``-p
max_range_m:=5``, ``ros2 param set /agent_node exploration_noise 1``, ``1`` in a launch
file) widens to a float on both backends, where rclpy alone would refuse it.
"""

from collections.abc import Callable
import dataclasses
import math
from typing import Any

from qrl_nav.errors import ConfigError

# rcl_interfaces/msg/ParameterType.
NOT_SET, BOOL, INTEGER, DOUBLE, STRING = 0, 1, 2, 3, 4
BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = 5, 6, 7, 8, 9
TYPE_NAMES = {NOT_SET: 'not set', BOOL: 'boolean', INTEGER: 'integer', DOUBLE: 'double',
              STRING: 'string', BYTE_ARRAY: 'byte array', BOOL_ARRAY: 'boolean array',
              INTEGER_ARRAY: 'integer array', DOUBLE_ARRAY: 'double array',
              STRING_ARRAY: 'string array'}
_ARRAY_OF = {BOOL: BOOL_ARRAY, INTEGER: INTEGER_ARRAY, DOUBLE: DOUBLE_ARRAY,
             STRING: STRING_ARRAY}
# rclpy's tolerance at the ends of a floating point range.
RANGE_REL_TOL = 1e-6


@dataclasses.dataclass(frozen=True)
class Descriptor:
    """
    What ``ros2 param describe`` tells about a parameter, and what a new value must meet.

    :param description: one line: what it is, with its unit
    :param read_only: True where the node reads it only at start
    :param low: inclusive lower bound of a number (None: unbounded)
    :param high: inclusive upper bound of a number (None: unbounded)
    :param choices: the allowed values of a string parameter (empty: any)
    """

    description: str = ''
    read_only: bool = False
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()

    def constraints(self) -> str:
        """Return the text of ``additional_constraints``: the choices, if any."""
        return f'one of: {", ".join(self.choices)}' if self.choices else ''


def type_of(value: Any) -> int:
    """
    Return the ParameterType of a Python value, as rclpy infers it.

    :param value: bool, int, float, str, bytes or a list of one of them; None is NOT_SET.
    :return: the type code.
    """
    if value is None:
        return NOT_SET
    for python_type, code in ((bool, BOOL), (int, INTEGER), (float, DOUBLE), (str, STRING)):
        if isinstance(value, python_type):
            return code
    if isinstance(value, (bytes, bytearray)):
        return BYTE_ARRAY
    if isinstance(value, (list, tuple)) and value:
        element = type_of(value[0])
        if element in _ARRAY_OF and all(type_of(v) == element for v in value):
            return _ARRAY_OF[element]
        if {type_of(v) for v in value} <= {INTEGER, DOUBLE}:
            return DOUBLE_ARRAY
    raise ConfigError(f'parameter value {value!r} has no ROS 2 parameter type: use a bool, '
                      'int, float, string or a non-empty list of one of them')


def widen(value: Any, declared_type: int) -> Any:
    """
    Widen an integer (or integer list) to float where the parameter is a float (list).

    :param value: the value given.
    :param declared_type: the parameter's type code.
    :return: the value, as a float (list) where that applies, else unchanged.
    """
    if declared_type == DOUBLE and type_of(value) == INTEGER:
        return float(value)
    if declared_type == DOUBLE_ARRAY and type_of(value) in (INTEGER_ARRAY, DOUBLE_ARRAY):
        return [float(v) for v in value]
    return value


def check_value(name: str, value: Any, declared_type: int, descriptor: Descriptor) -> str:
    """
    Check a (widened) value against a parameter's type and descriptor, as rclpy does.

    :return: '' when the value is valid, else the reason, naming the allowed values.
    """
    given = type_of(value)
    if given != declared_type:
        return (f'Wrong parameter type for {name}: expected {TYPE_NAMES[declared_type]}, '
                f'got {TYPE_NAMES[given]} {value!r}')
    if given in (INTEGER, DOUBLE) and not _in_range(value, descriptor):
        return (f'Parameter {name} out of range: {value!r} is not in '
                f'[{descriptor.low}, {descriptor.high}]')
    if descriptor.choices and value not in descriptor.choices:
        return f'Parameter {name}: {value!r} is not {descriptor.constraints()}'
    return ''


def _in_range(value: float, descriptor: Descriptor) -> bool:
    """Whether a number is within the inclusive range (ends with rclpy's tolerance)."""
    low, high = descriptor.low, descriptor.high
    if low is not None and value < low and not math.isclose(value, low, rel_tol=RANGE_REL_TOL):
        return False
    return high is None or value <= high or math.isclose(value, high, rel_tol=RANGE_REL_TOL)


def range_of(descriptor: Descriptor, declared_type: int) -> tuple | None:
    """
    Return the ``(from, to)`` of a number parameter's range for its ROS descriptor.

    :return: None without a bound or for a non-number; an open end becomes the type's limit.
    """
    if declared_type not in (INTEGER, DOUBLE) or (descriptor.low is None
                                                   and descriptor.high is None):
        return None
    if declared_type == INTEGER:
        return (-2**63 if descriptor.low is None else int(descriptor.low),
                2**63 - 1 if descriptor.high is None else int(descriptor.high))
    return (-math.inf if descriptor.low is None else float(descriptor.low),
            math.inf if descriptor.high is None else float(descriptor.high))


@dataclasses.dataclass
class Parameter:
    """A declared parameter (rclpy's ``Parameter``: ``.name``, ``.value``)."""

    name: str
    value: Any
    type: int = NOT_SET
    descriptor: Descriptor = dataclasses.field(default_factory=Descriptor)


@dataclasses.dataclass(frozen=True)
class SetResult:
    """One outcome of a set (rcl_interfaces/msg/SetParametersResult)."""

    successful: bool
    reason: str = ''


class ParameterStore:
    """A node's declared parameters with rclpy's declare, set, describe and list rules."""

    def __init__(self, node_name: str) -> None:
        self.node_name = node_name
        self.parameters: dict[str, Parameter] = {}
        self.post_set_callbacks: list[Callable[[list[Parameter]], None]] = []

    def declare(self, name: str, default: Any, descriptor: Descriptor | None = None,
                override: tuple[bool, Any] = (False, None)) -> Parameter:
        """
        Declare a parameter with its default, or with the command line's value for it.

        :param override: ``(found, value)`` of ``--ros-args`` and parameter files.
        :raises ConfigError: for a second declaration or a value the descriptor refuses.
        """
        if name in self.parameters:
            raise ConfigError(f'{self.node_name}: parameter {name!r} is already declared')
        descriptor = descriptor or Descriptor()
        declared_type = type_of(default)
        value = widen(override[1], declared_type) if override[0] else default
        reason = check_value(name, value, declared_type, descriptor)
        if reason:
            raise ConfigError(f'{self.node_name}: {reason}')
        self.parameters[name] = Parameter(name, value, declared_type, descriptor)
        return self.parameters[name]

    def get(self, name: str) -> Parameter:
        if name not in self.parameters:
            raise ConfigError(f'{self.node_name}: parameter {name!r} is not declared')
        return self.parameters[name]

    def set_atomically(self, values: list[tuple[str, Any]]) -> SetResult:
        """
        Set parameters all or none (rclpy's ``set_parameters_atomically``), then call back.

        :param values: ``[(name, value)]``; integers for float parameters widen.
        :return: the aggregate result, with the first refusal's reason.
        """
        changed = []
        for name, value in values:
            if name not in self.parameters:
                return SetResult(False, f'parameter {name!r} is not declared by '
                                        f'{self.node_name}')
            parameter = self.parameters[name]
            if parameter.descriptor.read_only:
                return SetResult(False, f'Trying to set a read-only parameter: {name}.')
            value = widen(value, parameter.type)
            reason = check_value(name, value, parameter.type, parameter.descriptor)
            if reason:
                return SetResult(False, reason)
            changed.append(dataclasses.replace(parameter, value=value))
        for parameter in changed:
            self.parameters[parameter.name] = parameter
        for callback in self.post_set_callbacks:
            callback(changed)
        return SetResult(True)

    def list(self, prefixes: list[str], depth: int) -> tuple[list[str], list[str]]:
        """
        Return ``(names, prefixes)`` as rclpy's ``list_parameters`` (0 depth: recursive).

        :param prefixes: only names equal to or below one of these (empty: all).
        :param depth: how many dotted levels below the prefixes (0: any).
        """
        def shallow(text: str) -> bool:
            return text.count('.') < depth

        names, found_prefixes = [], []
        for name in self.parameters:
            if prefixes or depth:
                wanted = not prefixes and shallow(name) or any(
                    name == prefix or name.startswith(prefix + '.')
                    and (depth == 0 or shallow(name[len(prefix) + 1:])) for prefix in prefixes)
                if not wanted:
                    continue
            names.append(name)
            prefix = name.rpartition('.')[0]
            if prefix and prefix not in found_prefixes:
                found_prefixes.append(prefix)
        return names, found_prefixes


def descriptor_fields(name: str, declared_type: int, descriptor: Descriptor) -> dict:
    """
    Return the fields of rcl_interfaces/msg/ParameterDescriptor for a declared parameter.

    :return: ``name``, ``type``, ``description``, ``additional_constraints``, ``read_only``
        and, for a bounded number, ``floating_point_range`` or ``integer_range`` as one
        ``(from_value, to_value, step)`` (step 0: any value in the range).
    """
    fields = {'name': name, 'type': declared_type, 'description': descriptor.description,
              'additional_constraints': descriptor.constraints(),
              'read_only': descriptor.read_only}
    bounds = range_of(descriptor, declared_type)
    if bounds is not None:
        key = 'integer_range' if declared_type == INTEGER else 'floating_point_range'
        fields[key] = (bounds[0], bounds[1], 0 if declared_type == INTEGER else 0.0)
    return fields
