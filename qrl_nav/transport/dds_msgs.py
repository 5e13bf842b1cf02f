# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``msg_defs`` types as Cyclone DDS structs, wire-compatible with rmw_cyclonedds.

Each class is named ``<pkg>::msg::dds_::<Name>_`` like rosidl's DDS typesupport, is
``@final`` (plain CDR in XCDR1, no DHEADER) and unkeyed, and constructs like rclpy's
messages, by keyword with ROS defaults (``Twist()``, ``LaserScan(ranges=[...])``).
Sequence and array fields hold plain lists (the serializer rejects numpy arrays).
``service_struct`` builds the request and response structs of rclpy's parameter services.
"""

import copy
import dataclasses
import functools

from cyclonedds.idl import IdlMeta, IdlStruct
from cyclonedds.idl import types as idl_types

from qrl_nav.transport.msg_defs import (
    MSG_DEFINITIONS,
    FieldSpec,
    dds_type_name,
    definition_text,
    parse_fields,
)

# ROS primitive -> (IDL annotation, Python default).
PRIMITIVES = {
    'bool': (bool, False), 'byte': (idl_types.byte, 0), 'char': (idl_types.uint8, 0),
    'int8': (idl_types.int8, 0), 'uint8': (idl_types.uint8, 0),
    'int16': (idl_types.int16, 0), 'uint16': (idl_types.uint16, 0),
    'int32': (idl_types.int32, 0), 'uint32': (idl_types.uint32, 0),
    'int64': (idl_types.int64, 0), 'uint64': (idl_types.uint64, 0),
    'float32': (idl_types.float32, 0.0), 'float64': (idl_types.float64, 0.0),
    'string': (str, ''),
}

STRUCTS: dict[str, type[IdlStruct]] = {}


def _field_type_and_default(spec: FieldSpec):
    """Return the IDL annotation and a dataclass field with rclpy's default for one spec."""
    if spec.base_type in PRIMITIVES:
        annotation, zero = PRIMITIVES[spec.base_type]
        if spec.string_capacity:
            annotation = idl_types.bounded_str[spec.string_capacity]
        if spec.default is not None:
            zero = _literal(spec.default, zero)
        if spec.array_size is None:
            return annotation, dataclasses.field(default=zero)
        element_factory = functools.partial(copy.copy, zero)
    else:
        annotation = element_factory = STRUCTS[spec.base_type]
        if spec.array_size is None:
            return annotation, dataclasses.field(default_factory=element_factory)
    if spec.array_size == 0:
        sequence = (idl_types.sequence[annotation, spec.sequence_bound] if spec.sequence_bound
                    else idl_types.sequence[annotation])
        return sequence, dataclasses.field(default_factory=list)
    factory = functools.partial(_filled_list, element_factory, spec.array_size)
    return idl_types.array[annotation, spec.array_size], dataclasses.field(default_factory=factory)


def _filled_list(element_factory, size: int) -> list:
    return [element_factory() for _ in range(size)]


def _literal(text: str, zero):
    """Parse a ``.msg`` default literal as the type of ``zero`` ('false' is False)."""
    if isinstance(zero, bool):
        if text.lower() not in ('true', 'false'):
            raise ValueError(f'bool default must be true or false, got {text!r}')
        return text.lower() == 'true'
    return type(zero)(text)


def _make_struct(type_name: str, header: tuple = ()) -> type[IdlStruct]:
    """
    Build the ``@final`` unkeyed ``IdlStruct`` dataclass of one ROS type.

    :param type_name: a message type, or a service part (see ``service_struct``).
    :param header: ``(field name, IDL type)`` pairs that go before the type's own fields.
    """
    class_name = type_name.rsplit('/', 1)[1]
    namespace = IdlMeta.__prepare__(class_name, (IdlStruct,), typename=dds_type_name(type_name))
    namespace['__module__'] = __name__
    namespace['__qualname__'] = class_name
    namespace['__doc__'] = f'``{type_name}``:\n\n' + definition_text(type_name)
    namespace['__idl_annotations__']['extensibility'] = 'final'
    for name, annotation in header:
        namespace['__annotations__'][name] = annotation
        namespace[name] = dataclasses.field(default=0)
    for spec in parse_fields(type_name):
        annotation, field = _field_type_and_default(spec)
        namespace['__annotations__'][spec.name] = annotation
        namespace[spec.name] = field
    struct = dataclasses.dataclass(IdlMeta(class_name, (IdlStruct,), namespace))
    struct.ros_type_name = type_name  # not annotated, so neither a field nor on the wire
    return struct


def _build(type_name: str) -> None:
    """Build a struct after its nested types: its field annotations refer to their classes."""
    if type_name not in STRUCTS:
        for spec in parse_fields(type_name):
            if spec.base_type in MSG_DEFINITIONS:
                _build(spec.base_type)
        STRUCTS[type_name] = _make_struct(type_name)


for _type_name in MSG_DEFINITIONS:
    _build(_type_name)

def to_lists(msg: IdlStruct) -> IdlStruct:
    """Turn numpy arrays (and tuples, array.array) in ``msg`` into lists, in place."""
    for field in dataclasses.fields(msg):
        value = getattr(msg, field.name)
        if isinstance(value, IdlStruct):
            to_lists(value)
        elif hasattr(value, 'tolist'):
            setattr(msg, field.name, value.tolist())
        elif isinstance(value, tuple):
            setattr(msg, field.name, list(value))
        elif isinstance(value, list) and value and isinstance(value[0], IdlStruct):
            for item in value:
                to_lists(item)
    return msg


# rmw_cyclonedds's cdds_request_header_t: the client's writer handle and a sequence number.
REQUEST_HEADER = (('client_guid', idl_types.uint64), ('sequence_number', idl_types.int64))


@functools.cache
def service_struct(type_name: str) -> type[IdlStruct]:
    """
    Return the wire struct of a service's request or response, as rmw_cyclonedds writes it.

    :param type_name: e.g. ``'rcl_interfaces/srv/ListParameters_Request'``.
    :return: the struct ``<pkg>::srv::dds_::<Name>_Request_``: ``client_guid`` and
        ``sequence_number`` (the request header), then the request's own fields.
    """
    struct = _make_struct(type_name, REQUEST_HEADER)
    struct.ros_type_name = type_name
    return struct


Time = STRUCTS['builtin_interfaces/msg/Time']
Header = STRUCTS['std_msgs/msg/Header']
Bool = STRUCTS['std_msgs/msg/Bool']
MultiArrayDimension = STRUCTS['std_msgs/msg/MultiArrayDimension']
MultiArrayLayout = STRUCTS['std_msgs/msg/MultiArrayLayout']
Float32MultiArray = STRUCTS['std_msgs/msg/Float32MultiArray']
Clock = STRUCTS['rosgraph_msgs/msg/Clock']
Vector3 = STRUCTS['geometry_msgs/msg/Vector3']
Point = STRUCTS['geometry_msgs/msg/Point']
Quaternion = STRUCTS['geometry_msgs/msg/Quaternion']
Pose = STRUCTS['geometry_msgs/msg/Pose']
PoseWithCovariance = STRUCTS['geometry_msgs/msg/PoseWithCovariance']
PoseWithCovarianceStamped = STRUCTS['geometry_msgs/msg/PoseWithCovarianceStamped']
Twist = STRUCTS['geometry_msgs/msg/Twist']
TwistStamped = STRUCTS['geometry_msgs/msg/TwistStamped']
TwistWithCovariance = STRUCTS['geometry_msgs/msg/TwistWithCovariance']
Transform = STRUCTS['geometry_msgs/msg/Transform']
TransformStamped = STRUCTS['geometry_msgs/msg/TransformStamped']
TFMessage = STRUCTS['tf2_msgs/msg/TFMessage']
Odometry = STRUCTS['nav_msgs/msg/Odometry']
LaserScan = STRUCTS['sensor_msgs/msg/LaserScan']
Gid = STRUCTS['rmw_dds_common/msg/Gid']
NodeEntitiesInfo = STRUCTS['rmw_dds_common/msg/NodeEntitiesInfo']
ParticipantEntitiesInfo = STRUCTS['rmw_dds_common/msg/ParticipantEntitiesInfo']
