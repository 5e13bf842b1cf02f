# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Message classes of the backend in use, under ROS 2's names: ``msgs.LaserScan``, ...

Under rclpy these are the real classes (``sensor_msgs.msg.LaserScan``); under DDS the
structs of ``dds_msgs``. Both construct by keyword with ROS defaults and have ROS 2's
field names. Looking a name up fixes the backend (see ``qrl_nav.transport``).

Names: Bool, Clock, Float32MultiArray, Header, LaserScan, MultiArrayDimension,
MultiArrayLayout, Odometry, Point, Pose, PoseWithCovariance, PoseWithCovarianceStamped,
Quaternion, TFMessage, Time, Transform, TransformStamped, Twist, TwistStamped,
TwistWithCovariance, Vector3.
"""

from qrl_nav.transport.backend import backend_module
from qrl_nav.transport.msg_defs import TYPE_NAMES


def by_type_name(type_name: str):
    """
    Return the backend's class for a ROS type name.

    :param type_name: e.g. ``'sensor_msgs/msg/LaserScan'`` (``'sensor_msgs/LaserScan'`` too).
    :return: the message class.
    :raises KeyError: for a type qrl_nav does not define.
    """
    if type_name.count('/') == 1:
        type_name = type_name.replace('/', '/msg/')
    return backend_module().message_class(type_name)


def __getattr__(name: str):
    if name not in TYPE_NAMES:
        raise AttributeError(f'qrl_nav.transport.msgs has no message {name!r}')
    return by_type_name(TYPE_NAMES[name])


def __dir__():
    return sorted([*globals(), *TYPE_NAMES])
