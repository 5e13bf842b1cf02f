# SPDX-License-Identifier: Apache-2.0
"""
Read rosbag2 MCAP bags (ours and ``ros2 bag record -s mcap``'s), and recover cut ones.

A bag whose recorder was killed has no MCAP footer: :class:`BagReader` refuses it with a
message naming :func:`recover_bag`, which keeps every complete chunk and rewrites the
index, summary and ``metadata.yaml``.
"""

import os
from pathlib import Path
import struct

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
import yaml

from qrl_nav import transport
from qrl_nav.bag.writer import (
    MCAP_MAGIC,
    METADATA_FILE,
    RECOVER_HINT,
    BagWriter,
    write_yaml_atomic,
)
from qrl_nav.errors import BagError
from qrl_nav.transport.msg_defs import MSG_DEFINITIONS


def _bag_files(path: str | os.PathLike) -> tuple[Path, dict, Path]:
    """Return (bag directory, its metadata, its MCAP file) or raise a clear ``BagError``."""
    path = Path(path)
    if path.suffix == '.mcap' and path.is_file():
        path = path.parent
    metadata_path = path / METADATA_FILE
    if not path.exists():
        raise BagError(f'{path}: no such bag directory')
    if not metadata_path.is_file():
        raise BagError(f'{path}: not a rosbag2 bag (no {METADATA_FILE})')
    try:
        info = yaml.safe_load(metadata_path.read_text())['rosbag2_bagfile_information']
        files = info['relative_file_paths']
    except (yaml.YAMLError, TypeError, KeyError) as error:
        raise BagError(f'{metadata_path}: not rosbag2 metadata ({error!r})') from error
    if info.get('storage_identifier') != 'mcap' or len(files) != 1:
        raise BagError(f'{path}: only single-file MCAP bags are supported, got '
                       f'{info.get("storage_identifier")!r} with {len(files)} file(s)')
    mcap_path = path / files[0]
    if not mcap_path.is_file():
        raise BagError(f'{path}: metadata lists {files[0]}, which is missing')
    return path, info, mcap_path


def _check_complete(mcap_path: Path) -> None:
    """Raise ``BagError`` naming the file unless it has its summary and closing magic."""
    size = mcap_path.stat().st_size
    with open(mcap_path, 'rb') as stream:
        head = stream.read(len(MCAP_MAGIC))
        stream.seek(max(0, size - len(MCAP_MAGIC)))
        tail = stream.read()
    if head != MCAP_MAGIC:
        raise BagError(f'{mcap_path}: not an MCAP file')
    if tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC):
        raise BagError(f'{mcap_path} is truncated (no MCAP footer; the recorder was probably '
                       f'killed): {RECOVER_HINT.format(path=mcap_path.parent)}')


class BagReader:
    """Read a bag that ``BagWriter`` (or ``ros2 bag record -s mcap``) wrote."""

    def __init__(self, path: str | os.PathLike):
        """
        Open a bag directory (or its ``.mcap`` file) and check that it is complete.

        :raises BagError: for a missing path, a directory that is not a bag, or a cut file.
        """
        self.path, self.metadata, self.mcap_path = _bag_files(path)
        _check_complete(self.mcap_path)
        try:
            with open(self.mcap_path, 'rb') as stream:
                summary = make_reader(stream).get_summary()
        except (McapError, ValueError, EOFError) as error:
            raise BagError(f'{self.mcap_path} is damaged ({error}): '
                           f'{RECOVER_HINT.format(path=self.path)}') from error
        if summary is None:
            raise BagError(f'{self.mcap_path} has no summary: '
                           f'{RECOVER_HINT.format(path=self.path)}')
        self.summary = summary

    def topics(self) -> dict[str, str]:
        """Return ``{topic: type name}``, e.g. ``{'/scan': 'sensor_msgs/msg/LaserScan'}``."""
        return {channel.topic: self.summary.schemas[channel.schema_id].name
                for channel in self.summary.channels.values()}

    def known_topics(self) -> dict[str, str]:
        """Return the topics whose type qrl_nav defines (the ones ``messages`` decodes)."""
        return {topic: type_name for topic, type_name in self.topics().items()
                if type_name in MSG_DEFINITIONS}

    def qos(self, topic: str) -> str:
        """Return how a topic was offered: ``'sensor'``, ``'latched'`` or ``'reliable'``."""
        for channel in self.summary.channels.values():
            if channel.topic == topic:
                return qos_name(_profiles(channel))
        raise BagError(f'{self.path}: no topic {topic}')

    def raw_messages(self, topics: list[str] | None = None):
        """Yield ``(topic, timestamp_ns, cdr_bytes)`` in log-time order."""
        with open(self.mcap_path, 'rb') as stream:
            for _, channel, message in make_reader(stream).iter_messages(
                    topics=topics, log_time_order=True):
                yield channel.topic, message.log_time, message.data

    def messages(self, topics: list[str] | None = None):
        """
        Yield ``(topic, timestamp_ns, msg)``, deserialized into ``transport.msgs`` classes.

        :param topics: only these topics (all when None).
        """
        known = self.known_topics()
        unknown = sorted(set(topics or []) - set(known))
        if unknown:
            raise BagError(f'{self.path}: cannot decode {", ".join(unknown)}: no such topic, '
                           f'or a type qrl_nav does not define')
        classes = {topic: transport.msgs.by_type_name(type_name)
                   for topic, type_name in known.items()}
        for topic, timestamp_ns, data in self.raw_messages(topics or list(known)):
            yield topic, timestamp_ns, transport.deserialize(data, classes[topic])

    def info(self) -> dict:
        """Return path, size, start/end/duration, message counts per topic and types."""
        statistics = self.summary.statistics
        counts = {channel.topic: statistics.channel_message_counts.get(channel_id, 0)
                  for channel_id, channel in self.summary.channels.items()}
        start_ns, end_ns = statistics.message_start_time, statistics.message_end_time
        if not statistics.message_count:
            start_ns = end_ns = 0
        return {
            'path': str(self.path), 'file': self.mcap_path.name,
            'size_bytes': self.mcap_path.stat().st_size, 'storage': 'mcap',
            'start_ns': start_ns, 'end_ns': end_ns, 'duration_s': (end_ns - start_ns) / 1e9,
            'message_count': statistics.message_count,
            'topics': {topic: {'type': type_name, 'count': counts[topic]}
                       for topic, type_name in self.topics().items()},
            'custom_data': self.metadata.get('custom_data') or {},
        }


def _profiles(channel) -> list:
    """Return a channel's offered QoS profiles (rosbag2's channel metadata)."""
    return yaml.safe_load(channel.metadata.get('offered_qos_profiles', '')) or []


def qos_name(profiles: list) -> str:
    """Name offered QoS profiles (metadata v9 strings, or the enum numbers of older ones)."""
    if any(str(p.get('reliability')) in ('best_effort', '2') for p in profiles):
        return 'sensor'
    if profiles and all(str(p.get('durability')) in ('transient_local', '1') for p in profiles):
        return 'latched'
    return 'reliable'


def _read_complete_records(mcap_path: Path) -> tuple[list, int]:
    """Return the records readable from the start of a cut file, and where they end."""
    records, good_end = [], len(MCAP_MAGIC)
    with open(mcap_path, 'rb') as stream:
        reader = StreamReader(stream, emit_chunks=False)
        try:
            for record in reader.records:
                records.append(record)
                good_end = stream.tell()
            good_end = mcap_path.stat().st_size  # read to the closing magic: nothing cut
        except (McapError, EOFError, ValueError, OSError, struct.error):
            pass  # the cut: everything from the last complete record on is dropped
    return records, good_end


def recover_bag(path: str | os.PathLike) -> dict:
    """
    Rebuild a bag whose recorder died: keep every complete chunk, rewrite index and summary.

    The original file is replaced (atomically) and ``metadata.yaml`` rewritten from what was
    kept. A complete bag is rewritten unchanged in content.

    :param path: the bag directory.
    :return: ``{'messages', 'topics', 'bytes_before', 'bytes_after', 'bytes_dropped'}``.
    """
    path, info, mcap_path = _bag_files(path)
    with open(mcap_path, 'rb') as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f'{mcap_path}: not an MCAP file; nothing to recover')
    bytes_before = mcap_path.stat().st_size
    records, good_end = _read_complete_records(mcap_path)
    schemas = {r.id: r for r in records if isinstance(r, Schema)}
    channels = {r.id: r for r in records if isinstance(r, Channel)}
    messages = [r for r in records if isinstance(r, Message) and r.channel_id in channels]
    qos_by_topic = {t['topic_metadata']['name']: t['topic_metadata'].get('offered_qos_profiles')
                    for t in info.get('topics_with_message_count') or []}

    tmp_dir = path / '.recover'
    if tmp_dir.exists():
        for leftover in tmp_dir.iterdir():
            leftover.unlink()
        tmp_dir.rmdir()
    writer = BagWriter(tmp_dir, custom_data=info.get('custom_data') or {}, flush_interval_s=0)
    topic_of = {}
    for channel in channels.values():
        schema = schemas.get(channel.schema_id)
        if schema is None or schema.name not in MSG_DEFINITIONS:
            continue
        # the channel's own profiles, so metadata.yaml and the MCAP agree (rosbags checks)
        writer.add_topic(channel.topic, schema.name,
                         _profiles(channel) or qos_by_topic.get(channel.topic) or 'reliable')
        topic_of[channel.id] = channel.topic
    # Topics whose channel record was in the lost chunk: metadata.yaml (written at
    # add_topic) still names them, so the recovered bag declares them with zero messages.
    for entry in info.get('topics_with_message_count') or []:
        topic_metadata = entry['topic_metadata']
        if topic_metadata['name'] not in writer.topics and (
                topic_metadata['type'] in MSG_DEFINITIONS):
            writer.add_topic(topic_metadata['name'], topic_metadata['type'])
            writer.topics[topic_metadata['name']]['qos'] = topic_metadata.get(
                'offered_qos_profiles') or writer.topics[topic_metadata['name']]['qos']
    for message in sorted(messages, key=lambda m: m.log_time):
        if message.channel_id in topic_of:
            writer.write_raw(topic_of[message.channel_id], message.data, message.log_time)
    writer.close()
    os.replace(writer.mcap_path, mcap_path)
    metadata = yaml.safe_load((tmp_dir / METADATA_FILE).read_text())
    metadata['rosbag2_bagfile_information']['relative_file_paths'] = [mcap_path.name]
    metadata['rosbag2_bagfile_information']['files'][0]['path'] = mcap_path.name
    write_yaml_atomic(path / METADATA_FILE, metadata)
    (tmp_dir / METADATA_FILE).unlink()
    tmp_dir.rmdir()
    bytes_after = mcap_path.stat().st_size
    return {'messages': sum(writer.counts.values()), 'topics': dict(writer.counts),
            'bytes_before': bytes_before, 'bytes_after': bytes_after,
            'bytes_dropped': bytes_before - good_end}


def odom_path(path: str | os.PathLike, topic: str = '/odom') -> list[tuple[float, float]]:
    """Return the robot's (x, y) positions from a bag's odometry topic."""
    return [(msg.pose.pose.position.x, msg.pose.pose.position.y)
            for _, _, msg in BagReader(path).messages([topic])]
