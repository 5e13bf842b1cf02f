# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
rclpy's six parameter services on the DDS backend, so ``ros2 param`` works on its nodes.

``ros2 param list | get | set | describe | dump`` call ``<node>/list_parameters``,
``get_parameters``, ``set_parameters``, ``set_parameters_atomically``,
``describe_parameters`` and ``get_parameter_types``. rmw_cyclonedds (Jazzy) carries a
service over two topics: requests on ``rq/<node>/<service>Request`` (type
``rcl_interfaces::srv::dds_::<Service>_Request_``), replies on
``rr/<node>/<service>Reply``; both reliable, keep last 1000, volatile, XCDR1. Every sample
starts with a 16-byte header (``cdds_request_header_t``: the client's writer handle and a
sequence number) that the reply echoes. Both endpoints of one service carry
``serviceid=<id>;typehash=RIHS01_...;`` in USER_DATA: a client takes a service as
available only once a request reader and a reply writer with the same ``serviceid`` have
matched, and the server answers only once the client's reply reader (``clientid=``) has
matched, waiting up to 100 ms as rmw_cyclonedds does.

What the services answer is the node's :class:`~qrl_nav.transport.parameters.ParameterStore`
(rclpy's rules: read-only, ranges, types, and integers widening to floats).
"""

from collections.abc import Callable
import time

from cyclonedds.core import InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from qrl_nav.transport import dds_msgs, parameters
from qrl_nav.transport.msg_defs import type_hash

SERVICES = {
    'describe_parameters': 'rcl_interfaces/srv/DescribeParameters',
    'get_parameter_types': 'rcl_interfaces/srv/GetParameterTypes',
    'get_parameters': 'rcl_interfaces/srv/GetParameters',
    'list_parameters': 'rcl_interfaces/srv/ListParameters',
    'set_parameters': 'rcl_interfaces/srv/SetParameters',
    'set_parameters_atomically': 'rcl_interfaces/srv/SetParametersAtomically',
}
# rclpy's qos_profile_parameters
SERVICE_DEPTH = 1000
CLIENT_MATCH_WAIT_S = 0.1
VALUE_FIELDS = {
    parameters.BOOL: 'bool_value', parameters.INTEGER: 'integer_value',
    parameters.DOUBLE: 'double_value', parameters.STRING: 'string_value',
    parameters.BYTE_ARRAY: 'byte_array_value', parameters.BOOL_ARRAY: 'bool_array_value',
    parameters.INTEGER_ARRAY: 'integer_array_value',
    parameters.DOUBLE_ARRAY: 'double_array_value',
    parameters.STRING_ARRAY: 'string_array_value',
}
_msg = dds_msgs.STRUCTS


def value_message(value, value_type: int):
    """Return an rcl_interfaces/msg/ParameterValue of a Python value."""
    msg = _msg['rcl_interfaces/msg/ParameterValue'](type=value_type)
    if value_type in VALUE_FIELDS:
        setattr(msg, VALUE_FIELDS[value_type], list(value) if isinstance(value, (list, tuple))
                else value)
    return msg


def message_value(msg):
    """Return the Python value of an rcl_interfaces/msg/ParameterValue (None: not set)."""
    if msg.type not in VALUE_FIELDS:
        return None
    value = getattr(msg, VALUE_FIELDS[msg.type])
    return list(value) if isinstance(value, (list, tuple, bytes)) else value


def descriptor_message(parameter: parameters.Parameter):
    """Return the rcl_interfaces/msg/ParameterDescriptor of a declared parameter."""
    fields = parameters.descriptor_fields(parameter.name, parameter.type, parameter.descriptor)
    for key, type_name in (('floating_point_range', 'FloatingPointRange'),
                           ('integer_range', 'IntegerRange')):
        if key in fields:
            low, high, step = fields[key]
            fields[key] = [_msg[f'rcl_interfaces/msg/{type_name}'](
                from_value=low, to_value=high, step=step)]
    return _msg['rcl_interfaces/msg/ParameterDescriptor'](**fields)


def service_id_text(participant_guid: bytes, counter: int) -> str:
    """
    Return a service's id as rmw_cyclonedds writes it (``csid_to_string``).

    :param participant_guid: the participant's 16-byte GUID; its 12-byte prefix is used.
    :param counter: this process's count of services so far (unique per participant).
    :return: the 16 bytes in hex, '.'-separated, the first padded to two with a space.
    """
    octets = participant_guid[:12] + counter.to_bytes(4, 'big')
    return f'{octets[0]:2x}' + ''.join(f'.{octet:x}' for octet in octets[1:])


def _user_data_key(qos, key: str) -> str | None:
    """Return ``value`` of ``key=value;`` in an endpoint's USER_DATA, or None."""
    try:
        text = qos[Policy.Userdata].data.decode()
    except (KeyError, UnicodeDecodeError):
        return None
    for item in text.split(';'):
        name, _, value = item.partition('=')
        if name == key:
            return value
    return None


class _Service:
    """The request reader and reply writer of one service."""

    def __init__(self, participant: DomainParticipant, node_fqn: str, name: str,
                 service_type: str, service_id: str, handler: Callable) -> None:
        self.handler = handler
        self.request_type = dds_msgs.service_struct(f'{service_type}_Request')
        self.response_type = dds_msgs.service_struct(f'{service_type}_Response')
        base = f'{node_fqn}/{name}'

        def qos(type_name: str) -> Qos:
            user_data = f'serviceid={service_id};typehash={type_hash(type_name)};'
            return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
                       Policy.History.KeepLast(SERVICE_DEPTH), Policy.Durability.Volatile,
                       Policy.DataRepresentation(use_cdrv0_representation=True),
                       Policy.Userdata(data=user_data.encode()))

        self.reader = DataReader(participant, Topic(participant, f'rq{base}Request',
                                                    self.request_type),
                                 qos=qos(self.request_type.ros_type_name))
        self.writer = DataWriter(participant, Topic(participant, f'rr{base}Reply',
                                                    self.response_type),
                                 qos=qos(self.response_type.ros_type_name))
        self.condition = ReadCondition(
            self.reader, SampleState.Any | ViewState.Any | InstanceState.Any)

    def handle(self) -> int:
        """Answer every request waiting; return how many."""
        count = 0
        for request in self.reader.take(N=16):
            if not isinstance(request, self.request_type):
                continue  # a disposal or unregistration
            count += 1
            if self._client_ready(request.sample_info.publication_handle):
                response = self.response_type(client_guid=request.client_guid,
                                              sequence_number=request.sequence_number,
                                              **self.handler(request))
                self.writer.write(dds_msgs.to_lists(response))
        return count

    def _client_ready(self, request_writer: int) -> bool:
        """Wait (briefly) until the requesting client's reply reader has matched ours."""
        deadline = time.monotonic() + CLIENT_MATCH_WAIT_S
        while True:
            client = self.reader.get_matched_publication_data(request_writer)
            if client is None:
                return False  # the client is gone
            client_id = _user_data_key(client.qos, 'clientid')
            if client_id is None or any(
                    _user_data_key(endpoint.qos, 'clientid') == client_id
                    for endpoint in map(self.writer.get_matched_subscription_data,
                                        self.writer.get_matched_subscriptions())
                    if endpoint is not None):
                return True
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)


class ParameterServer:
    """The six parameter services of one node, answering from its parameter store."""

    def __init__(self, participant: DomainParticipant, node_fqn: str,
                 store: parameters.ParameterStore, next_service_id: Callable[[], str]) -> None:
        self.store = store
        handlers = {
            'describe_parameters': self._describe, 'get_parameter_types': self._get_types,
            'get_parameters': self._get, 'list_parameters': self._list,
            'set_parameters': self._set, 'set_parameters_atomically': self._set_atomically,
        }
        self.services = [_Service(participant, node_fqn, name, service_type, next_service_id(),
                                  handlers[name])
                         for name, service_type in SERVICES.items()]

    @property
    def conditions(self) -> list:
        return [service.condition for service in self.services]

    @property
    def readers(self) -> list:
        return [service.reader for service in self.services]

    @property
    def writers(self) -> list:
        return [service.writer for service in self.services]

    def handle(self) -> int:
        return sum(service.handle() for service in self.services)

    # -- the services, as rclpy's ParameterService answers ------------------------------

    def _declared(self, names: list[str]) -> list | None:
        """Return the parameters named, or None if one is undeclared (rclpy answers empty)."""
        if any(name not in self.store.parameters for name in names):
            return None
        return [self.store.parameters[name] for name in names]

    def _describe(self, request) -> dict:
        found = self._declared(request.names) or []
        return {'descriptors': [descriptor_message(parameter) for parameter in found]}

    def _get_types(self, request) -> dict:
        return {'types': [parameter.type for parameter in self._declared(request.names) or []]}

    def _get(self, request) -> dict:
        found = self._declared(request.names) or []
        return {'values': [value_message(p.value, p.type) for p in found]}

    def _list(self, request) -> dict:
        names, prefixes = self.store.list(list(request.prefixes), request.depth)
        result = _msg['rcl_interfaces/msg/ListParametersResult'](names=names, prefixes=prefixes)
        return {'result': result}

    def _result(self, values: list):
        result = self.store.set_atomically(values)
        return _msg['rcl_interfaces/msg/SetParametersResult'](successful=result.successful,
                                                              reason=result.reason)

    def _set(self, request) -> dict:
        return {'results': [self._result([(p.name, message_value(p.value))])
                            for p in request.parameters]}

    def _set_atomically(self, request) -> dict:
        return {'result': self._result([(p.name, message_value(p.value))
                                        for p in request.parameters])}
