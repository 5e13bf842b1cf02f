# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 message types qrl_nav uses, written once as ``.msg`` text.

From ``MSG_DEFINITIONS`` (and ``SERVICE_DEFINITIONS``, rclpy's parameter services) come:
``msg_definition(type_name)``, the concatenated definition rosbag2 stores as an MCAP
``ros2msg`` schema; ``type_hash(type_name)``, the REP 2016 ``RIHS01_`` hash ROS 2 Jazzy
advertises and records; ``parse_fields``, from which ``dds_msgs`` builds the Cyclone DDS
structs. Pure Python: bag code uses it under both backends.
"""

import dataclasses
from hashlib import sha256
import json

MSG_DEFINITIONS: dict[str, str] = {
    'builtin_interfaces/msg/Time': 'int32 sec\nuint32 nanosec',
    'std_msgs/msg/Header': 'builtin_interfaces/msg/Time stamp\nstring frame_id',
    'std_msgs/msg/Bool': 'bool data',
    'std_msgs/msg/MultiArrayDimension': 'string label\nuint32 size\nuint32 stride',
    'std_msgs/msg/MultiArrayLayout':
        'std_msgs/msg/MultiArrayDimension[] dim\nuint32 data_offset',
    'std_msgs/msg/Float32MultiArray': 'std_msgs/msg/MultiArrayLayout layout\nfloat32[] data',
    'rosgraph_msgs/msg/Clock': 'builtin_interfaces/msg/Time clock',
    'geometry_msgs/msg/Vector3': 'float64 x\nfloat64 y\nfloat64 z',
    'geometry_msgs/msg/Point': 'float64 x\nfloat64 y\nfloat64 z',
    # Quaternion's w defaults to 1 in ROS 2, so Quaternion() is the identity rotation.
    'geometry_msgs/msg/Quaternion': 'float64 x\nfloat64 y\nfloat64 z\nfloat64 w 1',
    'geometry_msgs/msg/Pose':
        'geometry_msgs/msg/Point position\ngeometry_msgs/msg/Quaternion orientation',
    'geometry_msgs/msg/PoseWithCovariance':
        'geometry_msgs/msg/Pose pose\nfloat64[36] covariance',
    'geometry_msgs/msg/PoseWithCovarianceStamped':
        'std_msgs/msg/Header header\ngeometry_msgs/msg/PoseWithCovariance pose',
    'geometry_msgs/msg/Twist':
        'geometry_msgs/msg/Vector3 linear\ngeometry_msgs/msg/Vector3 angular',
    'geometry_msgs/msg/TwistStamped': 'std_msgs/msg/Header header\ngeometry_msgs/msg/Twist twist',
    'geometry_msgs/msg/TwistWithCovariance':
        'geometry_msgs/msg/Twist twist\nfloat64[36] covariance',
    'geometry_msgs/msg/Transform':
        'geometry_msgs/msg/Vector3 translation\ngeometry_msgs/msg/Quaternion rotation',
    'geometry_msgs/msg/TransformStamped':
        'std_msgs/msg/Header header\nstring child_frame_id\ngeometry_msgs/msg/Transform transform',
    'tf2_msgs/msg/TFMessage': 'geometry_msgs/msg/TransformStamped[] transforms',
    'nav_msgs/msg/Odometry':
        'std_msgs/msg/Header header\nstring child_frame_id\n'
        'geometry_msgs/msg/PoseWithCovariance pose\ngeometry_msgs/msg/TwistWithCovariance twist',
    # The ROS 2 graph: rmw_cyclonedds publishes one per participant on ros_discovery_info.
    'rmw_dds_common/msg/Gid': 'char[16] data',
    'rmw_dds_common/msg/NodeEntitiesInfo':
        'string<=256 node_namespace\nstring<=256 node_name\n'
        'rmw_dds_common/msg/Gid[] reader_gid_seq\nrmw_dds_common/msg/Gid[] writer_gid_seq',
    'rmw_dds_common/msg/ParticipantEntitiesInfo':
        'rmw_dds_common/msg/Gid gid\nrmw_dds_common/msg/NodeEntitiesInfo[] node_entities_info_seq',
    'sensor_msgs/msg/LaserScan':
        'std_msgs/msg/Header header\nfloat32 angle_min\nfloat32 angle_max\n'
        'float32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\n'
        'float32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities',
    # What a user looks at in RViz or Foxglove: the maze, the goal, the robot's path.
    'builtin_interfaces/msg/Duration': 'int32 sec\nuint32 nanosec',
    'std_msgs/msg/ColorRGBA': 'float32 r\nfloat32 g\nfloat32 b\nfloat32 a',
    'geometry_msgs/msg/PoseStamped': 'std_msgs/msg/Header header\ngeometry_msgs/msg/Pose pose',
    'nav_msgs/msg/Path': 'std_msgs/msg/Header header\ngeometry_msgs/msg/PoseStamped[] poses',
    'nav_msgs/msg/MapMetaData':
        'builtin_interfaces/msg/Time map_load_time\nfloat32 resolution\nuint32 width\n'
        'uint32 height\ngeometry_msgs/msg/Pose origin',
    'nav_msgs/msg/OccupancyGrid':
        'std_msgs/msg/Header header\nnav_msgs/msg/MapMetaData info\nint8[] data',
    'sensor_msgs/msg/CompressedImage': 'std_msgs/msg/Header header\nstring format\nuint8[] data',
    'visualization_msgs/msg/UVCoordinate': 'float32 u\nfloat32 v',
    'visualization_msgs/msg/MeshFile': 'string filename\nuint8[] data',
    'visualization_msgs/msg/Marker':
        'int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n'
        'int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n'
        'int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n'
        'int32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n'
        'std_msgs/msg/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n'
        'geometry_msgs/msg/Pose pose\ngeometry_msgs/msg/Vector3 scale\n'
        'std_msgs/msg/ColorRGBA color\nbuiltin_interfaces/msg/Duration lifetime\n'
        'bool frame_locked\ngeometry_msgs/msg/Point[] points\nstd_msgs/msg/ColorRGBA[] colors\n'
        'string texture_resource\nsensor_msgs/msg/CompressedImage texture\n'
        'visualization_msgs/msg/UVCoordinate[] uv_coordinates\nstring text\n'
        'string mesh_resource\nvisualization_msgs/msg/MeshFile mesh_file\n'
        'bool mesh_use_embedded_materials',
    # Node parameters, as rclpy's parameter services carry them.
    'rcl_interfaces/msg/FloatingPointRange':
        'float64 from_value\nfloat64 to_value\nfloat64 step',
    'rcl_interfaces/msg/IntegerRange': 'int64 from_value\nint64 to_value\nuint64 step',
    'rcl_interfaces/msg/ParameterDescriptor':
        'string name\nuint8 type\nstring description\nstring additional_constraints\n'
        'bool read_only false\nbool dynamic_typing false\n'
        'rcl_interfaces/msg/FloatingPointRange[<=1] floating_point_range\n'
        'rcl_interfaces/msg/IntegerRange[<=1] integer_range',
    'rcl_interfaces/msg/ParameterValue':
        'uint8 type\nbool bool_value\nint64 integer_value\nfloat64 double_value\n'
        'string string_value\nbyte[] byte_array_value\nbool[] bool_array_value\n'
        'int64[] integer_array_value\nfloat64[] double_array_value\n'
        'string[] string_array_value',
    'rcl_interfaces/msg/Parameter': 'string name\nrcl_interfaces/msg/ParameterValue value',
    'rcl_interfaces/msg/SetParametersResult': 'bool successful\nstring reason',
    'rcl_interfaces/msg/ListParametersResult': 'string[] names\nstring[] prefixes',
}

# rclpy's parameter services: (request, response) fields. A service's parts are types of
# their own for hashing and CDR ('rcl_interfaces/srv/ListParameters_Request'); on the wire
# rmw_cyclonedds puts a 16-byte request header in front (see dds_params).
SERVICE_DEFINITIONS: dict[str, tuple[str, str]] = {
    'rcl_interfaces/srv/ListParameters': (
        'string[] prefixes\nuint64 depth', 'rcl_interfaces/msg/ListParametersResult result'),
    'rcl_interfaces/srv/DescribeParameters': (
        'string[] names', 'rcl_interfaces/msg/ParameterDescriptor[] descriptors'),
    'rcl_interfaces/srv/GetParameters': (
        'string[] names', 'rcl_interfaces/msg/ParameterValue[] values'),
    'rcl_interfaces/srv/GetParameterTypes': ('string[] names', 'uint8[] types'),
    'rcl_interfaces/srv/SetParameters': (
        'rcl_interfaces/msg/Parameter[] parameters',
        'rcl_interfaces/msg/SetParametersResult[] results'),
    'rcl_interfaces/srv/SetParametersAtomically': (
        'rcl_interfaces/msg/Parameter[] parameters',
        'rcl_interfaces/msg/SetParametersResult result'),
}
SERVICE_PARTS: dict[str, str] = {
    f'{name}_{part}': text for name, texts in SERVICE_DEFINITIONS.items()
    for part, text in zip(('Request', 'Response'), texts)}

# Short name -> ROS type name, e.g. 'LaserScan' -> 'sensor_msgs/msg/LaserScan'.
TYPE_NAMES = {name.rsplit('/', 1)[1]: name for name in MSG_DEFINITIONS}

# REP 2016 type ids of the primitives; any other field type is a nested message. A .msg
# 'char' is uint8 in the .idl that Jazzy hashes (rosidl_adapter), so it hashes as uint8.
TYPE_IDS = {'int8': 2, 'uint8': 3, 'int16': 4, 'uint16': 5, 'int32': 6, 'uint32': 7,
            'int64': 8, 'uint64': 9, 'float32': 10, 'float64': 11, 'char': 3, 'bool': 15,
            'byte': 16, 'string': 17}
TYPE_ID_NESTED = 1
TYPE_ID_BOUNDED_STRING = 21
TYPE_ID_ARRAY_OFFSET = 48
TYPE_ID_BOUNDED_SEQUENCE_OFFSET = 96
TYPE_ID_SEQUENCE_OFFSET = 144
DEFINITION_SEPARATOR = '=' * 80


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """One field of a ``.msg`` definition."""

    name: str
    base_type: str  # a primitive or a full type name such as 'std_msgs/msg/Header'
    array_size: int | None  # None: a single value; 0: unbounded sequence; N: fixed array
    default: str | None  # the default literal after the name, if any
    string_capacity: int = 0  # N of a bounded 'string<=N' (0: unbounded)
    sequence_bound: int = 0  # N of a bounded sequence 'T[<=N]' (array_size 0)


def definition_text(type_name: str) -> str:
    """
    Return the ``.msg`` text of a message type or of a service's request or response.

    :param type_name: a key of ``MSG_DEFINITIONS`` or ``SERVICE_PARTS``.
    :raises KeyError: for a type qrl_nav does not define.
    """
    return MSG_DEFINITIONS[type_name] if type_name in MSG_DEFINITIONS else SERVICE_PARTS[type_name]


def parse_fields(type_name: str) -> list[FieldSpec]:
    """
    Parse the ``.msg`` text of ``type_name`` into field specs (constants are left out).

    :param type_name: a key of ``MSG_DEFINITIONS`` or ``SERVICE_PARTS``.
    :return: the fields in declaration order.
    """
    fields = []
    for line in definition_text(type_name).splitlines():
        type_token, name, *default = line.split()
        if '=' in name:
            continue  # a constant ('int32 CYLINDER=3'): in the definition, not on the wire
        array_size, bound = None, 0
        if type_token.endswith(']'):
            type_token, size = type_token[:-1].split('[')
            bound = int(size[2:]) if size.startswith('<=') else 0
            array_size = int(size) if size and not bound else 0
        type_token, _, capacity = type_token.partition('<=')
        fields.append(FieldSpec(name, type_token, array_size, default[0] if default else None,
                                int(capacity or 0), bound))
    return fields


def dds_type_name(type_name: str) -> str:
    """
    Return the DDS type name rosidl gives a ROS type.

    :param type_name: e.g. ``'sensor_msgs/msg/LaserScan'``, or a service part such as
        ``'rcl_interfaces/srv/ListParameters_Request'``.
    :return: e.g. ``'sensor_msgs::msg::dds_::LaserScan_'``,
        ``'rcl_interfaces::srv::dds_::ListParameters_Request_'``.
    """
    package, kind, name = type_name.split('/')
    return f'{package}::{kind}::dds_::{name}_'


def type_dependencies(type_name: str, found: dict[str, None] | None = None) -> dict[str, None]:
    """
    Collect the nested type names of a type, depth first in first-use order (rosbag2's).

    :param type_name: e.g. ``'nav_msgs/msg/Odometry'``.
    :param found: names collected so far (used by the recursion).
    :return: the names as the keys of an insertion-ordered dict.
    """
    found = {} if found is None else found
    for spec in parse_fields(type_name):
        if spec.base_type not in TYPE_IDS and spec.base_type not in found:
            found[spec.base_type] = None
            type_dependencies(spec.base_type, found)
    return found


def _short_msg_text(type_name: str) -> str:
    """Return the ``.msg`` text: constants first, ``pkg/Name`` nested names, no defaults."""
    lines = [line for line in definition_text(type_name).splitlines() if '=' in line.split()[1]]
    for spec in parse_fields(type_name):
        base = spec.base_type.replace('/msg/', '/')
        if spec.string_capacity:
            base += f'<={spec.string_capacity}'
        size = f'<={spec.sequence_bound}' if spec.sequence_bound else spec.array_size or ''
        suffix = '' if spec.array_size is None else f'[{size}]'
        lines.append(f'{base}{suffix} {spec.name}')
    return '\n'.join(lines) + '\n'


def msg_definition(type_name: str) -> str:
    """
    Return the full concatenated message definition, as rosbag2 writes MCAP schemas.

    :param type_name: e.g. ``'nav_msgs/msg/Odometry'``.
    :return: the type's text, then each dependency after an ``MSG: pkg/Name`` separator.
    """
    parts = [_short_msg_text(type_name)]
    for dependency in type_dependencies(type_name):
        short_name = dependency.replace('/msg/', '/')
        parts.append(f'{DEFINITION_SEPARATOR}\nMSG: {short_name}\n{_short_msg_text(dependency)}')
    return ''.join(parts)


def _hash_field(spec: FieldSpec) -> dict:
    """Return one field of a REP 2016 type description."""
    nested = spec.base_type not in TYPE_IDS
    type_id = TYPE_ID_NESTED if nested else TYPE_IDS[spec.base_type]
    if spec.string_capacity:
        type_id = TYPE_ID_BOUNDED_STRING
    if spec.array_size:
        type_id += TYPE_ID_ARRAY_OFFSET
    elif spec.sequence_bound:
        type_id += TYPE_ID_BOUNDED_SEQUENCE_OFFSET
    elif spec.array_size == 0:
        type_id += TYPE_ID_SEQUENCE_OFFSET
    return {'name': spec.name, 'type': {
        'type_id': type_id, 'capacity': spec.array_size or spec.sequence_bound,
        'string_capacity': spec.string_capacity,
        'nested_type_name': spec.base_type if nested else ''}}


def _hash_struct(type_name: str) -> dict:
    return {'type_name': type_name, 'fields': [_hash_field(s) for s in parse_fields(type_name)]}


def type_hash(type_name: str) -> str:
    """
    Return the REP 2016 type hash (``RIHS01_<sha256 hex>``) of a ROS type.

    :param type_name: e.g. ``'geometry_msgs/msg/Twist'``.
    :return: the hash string ROS 2 Jazzy puts in USER_DATA and in bag metadata.
    """
    description = {
        'type_description': _hash_struct(type_name),
        'referenced_type_descriptions': [
            _hash_struct(name) for name in sorted(type_dependencies(type_name))],
    }
    # REP 2016 hashes Python's default json.dumps text (', ' and ': ' separators).
    return 'RIHS01_' + sha256(json.dumps(description).encode()).hexdigest()


