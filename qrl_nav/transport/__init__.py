# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
How nodes talk: rclpy where ROS 2 is installed, else ROS-2-compatible Cyclone DDS.

Node code is the same under both backends::

    from qrl_nav import transport

    def main(args=None):
        transport.init(args)            # picks the backend, reads --ros-args
        node = MyNode()                 # a transport.Node subclass
        try:
            transport.spin(node)
        except (KeyboardInterrupt, transport.ExternalShutdownException):
            pass
        finally:
            node.destroy_node()
            transport.try_shutdown()

The backend is, in order: ``init``'s ``backend`` argument, ``QRL_NAV_TRANSPORT``
(``'rclpy'`` or ``'dds'``), else rclpy if importable, else dds
(:mod:`~qrl_nav.transport.backend`). It is fixed by the first thing that needs it
(``init``, a ``Node``, ``msgs.X``, ``serialize``); choosing another one later is an
error, so call ``init`` first.
"""

from collections.abc import Callable

from qrl_nav.transport import msgs
from qrl_nav.transport.backend import BACKENDS, backend_module, backend_name
from qrl_nav.transport.common import (
    LATCHED_QOS,
    RELIABLE_QOS,
    SENSOR_QOS,
    ExternalShutdownException,
    QosSpec,
    time_to_ns,
)
from qrl_nav.transport.common import ns_to_time as _ns_to_time
from qrl_nav.transport.parameters import Descriptor
from qrl_nav.transport.receive import MAX_MESSAGE_BYTES

__all__ = [
    'BACKENDS', 'Descriptor', 'ExternalShutdownException', 'LATCHED_QOS', 'MAX_MESSAGE_BYTES',
    'Node', 'QosSpec', 'RELIABLE_QOS', 'SENSOR_QOS', 'backend_module', 'backend_name',
    'deserialize', 'init', 'msgs', 'ns_to_time', 'ok', 'remove_ros_args', 'ros_type_name',
    'serialize', 'shutdown', 'spin', 'spin_once', 'time_to_ns', 'try_shutdown', 'wait_for_acks',
]


def init(args: list[str] | None = None, backend: str | None = None) -> None:
    """
    Choose the backend and initialise it (rclpy.init, or the DDS argument parser).

    :param args: the command line; ``sys.argv`` when None. ``--ros-args`` in it is read.
    :param backend: ``'rclpy'`` or ``'dds'``; None: ``QRL_NAV_TRANSPORT``, else by import.
    """
    backend_module(backend).init(args)


def remove_ros_args(args: list[str]) -> list[str]:
    """
    Return ``args`` without its ``--ros-args ... [--]`` sections (rclpy's helper of the name).

    :param args: a command line such as ``sys.argv``.
    :return: the words a node's own argparse should see.
    """
    kept, in_ros_args = [], False
    for word in args:
        if word == '--ros-args':
            in_ros_args = True
        elif in_ros_args and word == '--':
            in_ros_args = False
        elif not in_ros_args:
            kept.append(word)
    return kept


def ok() -> bool:
    return backend_module().ok()


def shutdown() -> None:
    backend_module().shutdown()


def try_shutdown() -> None:
    backend_module().try_shutdown()


def spin(node: 'Node') -> None:
    """Run the node's callbacks until shutdown (raises ``ExternalShutdownException``)."""
    backend_module().spin(node.impl)


def spin_once(node: 'Node', timeout_sec: float | None = None) -> None:
    backend_module().spin_once(node.impl, timeout_sec)


def serialize(msg) -> bytes:
    """Return CDR bytes with the encapsulation header, as ROS 2 and rosbag2 store them."""
    return backend_module().serialize(msg)


def deserialize(data: bytes, msg_type):
    return backend_module().deserialize(data, msg_type)


def wait_for_acks(publisher, timeout_s: float) -> bool:
    """
    Wait until every reliable subscriber acknowledged what ``publisher`` sent (a last word).

    :param publisher: from ``Node.create_publisher``.
    :param timeout_s: the longest wait.
    :return: whether all were acknowledged in time.
    """
    return backend_module().wait_for_acks(publisher, timeout_s)


def ns_to_time(ns: int):
    """Return a ``builtin_interfaces/Time`` of the backend's class for ``ns`` nanoseconds."""
    return _ns_to_time(ns, msgs.Time)


def ros_type_name(msg_type) -> str:
    """
    Return the ROS name of a message class of either backend.

    :param msg_type: e.g. ``msgs.LaserScan``.
    :return: e.g. ``'sensor_msgs/msg/LaserScan'``.
    """
    if hasattr(msg_type, 'ros_type_name'):  # dds_msgs classes carry it
        return msg_type.ros_type_name
    package = msg_type.__module__.split('.')[0]  # rclpy classes live in <pkg>.msg._<name>
    return f'{package}/msg/{msg_type.__name__}'


class Node:
    """
    The rclpy-shaped node surface, forwarded to the backend's node (``self.impl``).

    Subclass it like ``rclpy.node.Node``; only the methods below exist under both backends.
    """

    def __init__(self, node_name: str, **kwargs):
        self.impl = backend_module().make_node(node_name, **kwargs)

    def get_name(self) -> str:
        return self.impl.get_name()

    def declare_parameter(self, name: str, value, descriptor: Descriptor | None = None):
        """
        Declare a parameter once, with its default and what ``ros2 param describe`` says.

        An integer given for a float parameter widens to a float (both backends).

        :param name: e.g. ``'max_range_m'``, ``'ddpg.gamma'``.
        :param value: the default; its type is the parameter's type.
        :param descriptor: description, range, choices, read-only.
        :return: the parameter (``.value``: the command line's value, else the default).
        :raises ConfigError: for a value of another type or one the descriptor refuses.
        """
        return backend_module().declare_parameter(self.impl, name, value,
                                                  descriptor or Descriptor())

    def get_parameter(self, name: str):
        return self.impl.get_parameter(name)

    def add_post_set_parameters_callback(self, callback: Callable[[list], None]) -> None:
        """
        Call ``callback(parameters)`` after a run-time set succeeded (``ros2 param set``).

        :param callback: takes the list of changed parameters (``.name``, ``.value``).
        """
        self.impl.add_post_set_parameters_callback(callback)

    def create_publisher(self, msg_type, topic: str, qos):
        return self.impl.create_publisher(msg_type, topic, backend_module().qos_profile(qos))

    def create_subscription(self, msg_type, topic: str, callback, qos, *,
                            with_sender: bool = False, max_bytes: int | None = None):
        """
        Subscribe; every message is size-checked and CDR-checked before it is decoded.

        :param msg_type: e.g. ``msgs.LaserScan``.
        :param topic: the topic name (relative names and remaps as in rcl).
        :param callback: ``callback(msg)``, or ``callback(msg, sender)`` with ``with_sender``.
        :param qos: ``SENSOR_QOS``, ``RELIABLE_QOS``, ``LATCHED_QOS``, a depth or a name.
        :param with_sender: pass ``sender``, a function returning who published the message
            as far as the backend knows it (``'unknown'`` where it does not).
        :param max_bytes: drop larger messages undecoded (default ``MAX_MESSAGE_BYTES``);
            drops are counted and logged at most once per 10 s
            (:mod:`~qrl_nav.transport.receive`).
        """
        return backend_module().create_subscription(
            self.impl, msg_type, topic, callback, backend_module().qos_profile(qos),
            with_sender=with_sender, max_bytes=max_bytes)

    def create_timer(self, timer_period_sec: float, callback):
        """Call ``callback`` every period of the steady (wall) clock, whatever use_sim_time."""
        return backend_module().create_timer(self.impl, timer_period_sec, callback)

    def get_logger(self):
        return self.impl.get_logger()

    def get_clock(self):
        return self.impl.get_clock()

    def destroy_node(self) -> None:
        self.impl.destroy_node()
