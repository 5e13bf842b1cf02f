# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The rclpy backend (ROS 2 Jazzy): a thin map from ``qrl_nav.transport`` onto rclpy.

rclpy parses ``--ros-args`` and parameter files itself. Three things differ from plain
rclpy, so that both backends behave alike:

- Signals: rclpy's own SIGINT/SIGTERM handlers shut the context down before ``spin``
  returns, after which a node can publish nothing, not even the zero command agent_node
  owes its robot. This backend installs Python handlers instead (as the DDS backend does):
  ``spin`` ends with ``ExternalShutdownException`` within ``WAIT_SLICE_S``, the context is
  still up in ``finally``, and ``try_shutdown`` closes it.
- Parameters: declared with rcl_interfaces' ``ParameterDescriptor`` built from the
  transport's :class:`~qrl_nav.transport.parameters.Descriptor`; an integer for a float
  parameter widens to a float on the command line, in parameter files and launch files
  (which rclpy would refuse with ``InvalidParameterTypeException``) and in ``ros2 param
  set``; string choices are checked.
- Timers run on the steady clock: with ``use_sim_time`` rclpy's default timers would follow
  ``/clock``, which a lockstep simulator only advances when answered.
- Subscriptions take raw bytes and decode them after a size and CDR check
  (:mod:`~qrl_nav.transport.receive`), as the DDS backend does. Jazzy's rclpy gives no
  publisher gid with a message (its message info holds timestamps and sequence numbers
  only), so a message's ``sender`` is the publisher the graph shows on the topic, with
  its node name and gid, or every one of them when there are several.
"""

import importlib
import signal
import threading
from types import SimpleNamespace

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException as RclpyExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions

from qrl_nav.errors import ConfigError
from qrl_nav.transport import common, parameters
from qrl_nav.transport.msg_defs import TYPE_NAMES
from qrl_nav.transport.receive import UNKNOWN_SENDER, Receiver

# spin waits in slices this long so that the Python signal handlers get to run.
WAIT_SLICE_S = 0.1
_state = SimpleNamespace(stop=False, spinning=0, executors={}, descriptors={})
_STEADY_CLOCK = Clock(clock_type=ClockType.STEADY_TIME)


def _on_signal(signum, frame) -> None:
    """
    SIGINT/SIGTERM: end ``spin``; outside it, raise at once (``finally`` still runs).

    A signal after the first is ignored, so it cannot cut the cleanup short (Ctrl-C under
    ``ros2 launch`` delivers two; launch escalates to SIGTERM and SIGKILL on a hung node).
    """
    if _state.stop:
        return
    _state.stop = True
    if not _state.spinning:
        if signum == signal.SIGINT:
            raise KeyboardInterrupt()
        raise common.ExternalShutdownException(f'signal {signal.Signals(signum).name}')


def init(args: list[str] | None = None) -> None:
    if not rclpy.ok():
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    _state.stop = False
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, _on_signal)


def ok() -> bool:
    return rclpy.ok() and not _state.stop


def shutdown() -> None:
    _state.executors.clear()
    _state.descriptors.clear()
    rclpy.shutdown()


def try_shutdown() -> None:
    _state.executors.clear()
    _state.descriptors.clear()
    rclpy.try_shutdown()


def make_node(name: str, **kwargs) -> Node:
    init()
    node = Node(name, **kwargs)
    node.add_pre_set_parameters_callback(lambda params: _widened(node, params))
    node.add_on_set_parameters_callback(lambda params: _choices_result(node, params))
    return node


def _executor(node: Node) -> SingleThreadedExecutor:
    if node not in _state.executors:
        _state.executors[node] = SingleThreadedExecutor()
        _state.executors[node].add_node(node)
    return _state.executors[node]


def spin(node: Node) -> None:
    """Run callbacks until a signal or shutdown; then raise ``ExternalShutdownException``."""
    _state.spinning += 1
    try:
        while not _state.stop:
            _executor(node).spin_once(timeout_sec=WAIT_SLICE_S)
    except RclpyExternalShutdownException as error:
        raise common.ExternalShutdownException() from error
    finally:
        _state.spinning -= 1
    raise common.ExternalShutdownException()


def spin_once(node: Node, timeout_sec: float | None = None) -> None:
    _state.spinning += 1
    try:
        _executor(node).spin_once(timeout_sec=timeout_sec)
    except RclpyExternalShutdownException as error:
        raise common.ExternalShutdownException() from error
    finally:
        _state.spinning -= 1


def create_timer(node: Node, period_s: float, callback):
    """Create a timer on the steady clock (see the module docstring)."""
    return node.create_timer(period_s, callback, clock=_STEADY_CLOCK)


def create_subscription(node: Node, msg_type, topic: str, callback, qos: QoSProfile,
                        with_sender: bool = False, max_bytes: int | None = None):
    """Subscribe with ``raw=True``; bytes go through a ``Receiver`` (module docstring)."""
    package = msg_type.__module__.split('.')[0]  # rclpy classes live in <pkg>.msg._<name>
    receiver = Receiver(topic, msg_type, f'{package}/msg/{msg_type.__name__}', callback,
                        deserialize, node.get_logger().warn, max_bytes, with_sender)
    subscription = None

    def on_bytes(data: bytes, message_info) -> None:  # two arguments: rclpy adds the info
        receiver(data, lambda: publishers_of(node, subscription.topic_name))

    subscription = node.create_subscription(msg_type, topic, on_bytes, qos, raw=True)
    receiver.topic = subscription.topic_name
    return subscription


def publishers_of(node: Node, topic: str) -> str:
    """Name the publishers the graph shows on a topic: node and gid of each."""
    found = [f'{info.node_namespace.rstrip("/")}/{info.node_name} (gid '
             f'{bytes(info.endpoint_gid).hex()})'
             for info in node.get_publishers_info_by_topic(topic)]
    if not found:
        return f'{UNKNOWN_SENDER} (no publisher on {topic} in the graph)'
    return found[0] if len(found) == 1 else f'one of {len(found)}: ' + ', '.join(found)


def wait_for_acks(publisher, timeout_s: float) -> bool:
    return publisher.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))


# -- parameters -------------------------------------------------------------------------

def declare_parameter(node: Node, name: str, value, descriptor: parameters.Descriptor):
    """Declare with rcl_interfaces' descriptor; widen an integer override; check choices."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    declared_type = parameters.type_of(value)
    fields = parameters.descriptor_fields(name, declared_type, descriptor)
    ranges = {'floating_point_range': FloatingPointRange, 'integer_range': IntegerRange}
    for key, range_type in ranges.items():
        if key in fields:
            low, high, step = fields[key]
            fields[key] = [range_type(from_value=low, to_value=high, step=step)]
    override = node._parameter_overrides.get(name)  # rclpy keeps --ros-args values here
    if override is not None:
        widened = parameters.widen(override.value, declared_type)
        if widened is not override.value:
            node._parameter_overrides[name] = Parameter(name, value=widened)
    try:
        parameter = node.declare_parameter(name, value, ParameterDescriptor(**fields))
    except InvalidParameterTypeException as error:
        raise ConfigError(f'{node.get_name()}: parameter {name}: {error}') from None
    except InvalidParameterValueException as error:
        raise ConfigError(f'{node.get_name()}: {error}') from None
    reason = parameters.check_value(name, parameter.value, declared_type, descriptor)
    if reason:
        raise ConfigError(f'{node.get_name()}: {reason}')
    _state.descriptors.setdefault(node, {})[name] = descriptor
    return parameter


def _widened(node: Node, params: list) -> list:
    """Widen integers for float parameters (rclpy's pre-set callback)."""
    out = []
    for param in params:
        declared = node.describe_parameter(param.name).type if node.has_parameter(
            param.name) else parameters.NOT_SET
        value = parameters.widen(param.value, declared)
        out.append(param if value is param.value else Parameter(param.name, value=value))
    return out


def _choices_result(node: Node, params: list):
    """Refuse a string outside a parameter's choices (rclpy's on-set callback)."""
    from rcl_interfaces.msg import SetParametersResult

    descriptors = _state.descriptors.get(node, {})
    for param in params:
        descriptor = descriptors.get(param.name)
        if descriptor is not None and descriptor.choices and param.value not in \
                descriptor.choices:
            return SetParametersResult(successful=False, reason=(
                f'Parameter {param.name}: {param.value!r} is not {descriptor.constraints()}'))
    return SetParametersResult(successful=True)


# -- messages ---------------------------------------------------------------------------

def serialize(msg) -> bytes:
    """Return CDR bytes with the encapsulation header (what rosbag2 stores)."""
    return serialize_message(msg)


def deserialize(data: bytes, msg_type):
    return deserialize_message(bytes(data), msg_type)


def qos_profile(qos) -> QoSProfile:
    """Map a transport QoS to rclpy's: sensor data, or reliable (latched) keep-last depth."""
    spec = common.qos_spec(qos)
    if spec == common.SENSOR_QOS:
        return qos_profile_sensor_data
    reliability = ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT
    durability = (DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                  else DurabilityPolicy.VOLATILE)
    return QoSProfile(depth=spec.depth, reliability=reliability, durability=durability)


def message_class(type_name: str):
    """Import the rclpy class of ``'sensor_msgs/msg/LaserScan'``-style names."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def messages() -> SimpleNamespace:
    return SimpleNamespace(**{name: message_class(full) for name, full in TYPE_NAMES.items()})
