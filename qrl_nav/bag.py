# SPDX-License-Identifier: Apache-2.0
"""
rosbag2-compatible bags: MCAP files as ``ros2 bag record`` (Jazzy) writes them.

A bag is a directory holding ``metadata.yaml`` (version 9) and ``<name>_0.mcap``. The
MCAP file has profile ``ros2``, one ``ros2msg`` schema per type (the full concatenated
definition), ``cdr`` messages, and channel metadata ``offered_qos_profiles`` (a YAML
string) and ``topic_type_hash``, so ``ros2 bag``, rosbags and Foxglove read it.

Crash safety: the file is unbuffered and a chunk is closed every ``chunk_size`` bytes and
every ``flush_interval_s`` seconds, so a recorder killed with SIGKILL loses at most the
chunk in progress; ``recover_bag`` rebuilds the index, summary and ``metadata.yaml`` of
such a file from the complete chunks.
"""

import argparse
import io
import json
import os
from pathlib import Path
import struct
import time

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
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

    :param qos: ``'sensor'`` (best effort, keep last 5) or ``'reliable'`` (keep last 10).
    :return: one profile, as ``ros2 bag record`` stores a publisher's offered QoS.
    """
    spec = transport.common.qos_spec(qos)
    return [{
        'history': 'keep_last', 'depth': spec.depth,
        'reliability': 'reliable' if spec.reliable else 'best_effort',
        'durability': 'volatile', 'deadline': dict(INFINITE), 'lifespan': dict(INFINITE),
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


def _write_yaml_atomic(path: Path, document: dict) -> None:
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
        _write_yaml_atomic(self.path / METADATA_FILE, _metadata(
            self.mcap_path.name, self.topics, self.counts, self.start_ns, self.end_ns,
            self.custom_data))

    def add_topic(self, topic: str, msg_type, qos='reliable') -> None:
        """
        Declare a topic before writing to it.

        :param topic: e.g. ``'/scan'``.
        :param msg_type: a message class of either backend or a name like
            ``'sensor_msgs/msg/LaserScan'``.
        :param qos: ``'sensor'``, ``'reliable'``, or a transport QoS: recorded as offered QoS.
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
        profiles = offered_qos(qos)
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
        """Return ``'sensor'`` for a topic recorded as best effort, else ``'reliable'``."""
        for channel in self.summary.channels.values():
            if channel.topic == topic:
                profiles = yaml.safe_load(channel.metadata.get('offered_qos_profiles', '')) or []
                best_effort = any(str(p.get('reliability')) in ('best_effort', '2')
                                  for p in profiles)
                return 'sensor' if best_effort else 'reliable'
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
        best_effort = 'best_effort' in channel.metadata.get('offered_qos_profiles', '')
        writer.add_topic(channel.topic, schema.name, 'sensor' if best_effort else 'reliable')
        if qos_by_topic.get(channel.topic):
            writer.topics[channel.topic]['qos'] = qos_by_topic[channel.topic]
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
    _write_yaml_atomic(path / METADATA_FILE, metadata)
    (tmp_dir / METADATA_FILE).unlink()
    tmp_dir.rmdir()
    bytes_after = mcap_path.stat().st_size
    return {'messages': sum(writer.counts.values()), 'topics': dict(writer.counts),
            'bytes_before': bytes_before, 'bytes_after': bytes_after,
            'bytes_dropped': bytes_before - good_end}


# ------------------------------------------------------------------------------ commands

def replay(path: str | os.PathLike, *, rate: float = 1.0, fast: bool = False,
           topics: list[str] | None = None, delay_s: float = 1.0, log=print) -> int:
    """
    Republish a bag over the transport, with its recorded timing (scaled by ``rate``).

    :param path: the bag directory.
    :param rate: playback speed factor (2.0: twice as fast).
    :param fast: ignore timing and publish as fast as possible.
    :param topics: only these topics.
    :param delay_s: wait this long after creating publishers, for discovery.
    :param log: where progress lines go.
    :return: messages published.
    """
    if not fast and not rate > 0:
        raise BagError(f'--rate must be > 0, got {rate}')
    reader = BagReader(path)
    wanted = topics or list(reader.known_topics())
    missing = sorted(set(wanted) - set(reader.known_topics()))
    if missing:
        raise BagError(f'{path}: cannot replay {", ".join(missing)} (replayable: '
                       f'{", ".join(sorted(reader.known_topics()))})')
    transport.init([])
    node = transport.Node('qrl_nav_bag_player')
    publishers = {}
    for topic in wanted:
        msg_type = transport.msgs.by_type_name(reader.topics()[topic])
        qos = transport.SENSOR_QOS if reader.qos(topic) == 'sensor' else transport.RELIABLE_QOS
        publishers[topic] = node.create_publisher(msg_type, topic, qos)
    published = 0
    try:
        time.sleep(delay_s)
        wall_start, bag_start = time.monotonic(), None
        for topic, timestamp_ns, msg in reader.messages(wanted):
            if not transport.ok():
                break
            bag_start = timestamp_ns if bag_start is None else bag_start
            if not fast:
                due = wall_start + (timestamp_ns - bag_start) / 1e9 / rate
                time.sleep(max(0.0, due - time.monotonic()))
            publishers[topic].publish(msg)
            published += 1
        log(f'replayed {published} messages on {len(publishers)} topics from {reader.path}')
    finally:
        node.destroy_node()
        transport.try_shutdown()
    return published


def odom_path(path: str | os.PathLike, topic: str = '/odom') -> list[tuple[float, float]]:
    """Return the robot's (x, y) positions from a bag's odometry topic."""
    return [(msg.pose.pose.position.x, msg.pose.pose.position.y)
            for _, _, msg in BagReader(path).messages([topic])]


def _run_info(args: argparse.Namespace) -> int:
    info = BagReader(args.path).info()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f'Files:            {info["file"]}\n'
          f'Bag size:         {info["size_bytes"] / 1024:.1f} KiB\n'
          f'Storage id:       mcap\n'
          f'Duration:         {info["duration_s"]:.3f} s\n'
          f'Start:            {info["start_ns"] / 1e9:.3f}\n'
          f'End:              {info["end_ns"] / 1e9:.3f}\n'
          f'Messages:         {info["message_count"]}')
    for number, (topic, entry) in enumerate(sorted(info['topics'].items())):
        label = 'Topic information: ' if number == 0 else ' ' * 19
        print(f'{label}Topic: {topic} | Type: {entry["type"]} | Count: {entry["count"]}')
    return 0


def _run_recover(args: argparse.Namespace) -> int:
    result = recover_bag(args.path)
    print(f'recovered {result["messages"]} messages '
          f'({", ".join(f"{t}: {n}" for t, n in result["topics"].items())}); '
          f'dropped {result["bytes_dropped"]} bytes of an incomplete chunk')
    return 0


def _run_replay(args: argparse.Namespace) -> int:
    if args.domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    replay(args.path, rate=args.rate, fast=args.fast, topics=args.topics,
           delay_s=args.delay)
    return 0


def _run_plot(args: argparse.Namespace) -> int:
    # The trajectory plot is sim_node's (same look as `qrl-nav calibrate --plot`).
    from sim_node.calibrate import plot_trajectory

    reader = BagReader(args.path)
    maze = args.maze or reader.info()['custom_data'].get('qrl_nav.maze')
    if not maze:
        raise BagError(f'{args.path}: the bag does not name its maze; pass --maze NAME')
    xy = odom_path(args.path, args.topic)
    if not xy:
        raise BagError(f'{args.path}: no messages on {args.topic}')
    out = plot_trajectory(maze, xy, args.out, title=f'{reader.path.name}: {len(xy)} odometry '
                                                    f'samples on maze {maze}')
    print(f'wrote {out}')
    return 0


def add_commands(subparsers) -> None:
    """Register ``qrl-nav bag info|recover|replay|plot`` on the ``qrl-nav`` subparsers."""
    bag = subparsers.add_parser('bag', help='inspect, recover, replay and plot MCAP bags',
                                description='rosbag2 (MCAP) bags as qrl_nav records them.')
    commands = bag.add_subparsers(dest='bag_command', required=True, metavar='COMMAND')

    info = commands.add_parser('info', help='topics, counts, duration (like ros2 bag info)')
    info.add_argument('path', help='bag directory')
    info.add_argument('--json', action='store_true', help='print the info as JSON')
    info.set_defaults(func=_run_info)

    recover = commands.add_parser(
        'recover', help='rebuild a bag cut short by a killed recorder',
        description='Keep every complete chunk, rewrite the MCAP index, summary and '
                    'metadata.yaml. At most the chunk being written at the kill is lost.')
    recover.add_argument('path', help='bag directory')
    recover.set_defaults(func=_run_recover)

    play = commands.add_parser('replay', help='republish a bag over the transport',
                               description='Publish every message again on its topic (sensor '
                                           'topics with sensor QoS), with recorded timing.')
    play.add_argument('path', help='bag directory')
    speed = play.add_mutually_exclusive_group()
    speed.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1.0)')
    speed.add_argument('--fast', action='store_true', help='as fast as possible')
    play.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    play.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID to publish on')
    play.add_argument('--delay', type=float, default=1.0,
                      help='seconds to wait for subscribers before publishing (default 1.0)')
    play.set_defaults(func=_run_replay)

    plot = commands.add_parser('plot', help='draw the /odom trajectory on the maze as PNG')
    plot.add_argument('path', help='bag directory')
    plot.add_argument('--out', required=True, metavar='FILE.png', help='output image')
    plot.add_argument('--maze', help="maze name (default: the bag's custom_data qrl_nav.maze)")
    plot.add_argument('--topic', default='/odom', help='odometry topic (default /odom)')
    plot.set_defaults(func=_run_plot)
