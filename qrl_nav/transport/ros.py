# SPDX-License-Identifier: Apache-2.0
"""
The rclpy backend (ROS 2 Jazzy): a thin map from ``qrl_nav.transport`` onto rclpy.

rclpy parses ``--ros-args`` and parameter files itself and, since Iron, installs SIGINT
and SIGTERM handlers in ``rclpy.init``; ``spin`` then raises rclpy's
``ExternalShutdownException``, re-raised here as the transport's own class.
"""

import importlib
from types import SimpleNamespace

import rclpy
from rclpy.executors import ExternalShutdownException as RclpyExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message

from qrl_nav.transport import common
from qrl_nav.transport.msgs import TYPE_NAMES


def init(args: list[str] | None = None) -> None:
    if not rclpy.ok():
        rclpy.init(args=args)


def ok() -> bool:
    return rclpy.ok()


def shutdown() -> None:
    rclpy.shutdown()


def try_shutdown() -> None:
    rclpy.try_shutdown()


def make_node(name: str, **kwargs) -> Node:
    init()
    return Node(name, **kwargs)


def spin(node: Node) -> None:
    try:
        rclpy.spin(node)
    except RclpyExternalShutdownException as error:
        raise common.ExternalShutdownException() from error


def spin_once(node: Node, timeout_sec: float | None = None) -> None:
    try:
        rclpy.spin_once(node, timeout_sec=timeout_sec)
    except RclpyExternalShutdownException as error:
        raise common.ExternalShutdownException() from error


def serialize(msg) -> bytes:
    """Return CDR bytes with the encapsulation header (what rosbag2 stores)."""
    return serialize_message(msg)


def deserialize(data: bytes, msg_type):
    return deserialize_message(bytes(data), msg_type)


def qos_profile(qos) -> QoSProfile:
    """Map a transport QoS to rclpy's: sensor data, or reliable keep-last depth."""
    spec = common.qos_spec(qos)
    if spec == common.SENSOR_QOS:
        return qos_profile_sensor_data
    reliability = ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(depth=spec.depth, reliability=reliability)


def message_class(type_name: str):
    """Import the rclpy class of ``'sensor_msgs/msg/LaserScan'``-style names."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def messages() -> SimpleNamespace:
    return SimpleNamespace(**{name: message_class(full) for name, full in TYPE_NAMES.items()})
