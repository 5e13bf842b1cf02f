# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Write rosbag2-compatible bags: MCAP files as ``ros2 bag record`` (Jazzy) writes them.

A bag is a directory holding ``metadata.yaml`` (version 9) and ``<name>_0.mcap``. The
MCAP file has profile ``ros2``, one ``ros2msg`` schema per type (the full concatenated
definition), ``cdr`` messages, and channel metadata ``offered_qos_profiles`` (a YAML
string) and ``topic_type_hash``, so ``ros2 bag``, rosbags and Foxglove read it.

Crash safety: the file is unbuffered and a chunk is closed every ``chunk_size`` bytes and
every ``flush_interval_s`` seconds, so a recorder killed with SIGKILL loses at most the
chunk in progress; :func:`qrl_nav.bag.reader.recover_bag` rebuilds the index, summary and
``metadata.yaml`` of such a file from the complete chunks.
"""

import io
import os
from pathlib import Path
import time

from mcap.writer import Writer
import yaml

from qrl_nav import transport
from qrl_nav.errors import BagError
from qrl_nav.transport.msg_defs import MSG_DEFINITIONS, msg_definition, type_hash

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
MCAP_MAGIC = b'\x89MCAP0\r\n'
DEFAULT_CHUNK_SIZE = 64 * 1024
DEFAULT_FLUSH_INTERVAL_S = 1.0
RECOVER_HINT = 'run `qrl-nav bag recover {path}` to rebuild it from its complete chunks'

# RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def offered_qos(qos: str) -> list[dict]:
    """
    Return rosbag2 Jazzy's offered QoS list (metadata version 9 spelling) for a topic.

    :param qos: ``'sensor'`` (best effort, keep last 5), ``'reliable'`` (keep last 10),
        ``'latched'`` (reliable, transient local, keep last 1) or a transport QoS.
    :return: one profile, as ``ros2 bag record`` stores a publisher's offered QoS (``ros2
        bag play`` offers it again, so latched topics stay latched).
    """
    spec = transport.common.qos_spec(qos)
    return [{
        'history': 'keep_last', 'depth': spec.depth,
        'reliability': 'reliable' if spec.reliable else 'best_effort',
        'durability': 'transient_local' if spec.transient_local else 'volatile',
        'deadline': dict(INFINITE), 'lifespan': dict(INFINITE),
        'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE),
        'avoid_ros_namespace_conventions': False,
    }]


def _type_name(msg_type) -> str:
    name = msg_type if isinstance(msg_type, str) else transport.ros_type_name(msg_type)
    if name.count('/') == 1:
        name = name.replace('/', '/msg/')
    if name not in MSG_DEFINITIONS:
        raise BagError(f'message type {name!r} is not one qrl_nav defines '
                       f'(known: {", ".join(sorted(MSG_DEFINITIONS))})')
    return name


def _metadata(mcap_name: str, topics: dict, counts: dict, start_ns: int | None,
              end_ns: int | None, custom_data: dict) -> dict:
    """Return the ``rosbag2_bagfile_information`` document (version 9)."""
    start_ns = start_ns or 0
    duration_ns = max(0, (end_ns or 0) - start_ns)
    total = sum(counts.values())
    return {'rosbag2_bagfile_information': {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration_ns},
        'starting_time': {'nanoseconds_since_epoch': start_ns},
        'message_count': total,
        'topics_with_message_count': [
            {'topic_metadata': {'name': topic, 'type': info['type'],
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': info['qos'],
                                'type_description_hash': type_hash(info['type'])},
             'message_count': counts.get(topic, 0)}
            for topic, info in topics.items()],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [mcap_name],
        'files': [{'path': mcap_name, 'starting_time': {'nanoseconds_since_epoch': start_ns},
                   'duration': {'nanoseconds': duration_ns}, 'message_count': total}],
        'custom_data': dict(custom_data) or None,
        'ros_distro': 'jazzy',
    }}


class _WriteThroughFile(io.BufferedIOBase):
    """
    A file whose every write reaches the OS at once, so closed chunks survive a SIGKILL.

    Passing ``open(..., buffering=0)`` does not work: mcap's Writer wraps a raw file in a
    BufferedWriter of its own and never flushes it, so the file would end up empty.
    """

    def __init__(self, path: Path):
        super().__init__()
        self._raw = open(path, 'wb', buffering=0)  # noqa: SIM115

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        view = memoryview(data).cast('B')
        while view:
            view = view[self._raw.write(view):]
        return len(data)

    def tell(self) -> int:
        return self._raw.tell()

    def close(self) -> None:
        self._raw.close()
        super().close()


def write_yaml_atomic(path: Path, document: dict) -> None:
    # Write-then-rename so that a kill never leaves a half-written metadata.yaml.
    tmp = path.with_suffix('.yaml.tmp')
    tmp.write_text(yaml.safe_dump(document, sort_keys=False))
    os.replace(tmp, path)


class BagWriter:
    """
    Write a rosbag2 (MCAP) bag directory.

    ``BagWriter('runs/ep0', custom_data={'qrl_nav.maze': '3x3'})`` then ``add_topic`` per
    topic, ``write`` per message, ``close`` (or use it as a context manager).
    """

    def __init__(self, path: str | os.PathLike, *, storage: str = 'mcap',
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
                 custom_data: dict | None = None):
        """
        Create the bag directory, the MCAP header and an initial ``metadata.yaml``.

        :param path: the bag directory; it must not exist (as with ``ros2 bag record -o``).
        :param storage: only ``'mcap'``.
        :param chunk_size: close a chunk once it holds this many bytes.
        :param flush_interval_s: and close one at least this often (0: only by size).
        :param custom_data: string pairs for ``metadata.yaml``'s ``custom_data``.
        """
        if storage != 'mcap':
            raise BagError(f'storage {storage!r} is not supported; use mcap')
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} already exists; bags are never overwritten')
        self.path.mkdir(parents=True)
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.flush_interval_s = flush_interval_s
        self._stream = _WriteThroughFile(self.mcap_path)
        self._writer = Writer(self._stream, chunk_size=chunk_size)
        self._writer.start(profile='ros2', library='qrl_nav rosbag2 writer')
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.topics: dict[str, dict] = {}
        self.counts: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self._last_flush = time.monotonic()
        self._closed = False
        self._write_metadata()

    def _write_metadata(self) -> None:
        write_yaml_atomic(self.path / METADATA_FILE, _metadata(
            self.mcap_path.name, self.topics, self.counts, self.start_ns, self.end_ns,
            self.custom_data))

    def add_topic(self, topic: str, msg_type, qos='reliable') -> None:
        """
        Declare a topic before writing to it.

        :param topic: e.g. ``'/scan'``.
        :param msg_type: a message class of either backend or a name like
            ``'sensor_msgs/msg/LaserScan'``.
        :param qos: ``'sensor'``, ``'reliable'``, ``'latched'``, a transport QoS (recorded as
            offered QoS), or a list of offered QoS profiles as another bag recorded them.
        """
        type_name = _type_name(msg_type)
        if topic in self.topics:
            if self.topics[topic]['type'] != type_name:
                raise BagError(f'{topic} was added as {self.topics[topic]["type"]}, '
                               f'not {type_name}')
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg', data=msg_definition(type_name).encode())
        profiles = qos if isinstance(qos, list) else offered_qos(qos)
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': yaml.safe_dump(profiles, sort_keys=False),
                      'topic_type_hash': type_hash(type_name)})
        self.topics[topic] = {'type': type_name, 'qos': profiles}
        self.counts[topic] = 0
        self._write_metadata()

    def write(self, topic: str, msg, timestamp_ns: int) -> None:
        """Serialize ``msg`` (``transport.serialize``) and write it at ``timestamp_ns``."""
        self.write_raw(topic, transport.serialize(msg), timestamp_ns)

    def write_raw(self, topic: str, data: bytes, timestamp_ns: int) -> None:
        """
        Write already serialized CDR bytes (with encapsulation header).

        :param topic: a topic given to ``add_topic``.
        :param data: the CDR bytes.
        :param timestamp_ns: the receive time (rosbag2's log time), in nanoseconds.
        """
        if topic not in self._channels:
            raise BagError(f'{topic}: call add_topic before writing to it')
        timestamp_ns = int(timestamp_ns)
        self._writer.add_message(channel_id=self._channels[topic], log_time=timestamp_ns,
                                 publish_time=timestamp_ns, data=bytes(data),
                                 sequence=self.counts[topic])
        self.counts[topic] += 1
        self.start_ns = timestamp_ns if self.start_ns is None else min(self.start_ns,
                                                                       timestamp_ns)
        self.end_ns = timestamp_ns if self.end_ns is None else max(self.end_ns, timestamp_ns)
        if self.flush_interval_s and time.monotonic() - self._last_flush > self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress, so it survives a kill."""
        self._writer.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the summary and footer, and the final ``metadata.yaml``."""
        if self._closed:
            return
        self._closed = True
        self._writer.add_metadata('rosbag2', {
            'serialized_metadata': yaml.safe_dump(_metadata(
                self.mcap_path.name, self.topics, self.counts, self.start_ns, self.end_ns,
                self.custom_data)['rosbag2_bagfile_information'], sort_keys=False),
            'ROS_DISTRO': 'jazzy'})
        self._writer.finish()
        self._stream.close()
        self._write_metadata()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
