# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
CDR bytes, definitions and type hashes of every message type against rosbags (Jazzy).

The parts of rclpy's parameter services (``SERVICE_PARTS``) are registered with rosbags
from their ``.msg`` text; their hashes are also pinned to what Jazzy itself announces.
"""

import array
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from qrl_nav.transport import dds, dds_msgs
from qrl_nav.transport.encode import encode
from qrl_nav.transport.msg_defs import (
    MSG_DEFINITIONS,
    SERVICE_PARTS,
    definition_text,
    msg_definition,
    parse_fields,
    type_dependencies,
    type_hash,
)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
for _name in SERVICE_PARTS:  # rosbags would file them under 'rcl_interfaces/srv/msg/...'
    (_fields,) = get_types_from_msg(definition_text(_name), _name).values()
    TYPESTORE.register({_name: _fields})
TYPE_NAMES = sorted(MSG_DEFINITIONS)
SERVICE_NAMES = sorted(SERVICE_PARTS)
NUMPY_DTYPES = {'float32': np.float32, 'float64': np.float64, 'int32': np.int32,
                'uint32': np.uint32, 'uint8': np.uint8, 'char': np.uint8, 'int8': np.int8,
                'byte': np.uint8, 'int64': np.int64, 'uint64': np.uint64, 'bool': np.bool_}
ROS_SHARE = Path('/opt/ros/jazzy/share')

# Jazzy's hashes as `ros2 topic info -v` prints them (also rosbags' values).
KNOWN_HASHES = {
    'geometry_msgs/msg/Twist':
        'RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a',
    'sensor_msgs/msg/LaserScan':
        'RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828',
    'std_msgs/msg/Bool':
        'RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9',
    # rosbags hashes a .msg 'char' as char (13), Jazzy as the uint8 of its .idl (3)
    'rmw_dds_common/msg/Gid':
        'RIHS01_ab6f21cfbb0a6dbb837161e1110c2051a2850ed9f9c53944d7115d9bcebedf71',
    'rmw_dds_common/msg/ParticipantEntitiesInfo':
        'RIHS01_91a0593bacdcc50ea9bdcf849a938b128412cc1ea821245c663bcd26f83c295e',
    # in the USER_DATA of an rclpy node's list_parameters endpoints (rmw_cyclonedds, Jazzy)
    'rcl_interfaces/srv/ListParameters_Request':
        'RIHS01_a1b0b5d6b967a5b8ac5bc8563c3ea678f349e312a6a4967227c5a96bc5ce38df',
    'rcl_interfaces/srv/ListParameters_Response':
        'RIHS01_31b937b82de3612426be79f231e386259f97e8dc843e3f2845288b4bfa296bdd',
}


def primitive_value(base_type: str, counter) -> object:
    """Return a non-trivial value, exact in float32, negative where the type allows."""
    k = next(counter)
    if base_type == 'string':
        return 'frame_ü' + 'x' * (k % 3)  # odd byte lengths exercise the alignment padding
    if base_type == 'bool':
        return k % 2 == 1
    if base_type.startswith('float'):
        return -1.5 * k + 0.25 if k % 2 else float(k) + 0.125
    if base_type == 'byte':
        return (37 * k) % 128  # rosbags reads a byte as int8, qrl_nav as uint8
    if base_type in ('char', 'uint8'):
        return (37 * k) % 256
    if base_type.startswith('uint'):
        return 1_000_000 + k
    return -k - 7


def sample_fields(type_name: str, counter) -> dict:
    """Return nested plain values (dicts and lists) for every field of a type."""
    values = {}
    for spec in parse_fields(type_name):
        def one(spec=spec):
            if spec.base_type in MSG_DEFINITIONS:
                return sample_fields(spec.base_type, counter)
            return primitive_value(spec.base_type, counter)
        if spec.array_size is None:
            values[spec.name] = one()
        else:
            length = spec.array_size or spec.sequence_bound or 1 + next(counter) % 3
            values[spec.name] = [one() for _ in range(length)]
    return values


def build(type_name: str, values: dict, for_rosbags: bool, struct=None, **header):
    """Build a dds_msgs struct (or ``struct``) or a rosbags message from plain values."""
    kwargs = dict(header)
    for spec in parse_fields(type_name):
        value = values[spec.name]
        nested = spec.base_type in MSG_DEFINITIONS
        if nested and spec.array_size is None:
            value = build(spec.base_type, value, for_rosbags)
        elif nested:
            value = [build(spec.base_type, item, for_rosbags) for item in value]
        elif spec.array_size is not None and for_rosbags and spec.base_type != 'string':
            value = np.array(value, dtype=NUMPY_DTYPES[spec.base_type])
        kwargs[spec.name] = value
    if struct is not None:
        return struct(**kwargs)
    classes = TYPESTORE.types if for_rosbags else dds_msgs.STRUCTS
    return classes[type_name](**kwargs)


def to_plain(msg) -> object:
    """Return a message of either library as nested dicts and lists, for comparison."""
    if hasattr(msg, '__dataclass_fields__'):
        # rosbags lists constants (Marker.CYLINDER) among the fields: upper case, no data
        return {name: to_plain(getattr(msg, name)) for name in msg.__dataclass_fields__
                if name != '__msgtype__' and not name.isupper()}
    if isinstance(msg, (list, tuple, np.ndarray, bytes)):  # uint8 arrays may come as bytes
        return [to_plain(item) for item in msg]
    return msg.item() if isinstance(msg, np.generic) else msg


@pytest.mark.parametrize('type_name', TYPE_NAMES)
def test_cdr_bytes_equal_rosbags(type_name):
    values = sample_fields(type_name, itertools.count(1))
    ours = dds.serialize(build(type_name, values, for_rosbags=False))
    theirs = bytes(TYPESTORE.serialize_cdr(build(type_name, values, for_rosbags=True),
                                           type_name))
    assert ours[:4] == b'\x00\x01\x00\x00'  # CDR little endian, as rmw_cyclonedds writes
    assert ours.hex() == theirs.hex()


@pytest.mark.parametrize('type_name', SERVICE_NAMES)
def test_service_wire_bytes_are_the_header_then_rosbags_bytes(type_name):
    """rmw_cyclonedds writes a request or reply as its 16-byte header, then the message."""
    values = sample_fields(type_name, itertools.count(3))
    struct = dds_msgs.service_struct(type_name)
    wire = dds.serialize(build(type_name, values, for_rosbags=False, struct=struct,
                               client_guid=0x0102030405060708, sequence_number=-9))
    theirs = bytes(TYPESTORE.serialize_cdr(build(type_name, values, for_rosbags=True),
                                           type_name))
    package, _, name = type_name.split('/')
    assert struct.__idl_typename__ == f'{package}::srv::dds_::{name}_'
    assert wire[:4] == theirs[:4] == b'\x00\x01\x00\x00'
    assert wire[4:20] == (bytes.fromhex('0807060504030201')
                          + (-9).to_bytes(8, 'little', signed=True))
    assert wire[20:].hex() == theirs[4:].hex()
    back = dds.deserialize(wire, struct)
    assert (back.client_guid, back.sequence_number) == (0x0102030405060708, -9)
    assert {key: value for key, value in to_plain(back).items()
            if key not in ('client_guid', 'sequence_number')} == values


@pytest.mark.parametrize('type_name', TYPE_NAMES)
def test_cdr_round_trip_both_directions(type_name):
    values = sample_fields(type_name, itertools.count(5))
    theirs = bytes(TYPESTORE.serialize_cdr(build(type_name, values, for_rosbags=True),
                                           type_name))
    ours = dds.deserialize(theirs, dds_msgs.STRUCTS[type_name])
    assert to_plain(ours) == values
    decoded_by_rosbags = TYPESTORE.deserialize_cdr(dds.serialize(ours), type_name)
    assert to_plain(decoded_by_rosbags) == values


@pytest.mark.parametrize('type_name', TYPE_NAMES)
def test_definition_and_hash_equal_rosbags(type_name):
    assert msg_definition(type_name) == TYPESTORE.generate_msgdef(type_name, ros_version=2)[0]
    uses_char = any(spec.base_type == 'char' for spec in parse_fields(type_name)) or any(
        spec.base_type == 'char' for name in type_dependencies(type_name)
        for spec in parse_fields(name))
    if not uses_char:  # those are pinned to Jazzy's hashes in KNOWN_HASHES
        assert type_hash(type_name) == TYPESTORE.hash_rihs01(type_name)


@pytest.mark.parametrize('type_name', SERVICE_NAMES)
def test_service_hashes_equal_rosbags(type_name):
    assert type_hash(type_name) == TYPESTORE.hash_rihs01(type_name)


@pytest.mark.skipif(not ROS_SHARE.is_dir(),
                    reason='ROS 2 Jazzy is not installed at /opt/ros/jazzy')
@pytest.mark.parametrize('type_name', TYPE_NAMES + SERVICE_NAMES)
def test_hashes_equal_the_installed_jazzy(type_name):
    """Every hash against the type descriptions a Jazzy install ships (``<pkg>/*.json``)."""
    package, kind, name = type_name.split('/')
    stem = name.rsplit('_', 1)[0] if kind == 'srv' else name
    description = ROS_SHARE / package / kind / f'{stem}.json'
    if not description.is_file():
        pytest.skip(f'{description} is not in this install (rmw_dds_common ships none)')
    hashes = {entry['type_name']: entry['hash_string']
              for entry in json.loads(description.read_text())['type_hashes']}
    assert type_hash(type_name) == hashes[type_name]


@pytest.mark.parametrize('type_name', sorted(KNOWN_HASHES))
def test_type_hash_known_values(type_name):
    assert type_hash(type_name) == KNOWN_HASHES[type_name]


def test_defaults_like_rclpy():
    assert dds_msgs.Quaternion().w == 1.0
    assert dds_msgs.PoseWithCovariance().covariance == [0.0] * 36
    assert dds_msgs.LaserScan().ranges == []
    assert dds_msgs.STRUCTS['sensor_msgs/msg/LaserScan'].__idl_typename__ == (
        'sensor_msgs::msg::dds_::LaserScan_')


def test_numpy_sequences_become_lists():
    scan = dds_msgs.LaserScan(ranges=np.array([1.0, np.inf], dtype=np.float32))
    reference = dds_msgs.LaserScan(ranges=[1.0, float('inf')])
    assert dds.serialize(scan) == dds.serialize(reference)


@pytest.mark.parametrize('type_name', TYPE_NAMES)
def test_encode_equals_cyclonedds_serialize(type_name):
    """The generated encoder against cyclonedds' own field-by-field serialiser."""
    for start in (1, 5, 9):
        values = sample_fields(type_name, itertools.count(start))
        msg = build(type_name, values, for_rosbags=False)
        assert encode(msg) == msg.serialize(use_version_2=False)
    default = dds_msgs.STRUCTS[type_name]()
    assert encode(default) == dds_msgs.to_lists(default).serialize(use_version_2=False)


def test_encode_takes_numpy_and_array_floats_as_cyclonedds_takes_their_lists():
    ranges = np.array([0.1, 1e-3, np.inf, -np.inf, np.nan, 3.4e38], dtype=np.float64)
    for values in (ranges, ranges.astype(np.float32), ranges[::2], ranges[:0]):
        scan = dds_msgs.LaserScan(ranges=values, intensities=values[:1])
        reference = dds_msgs.LaserScan(ranges=values.tolist(), intensities=values[:1].tolist())
        assert encode(scan) == reference.serialize(use_version_2=False)
    as_array = dds_msgs.LaserScan(ranges=array.array('f', ranges.astype(np.float32).tobytes()))
    assert encode(as_array) == dds_msgs.LaserScan(ranges=ranges.astype(np.float32).tolist()
                                                  ).serialize(use_version_2=False)
    covariance = np.arange(36, dtype=np.float64)
    odom = dds_msgs.Odometry(pose=dds_msgs.PoseWithCovariance(covariance=covariance))
    assert encode(odom) == dds_msgs.to_lists(odom).serialize(use_version_2=False)


@pytest.mark.parametrize('msg, error, words', [
    (dds_msgs.LaserScan(ranges=np.array([1e39])), OverflowError, 'ranges'),
    (dds_msgs.LaserScan(ranges=[1e39]), OverflowError, 'float'),
    (dds_msgs.LaserScan(ranges=np.zeros((2, 2))), ValueError, 'ranges: expected a 1-D'),
    (dds_msgs.PoseWithCovariance(covariance=[0.0] * 35), ValueError,
     'covariance: a fixed array of 36 elements, got 35'),
    (dds_msgs.Header(frame_id=3), TypeError, 'frame_id: expected a str, got int'),
    (dds_msgs.NodeEntitiesInfo(node_name='n' * 257), ValueError, 'node_name: 257 characters'),
    (dds_msgs.STRUCTS['rcl_interfaces/msg/ParameterDescriptor'](
        integer_range=[dds_msgs.STRUCTS['rcl_interfaces/msg/IntegerRange']()] * 2),
     ValueError, 'integer_range: 2 elements, over its bound of 1'),
])
def test_encode_names_the_field_that_does_not_fit(msg, error, words):
    with pytest.raises(error, match=words):
        encode(msg)
