# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Standalone transport: ROS 2 wire conventions over Cyclone DDS, without ROS 2 installed.

What makes a ROS 2 (rmw_cyclonedds) node match us: topic ``rt/<name>``, type
``<pkg>::msg::dds_::<Name>_`` (see ``dds_msgs.py``), XCDR1 pinned with the DataRepresentation
policy on every reader and writer (a Python writer would otherwise pick XCDR2, which ROS 2
cannot read), sensor QoS best effort keep-last 5, others reliable keep-last 10, volatile,
``ROS_DOMAIN_ID``, and ``typehash=RIHS01_...;`` in every endpoint's USER_DATA (where
Jazzy's rmw reads the type hash). Nodes are announced on ``ros_discovery_info``.

Process rules: one participant per process, created on first use; never fork after that
(start children with ``spawn``); the loopback config ships in ``qrl_nav/config`` and is
selected unless ``CYCLONEDDS_URI`` is set; SIGINT and SIGTERM end ``spin`` with
``ExternalShutdownException`` so ``finally`` blocks run and destroy the node.

Parameters follow rclpy's rules (:mod:`~qrl_nav.transport.parameters`) and are served with
rclpy's six parameter services (:mod:`~qrl_nav.transport.dds_params`), so ``ros2 param``
works on these nodes too.

This module is longer than the others because the participant, the node's endpoints and
the executor share one process state (``_state``); the argument parser
(:mod:`~qrl_nav.transport.ros_args`), the parameter services and the node's logger, clock
and timers (:mod:`~qrl_nav.transport.node_parts`) live apart.
"""

from collections.abc import Callable
import dataclasses
import os
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any

from cyclonedds.core import (
    DDSException,
    GuardCondition,
    InstanceState,
    Policy,
    Qos,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from qrl_nav.errors import ConfigError
from qrl_nav.transport import common, cyclone_raw, dds_params
from qrl_nav.transport import dds_msgs as msgs
from qrl_nav.transport.common import ExternalShutdownException
from qrl_nav.transport.encode import ENCODERS, encode
from qrl_nav.transport.msg_defs import type_hash
from qrl_nav.transport.node_parts import Clock, Logger, Timer
from qrl_nav.transport.parameters import Descriptor, Parameter, ParameterStore
from qrl_nav.transport.receive import UNKNOWN_SENDER, Receiver
from qrl_nav.transport.ros_args import check_declared, find_override, parse_ros_args

LOOPBACK_CONFIG = Path(__file__).resolve().parent.parent / 'config' / 'cyclonedds_loopback.xml'
USE_SIM_TIME = Descriptor('follow /clock instead of the system clock (as rclpy nodes do)')
# spin waits in slices this long so that Python signal handlers get to run.
WAIT_SLICE_NS = 50_000_000
TAKE_BATCH = 64
_ANY_SAMPLE = SampleState.Any | ViewState.Any | InstanceState.Any
_MAX_SENDERS = 64  # writers whose names a subscription keeps


@dataclasses.dataclass
class _State:
    """Process-wide state: parsed arguments, the participant, the shutdown flag."""

    overrides: list = dataclasses.field(default_factory=list)  # [(node_or_wildcard, dict)]
    remaps: dict = dataclasses.field(default_factory=dict)
    initialized: bool = False
    shutdown_requested: bool = False
    spinning: int = 0  # depth of spin/spin_once calls: signals there end the loop quietly
    participant: DomainParticipant | None = None
    topics: dict = dataclasses.field(default_factory=dict)
    wake_conditions: list = dataclasses.field(default_factory=list)
    nodes: list = dataclasses.field(default_factory=list)
    graph_writer: DataWriter | None = None
    services: int = 0  # services created by this participant (their ids count up)


_state = _State()


def select_loopback_config() -> str:
    """
    Point Cyclone at the shipped loopback config unless the user chose one.

    Set in the environment (not passed to the domain) so that spawned children inherit it.

    :return: the ``CYCLONEDDS_URI`` in effect.
    """
    if not os.environ.get('CYCLONEDDS_URI'):
        os.environ['CYCLONEDDS_URI'] = LOOPBACK_CONFIG.as_uri()
    return os.environ['CYCLONEDDS_URI']


def domain_id() -> int:
    """Return ``ROS_DOMAIN_ID`` (0 when unset), as ROS 2 does."""
    value = os.environ.get('ROS_DOMAIN_ID', '').strip() or '0'
    if not value.isdigit() or int(value) > 232:
        raise ConfigError(f'ROS_DOMAIN_ID must be an integer in 0..232, got {value!r}')
    return int(value)


def _request_shutdown() -> None:
    """Stop every spin loop; safe inside a signal handler (flag plus guard conditions)."""
    _state.shutdown_requested = True
    for condition in _state.wake_conditions:
        condition.set(True)


def _on_signal(signum, frame) -> None:
    """
    SIGINT/SIGTERM: inside ``spin``, end it (it raises ``ExternalShutdownException``).

    Outside ``spin`` raise at once, as Python's default SIGINT does, so that ``finally``
    blocks still run (the default SIGTERM would kill the process without them). A signal
    after the first is ignored, so it cannot cut the cleanup short: Ctrl-C under ``ros2
    launch`` sends two (the terminal's to the process group, then launch's own), and
    launch ends a node that hangs with SIGTERM and SIGKILL.
    """
    if _state.shutdown_requested:
        return
    _request_shutdown()
    if not _state.spinning:
        if signum == signal.SIGINT:
            raise KeyboardInterrupt()
        raise ExternalShutdownException(f'signal {signal.Signals(signum).name}')


def init(args: list[str] | None = None) -> None:
    """
    Parse ROS arguments, select the loopback config and install SIGINT/SIGTERM handlers.

    :param args: the command line (``sys.argv`` when None); only ``--ros-args`` is read.
    """
    overrides, remaps = parse_ros_args(sys.argv if args is None else args)
    _state.overrides, _state.remaps = overrides, remaps
    _state.shutdown_requested = False
    _state.initialized = True
    for condition in _state.wake_conditions:
        condition.set(False)
    select_loopback_config()
    if threading.current_thread() is threading.main_thread():  # Python's rule for handlers
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, _on_signal)


def ok() -> bool:
    """Return True while initialised and not asked to shut down."""
    return _state.initialized and not _state.shutdown_requested


def shutdown() -> None:
    """Stop spinning and delete the participant (and with it every reader and writer)."""
    _request_shutdown()
    _state.initialized = False
    if _state.participant is not None:
        _state.topics.clear()
        _state.nodes.clear()
        _state.wake_conditions.clear()
        _state.graph_writer = None
        _state.participant = None  # the binding deletes DDS entities when garbage collected


def try_shutdown() -> None:
    """Shut down if not already shut down."""
    if _state.initialized or _state.participant is not None:
        shutdown()


def participant() -> DomainParticipant:
    """Return this process's participant, created on first use with the loopback config."""
    if _state.participant is None:
        select_loopback_config()
        # rmw_cyclonedds puts the security enclave in the participant's USER_DATA.
        qos = Qos(Policy.Userdata(data=b'enclave=/;'))
        _state.participant = DomainParticipant(domain_id(), qos=qos)
    return _state.participant


# ---------------------------------------------------------------------------- node parts

_ZEROS = bytes(4)

def serialize(msg: IdlStruct) -> bytes:
    """
    Serialize to CDR with the 4-byte encapsulation header, as ROS 2 and MCAP store it.

    :param msg: an instance of a ``msgs`` class (sequences may be numpy arrays) or of a
        service part (``dds_msgs.service_struct``).
    :return: XCDR1 little-endian bytes.
    """
    if getattr(msg, 'ros_type_name', None) in ENCODERS:
        return encode(msg)
    return msgs.to_lists(msg).serialize(use_version_2=False)  # a service's request header


def deserialize(data: bytes, msg_type: type[IdlStruct]) -> IdlStruct:
    """
    Deserialize CDR bytes (with encapsulation header) into ``msg_type``.

    :param data: the bytes ``serialize`` (or ROS 2) produced.
    :param msg_type: a ``msgs`` class.
    :return: the message.
    """
    return msg_type.deserialize(bytes(data))


def endpoint_qos(msg_type: type[IdlStruct], qos: common.QosSpec) -> Qos:
    """Return the reader/writer QoS ROS 2 matches, with XCDR1 pinned and the type hash."""
    reliability = (Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100))
                   if qos.reliable else Policy.Reliability.BestEffort)
    durability = Policy.Durability.TransientLocal if qos.transient_local else \
        Policy.Durability.Volatile
    user_data = f'typehash={type_hash(msg_type.ros_type_name)};'.encode()
    return Qos(reliability, Policy.History.KeepLast(qos.depth), durability,
               Policy.DataRepresentation(use_cdrv0_representation=True),
               Policy.Userdata(data=user_data))


def _topic(name: str, msg_type: type[IdlStruct]) -> Topic:
    key = (name, msg_type)
    if key not in _state.topics:
        _state.topics[key] = Topic(participant(), 'rt' + name, msg_type)
    return _state.topics[key]


def _gid(entity):
    """Return a DDS entity's GUID as rmw's gid (rmw_cyclonedds copies the 16 bytes)."""
    return msgs.Gid(data=list(entity.get_guid().bytes))


def publish_graph() -> None:
    """
    Announce this participant's nodes and their endpoints on ``ros_discovery_info``.

    rmw_cyclonedds does the same; it is how ``ros2 node list`` and ``ros2 topic info -v``
    learn node names (topics and traffic work without it).
    """
    info_type = msgs.ParticipantEntitiesInfo
    if _state.graph_writer is None:
        qos = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
                  Policy.History.KeepLast(1), Policy.Durability.TransientLocal,
                  Policy.DataRepresentation(use_cdrv0_representation=True),
                  Policy.Userdata(data=f'typehash={type_hash(info_type.ros_type_name)};'
                                  .encode()))
        # No 'rt/' prefix: rmw creates it with avoid_ros_namespace_conventions.
        topic = Topic(participant(), 'ros_discovery_info', info_type)
        _state.graph_writer = DataWriter(participant(), topic, qos=qos)
    _state.graph_writer.write(info_type(gid=_gid(participant()), node_entities_info_seq=[
        msgs.NodeEntitiesInfo(
            node_namespace=node.namespace, node_name=node.name,
            reader_gid_seq=[_gid(r) for r in node.readers()],
            writer_gid_seq=[_gid(w) for w in node.writers()])
        for node in _state.nodes]))


def next_service_id() -> str:
    """Return a new service id of this participant (rmw_cyclonedds's form)."""
    _state.services += 1
    return dds_params.service_id_text(participant().guid.bytes, _state.services)


class Publisher:
    """A DDS writer that takes ``msgs`` instances (rclpy's ``Publisher.publish``)."""

    def __init__(self, msg_type: type[IdlStruct], topic: str, qos: common.QosSpec):
        self.msg_type, self.topic_name = msg_type, topic
        self.writer = DataWriter(participant(), _topic(topic, msg_type),
                                 qos=endpoint_qos(msg_type, qos))

    def publish(self, msg: IdlStruct) -> None:
        if not isinstance(msg, self.msg_type):
            raise TypeError(f'{self.topic_name}: expected {self.msg_type.__name__}, '
                            f'got {type(msg).__name__}')
        # DataWriter.write serialises in Python field by field; ``encode`` writes the
        # same bytes in a few calls. Like DataWriter.write, pad to a multiple of 4.
        data = encode(msg)
        result = cyclone_raw.write(self.writer, data + _ZEROS[:-len(data) % 4])
        if result < 0:
            raise DDSException(result, f'writing to {self.topic_name}')

    def get_subscription_count(self) -> int:
        return self.writer.get_publication_matched_status().current_count

    def wait_for_acks(self, timeout_s: float) -> bool:
        """Wait for every matched reliable reader's acknowledgement; False on timeout."""
        return cyclone_raw.wait_for_acks(self.writer, int(timeout_s * 1e9)) == 0


class Subscription:
    """
    A DDS reader whose samples ``spin`` hands, checked and decoded, to ``callback``.

    Samples are taken as bytes and go through a :class:`~qrl_nav.transport.receive.Receiver`
    (size, then CDR lengths, then the decoder), so a hostile sample is dropped and counted
    before any Python object of its claimed size exists. The sender of a sample is the
    writer its sample info names (``publication_handle``), looked up among the reader's
    matched publications: its GUID (which rmw_cyclonedds uses as the publisher's gid) and
    its participant's; ``unknown`` once that writer has gone.
    """

    def __init__(self, msg_type: type[IdlStruct], topic: str, callback: Callable,
                 qos: common.QosSpec, warn: Callable[[str], None] = print,
                 with_sender: bool = False, max_bytes: int | None = None):
        self.msg_type, self.topic_name, self.callback = msg_type, topic, callback
        self.reader = DataReader(participant(), _topic(topic, msg_type),
                                 qos=endpoint_qos(msg_type, qos))
        self.condition = ReadCondition(self.reader, _ANY_SAMPLE)
        self.receiver = Receiver(topic, msg_type, msg_type.ros_type_name, callback,
                                 deserialize, warn, max_bytes, with_sender)
        self._senders: dict[int, str] = {}

    def take(self) -> list:
        """Return up to ``TAKE_BATCH`` (bytes, sample info) pairs, undecoded."""
        taken = cyclone_raw.take(self.reader, _ANY_SAMPLE, TAKE_BATCH)
        if isinstance(taken, int):
            raise DDSException(taken, f'taking from {self.topic_name}')
        # Disposals and unregistrations arrive as samples without valid_data: skip them.
        return [(data, info) for data, info in taken if info.valid_data]

    def receive(self, data: bytes, info) -> None:
        """Check, decode and hand one sample to the callback (or count it as dropped)."""
        self.receiver(data, lambda: self.sender(info.publication_handle))

    def sender(self, publication_handle: int) -> str:
        """Name the writer of a sample: its GUID and its participant's, as DDS knows them."""
        if publication_handle not in self._senders:
            try:
                endpoint = self.reader.get_matched_publication_data(publication_handle)
            except DDSException:
                endpoint = None
            if endpoint is None:
                return f'{UNKNOWN_SENDER} writer (handle {publication_handle} no longer matched)'
            if len(self._senders) >= _MAX_SENDERS:
                self._senders.clear()
            self._senders[publication_handle] = (
                f'writer {endpoint.key.hex} of participant {endpoint.participant_key.hex}')
        return self._senders[publication_handle]

    def get_publisher_count(self) -> int:
        return self.reader.get_subscription_matched_status().current_count


class Node:
    """A node on the DDS backend; ``transport.Node`` forwards to it."""

    def __init__(self, name: str, namespace: str = '/'):
        if not _state.initialized:
            init([])
        self.name = _state.remaps.get('__node', name)
        self.namespace = '/' + _state.remaps.get('__ns', namespace).strip('/')
        self.parameters = ParameterStore(self.name)
        self.subscriptions: list[Subscription] = []
        self.timers: list[Timer] = []
        self.publishers: list[Publisher] = []
        self.logger = Logger(self.name)
        self.wake = GuardCondition(participant())
        self.waitset = WaitSet(participant())
        self.waitset.attach(self.wake)
        _state.wake_conditions.append(self.wake)
        _state.nodes.append(self)
        self.clock = Clock(False)
        self.clock_subscription = None
        self.declare_parameter('use_sim_time', False, USE_SIM_TIME)
        self._use_sim_time(self.get_parameter('use_sim_time').value)
        self.add_post_set_parameters_callback(self._on_set)
        self.parameter_server = dds_params.ParameterServer(participant(),
                                                           self.get_fully_qualified_name(),
                                                           self.parameters,
                                                           next_service_id)
        for condition in self.parameter_server.conditions:
            self.waitset.attach(condition)
        publish_graph()

    def _use_sim_time(self, enabled: bool) -> None:
        """Follow /clock (rclpy's use_sim_time), subscribing on first use."""
        if enabled and self.clock_subscription is None:
            self.clock_subscription = self.create_subscription(
                msgs.Clock, '/clock', self._clock_callback, common.RELIABLE_QOS)
        self.clock.sim_time_ns = (self.clock.sim_time_ns or 0) if enabled else None

    def _on_set(self, changed: list) -> None:
        for parameter in changed:
            if parameter.name == 'use_sim_time':
                self._use_sim_time(parameter.value)

    def _clock_callback(self, msg) -> None:
        if self.clock.sim_time_ns is not None:
            self.clock.sim_time_ns = common.time_to_ns(msg.clock)

    def readers(self) -> list:
        """Every DDS reader of the node: subscriptions and parameter-service requests."""
        server = getattr(self, 'parameter_server', None)
        return [s.reader for s in self.subscriptions] + (server.readers if server else [])

    def writers(self) -> list:
        server = getattr(self, 'parameter_server', None)
        return [p.writer for p in self.publishers] + (server.writers if server else [])

    def expand_topic(self, topic: str) -> str:
        """Expand ``~/x`` and relative names against the node's namespace, as rcl does."""
        if topic.startswith('~'):
            return f'{self.namespace.rstrip("/")}/{self.name}{topic[1:]}'
        if not topic.startswith('/'):
            return f'{self.namespace.rstrip("/")}/{topic}'
        return topic

    def resolve_topic(self, topic: str) -> str:
        """Expand a name, then apply ``-r from:=to`` remaps; both sides expand, as in rcl."""
        expanded = self.expand_topic(topic)
        for source, target in _state.remaps.items():
            if not source.startswith('__') and self.expand_topic(source) == expanded:
                return self.expand_topic(target)
        return expanded

    def get_name(self) -> str:
        return self.name

    def get_fully_qualified_name(self) -> str:
        return f'{self.namespace.rstrip("/")}/{self.name}'

    def declare_parameter(self, name: str, value: Any,
                          descriptor: Descriptor | None = None) -> Parameter:
        found, override, source = find_override(name, self.get_fully_qualified_name(),
                                               _state.overrides)
        try:
            return self.parameters.declare(name, value, descriptor, (found, override))
        except ConfigError as error:
            if found:  # name where the value came from: a file, or --ros-args -p
                raise ConfigError(f'{source}: {error}') from None
            raise

    def get_parameter(self, name: str) -> Parameter:
        return self.parameters.get(name)

    def add_post_set_parameters_callback(self, callback: Callable) -> None:
        self.parameters.post_set_callbacks.append(callback)

    def create_publisher(self, msg_type, topic: str, qos) -> Publisher:
        publisher = Publisher(msg_type, self.resolve_topic(topic), common.qos_spec(qos))
        self.publishers.append(publisher)
        publish_graph()
        return publisher

    def create_subscription(self, msg_type, topic: str, callback: Callable, qos,
                            with_sender: bool = False,
                            max_bytes: int | None = None) -> Subscription:
        subscription = Subscription(msg_type, self.resolve_topic(topic), callback,
                                    common.qos_spec(qos), self.logger.warn, with_sender,
                                    max_bytes)
        self.waitset.attach(subscription.condition)
        self.subscriptions.append(subscription)
        publish_graph()
        return subscription

    def create_timer(self, period_s: float, callback: Callable) -> Timer:
        timer = Timer(period_s, callback)
        self.timers.append(timer)
        return timer

    def get_logger(self) -> Logger:
        return self.logger

    def get_clock(self) -> Clock:
        return self.clock

    def destroy_node(self) -> None:
        for condition in self.parameter_server.conditions:
            self.waitset.detach(condition)
        self.parameter_server.services.clear()
        for subscription in self.subscriptions:
            self.waitset.detach(subscription.condition)
        self.subscriptions.clear()
        self.publishers.clear()
        self.timers.clear()
        if self.wake in _state.wake_conditions:
            _state.wake_conditions.remove(self.wake)
        if self in _state.nodes:
            _state.nodes.remove(self)
            publish_graph()

    def run_ready(self) -> int:
        """Run the callbacks of every sample taken and every due timer; return how many."""
        count = self.parameter_server.handle()
        for subscription in list(self.subscriptions):
            for data, info in subscription.take():
                subscription.receive(data, info)
                count += 1
        now_ns = time.monotonic_ns()
        for timer in list(self.timers):
            if not timer.cancelled and timer.next_ns <= now_ns:
                # Keep the phase; skip missed periods rather than bursting to catch up.
                missed = (now_ns - timer.next_ns) // timer.period_ns
                timer.next_ns += (missed + 1) * timer.period_ns
                timer.callback()
                count += 1
        return count

    def next_timer_ns(self) -> int | None:
        due = [t.next_ns for t in self.timers if not t.cancelled]
        return min(due) if due else None


def spin_once(node: Node, timeout_sec: float | None = None) -> None:
    """
    Wait for data or a timer (at most ``timeout_sec``; None waits forever) and run them.

    Unlike rclpy, every ready callback runs, not just one.
    """
    for warning in check_declared(node.get_fully_qualified_name(),  # typos?
                                  node.parameters.parameters, _state.overrides):
        node.logger.warn(warning)
    deadline_ns = None if timeout_sec is None else time.monotonic_ns() + int(timeout_sec * 1e9)
    _state.spinning += 1
    try:
        while not _state.shutdown_requested:
            if node.run_ready():
                return
            now_ns = time.monotonic_ns()
            wake_ns = min(t for t in (deadline_ns, node.next_timer_ns(), now_ns + WAIT_SLICE_NS)
                          if t is not None)
            if deadline_ns is not None and now_ns >= deadline_ns:
                return
            node.waitset.wait(max(0, wake_ns - now_ns))
    finally:
        _state.spinning -= 1


def spin(node: Node) -> None:
    """
    Run callbacks until shutdown; then raise ``ExternalShutdownException`` like rclpy.

    :raises ExternalShutdownException: after SIGINT, SIGTERM or ``shutdown()``.
    """
    _state.spinning += 1
    try:
        while not _state.shutdown_requested:
            spin_once(node, None)
    finally:
        _state.spinning -= 1
    raise ExternalShutdownException()


def messages():
    """Return the module holding this backend's message classes."""
    return msgs


def message_class(type_name: str) -> type[IdlStruct]:
    """Return the struct of a ROS type name such as ``'sensor_msgs/msg/LaserScan'``."""
    return msgs.STRUCTS[type_name]


def make_node(name: str, **kwargs) -> 'Node':
    return Node(name, **kwargs)


def create_subscription(node: Node, msg_type, topic: str, callback: Callable, qos,
                        with_sender: bool = False, max_bytes: int | None = None) -> Subscription:
    return node.create_subscription(msg_type, topic, callback, qos, with_sender, max_bytes)


def declare_parameter(node: Node, name: str, value: Any, descriptor: Descriptor) -> Parameter:
    return node.declare_parameter(name, value, descriptor)


def create_timer(node: Node, period_s: float, callback: Callable) -> Timer:
    return node.create_timer(period_s, callback)


def wait_for_acks(publisher: Publisher, timeout_s: float) -> bool:
    return publisher.wait_for_acks(timeout_s)


qos_profile = common.qos_spec
