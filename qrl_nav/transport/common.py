# SPDX-License-Identifier: Apache-2.0
"""What both backends share: QoS choices, the shutdown exception, time conversions."""

import dataclasses


@dataclasses.dataclass(frozen=True)
class QosSpec:
    """A backend-neutral QoS: each backend maps it to its own profile."""

    name: str
    reliable: bool
    depth: int


# rclpy's qos_profile_sensor_data and QoSProfile(depth=10), as ROS 2 nodes use them.
SENSOR_QOS = QosSpec('sensor', reliable=False, depth=5)
RELIABLE_QOS = QosSpec('reliable', reliable=True, depth=10)


class ExternalShutdownException(Exception):
    """Raised by ``spin`` when the process was asked to stop (SIGINT, SIGTERM, shutdown)."""


def qos_spec(qos) -> QosSpec:
    """
    Accept a ``QosSpec``, a history depth (reliable, like rclpy's int shorthand) or a name.

    :param qos: ``SENSOR_QOS``, ``RELIABLE_QOS``, an int depth, ``'sensor'`` or ``'reliable'``.
    :return: the spec.
    """
    if isinstance(qos, QosSpec):
        return qos
    if isinstance(qos, int) and not isinstance(qos, bool) and qos > 0:
        return QosSpec('reliable', reliable=True, depth=qos)
    if qos in ('sensor', 'reliable'):
        return SENSOR_QOS if qos == 'sensor' else RELIABLE_QOS
    raise ValueError(f"qos must be SENSOR_QOS, RELIABLE_QOS, a depth > 0, 'sensor' or "
                     f"'reliable', got {qos!r}")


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
