# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""What both backends share: QoS choices, the shutdown exception, signals, time."""

import dataclasses


@dataclasses.dataclass(frozen=True)
class QosSpec:
    """A backend-neutral QoS: each backend maps it to its own profile."""

    name: str
    reliable: bool
    depth: int
    transient_local: bool = False  # late joiners get the last ``depth`` samples


# rclpy's qos_profile_sensor_data and QoSProfile(depth=10), as ROS 2 nodes use them; and
# the latched profile of /tf_static and /map (tf2's static broadcaster, nav2's map_server).
SENSOR_QOS = QosSpec('sensor', reliable=False, depth=5)
RELIABLE_QOS = QosSpec('reliable', reliable=True, depth=10)
LATCHED_QOS = QosSpec('latched', reliable=True, depth=1, transient_local=True)
_NAMED_QOS = {spec.name: spec for spec in (SENSOR_QOS, RELIABLE_QOS, LATCHED_QOS)}


class ExternalShutdownException(Exception):
    """Raised by ``spin`` when the process was asked to stop (SIGINT, SIGTERM, shutdown)."""


def qos_spec(qos) -> QosSpec:
    """
    Accept a ``QosSpec``, a history depth (reliable, like rclpy's int shorthand) or a name.

    :param qos: ``SENSOR_QOS``, ``RELIABLE_QOS``, ``LATCHED_QOS``, an int depth, or the
        name of one of them (``'sensor'``, ``'reliable'``, ``'latched'``).
    :return: the spec.
    """
    if isinstance(qos, QosSpec):
        return qos
    if isinstance(qos, int) and not isinstance(qos, bool) and qos > 0:
        return QosSpec('reliable', reliable=True, depth=qos)
    if isinstance(qos, str) and qos in _NAMED_QOS:
        return _NAMED_QOS[qos]
    raise ValueError(f'qos must be a QosSpec, a depth > 0 or one of {sorted(_NAMED_QOS)}, '
                     f'got {qos!r}')


def time_to_ns(stamp) -> int:
    """
    Return a ``builtin_interfaces/Time`` (either backend's class) as integer nanoseconds.

    :param stamp: any object with ``sec`` and ``nanosec``.
    :return: ``sec * 10**9 + nanosec``.
    """
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_time(ns: int, time_type):
    """
    Build a ``builtin_interfaces/Time`` of class ``time_type`` from nanoseconds.

    :param ns: nanoseconds since the epoch (or sim-time zero); may be negative.
    :param time_type: the backend's Time class.
    :return: the stamp, with ``0 <= nanosec < 10**9`` as ROS requires.
    """
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return time_type(sec=sec, nanosec=nanosec)
