# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Read rosbag2 MCAP bags (ours and ``ros2 bag record -s mcap``'s), and recover cut ones.

A bag whose recorder was killed has no MCAP footer: :class:`BagReader` refuses it with a
message naming :func:`recover_bag`, which keeps every complete chunk and rewrites the
index, summary and ``metadata.yaml``.

Nothing in a bag is trusted (it may be cut, damaged or crafted):

- ``metadata.yaml`` must be a rosbag2 mapping of at most :data:`MAX_METADATA_BYTES` that
  names one MCAP file inside the bag directory; what it says of counts, topics and times
  is compared with the MCAP and every difference is listed in :attr:`BagReader.warnings`
  (the MCAP's records are what is read);
- the MCAP file is walked by :mod:`~qrl_nav.bag.mcap_scan`, which checks every length
  before reading and never trusts the summary; a damaged record that cannot be stepped
  over is a :class:`BagError`, a damaged chunk or a message on an undefined channel is
  skipped and counted in :attr:`BagReader.skipped`;
- each message's CDR is checked against its type (:func:`qrl_nav.transport.cdr.check_cdr`)
  before the transport decodes it; one that does not decode is skipped and counted (or a
  :class:`BagError` with ``on_error='raise'``), with one warning per topic.
"""

from collections import Counter
import os
from pathlib import Path
import warnings

import yaml

from qrl_nav import transport
from qrl_nav.bag import mcap_scan
from qrl_nav.bag.writer import (
    MCAP_MAGIC,
    METADATA_FILE,
    RECOVER_HINT,
    BagWriter,
    write_yaml_atomic,
)
from qrl_nav.errors import BagError, CdrError
from qrl_nav.transport.cdr import deserialize_checked
from qrl_nav.transport.msg_defs import MSG_DEFINITIONS

MAX_METADATA_BYTES = 16 << 20
"""A ``metadata.yaml`` larger than this is refused (ours are a few KiB)."""
ON_ERROR = ('skip', 'raise')


def _read_metadata(path: Path, metadata_path: Path) -> dict:
    """Return the ``rosbag2_bagfile_information`` mapping, or raise a clear ``BagError``."""
    size = metadata_path.stat().st_size
    if size > MAX_METADATA_BYTES:
        raise BagError(f'{metadata_path}: {size} bytes, more than the '
                       f'{MAX_METADATA_BYTES >> 20} MiB a metadata.yaml may have')
    try:
        document = yaml.safe_load(metadata_path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise BagError(f'{metadata_path}: not valid YAML ({error})') from error
    info = document.get('rosbag2_bagfile_information') if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{metadata_path}: not rosbag2 metadata (no '
                       'rosbag2_bagfile_information mapping)')
    return info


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
    info = _read_metadata(path, metadata_path)
    files = info.get('relative_file_paths')
    if info.get('storage_identifier') != 'mcap' or not isinstance(files, list) or (
            len(files) != 1 or not isinstance(files[0], str)):
        raise BagError(f'{metadata_path}: only single-file MCAP bags are supported, got '
                       f'storage_identifier {info.get("storage_identifier")!r} and '
                       f'relative_file_paths {files!r:.200}')
    mcap_path = path / files[0]
    if path.resolve() not in mcap_path.resolve().parents:
        raise BagError(f'{metadata_path}: relative_file_paths names {files[0]!r}, which is '
                       'outside the bag directory')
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


def _integer(value) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def metadata_differences(info: dict, counts: dict[str, int], total: int) -> list[str]:
    """
    Return how ``metadata.yaml`` disagrees with the MCAP's own records.

    :param info: the ``rosbag2_bagfile_information`` mapping
    :param counts: messages per topic in the MCAP
    :param total: messages in the MCAP
    :return: one sentence per difference (empty when they agree)
    """
    found = []
    if _integer(info.get('message_count')) != total:
        found.append(f'metadata.yaml says message_count {info.get("message_count")!r:.40}, '
                     f'the MCAP holds {total}')
    files = info.get('files')
    if isinstance(files, list) and files:
        entry = files[0] if isinstance(files[0], dict) else {}
        if entry.get('path') != info['relative_file_paths'][0]:
            found.append(f'metadata.yaml files[0] names {entry.get("path")!r:.80}, not '
                         f'{info["relative_file_paths"][0]!r}')
        if _integer(entry.get('message_count')) != total:
            found.append(f'metadata.yaml files[0] says message_count '
                         f'{entry.get("message_count")!r:.40}, the MCAP holds {total}')
    entries = info.get('topics_with_message_count')
    listed = {}
    for entry in entries if isinstance(entries, list) else []:
        topic = entry.get('topic_metadata') if isinstance(entry, dict) else None
        if isinstance(topic, dict) and isinstance(topic.get('name'), str):
            listed[topic['name']] = entry.get('message_count')
    if not isinstance(entries, list):
        found.append('metadata.yaml has no topics_with_message_count list')
    for topic in sorted(set(listed) | set(counts)):
        if topic not in listed:
            found.append(f'metadata.yaml does not list {topic}, the MCAP holds '
                         f'{counts[topic]} messages on it')
        elif _integer(listed[topic]) != counts.get(topic, 0):
            where = (f'holds {counts[topic]}' if topic in counts else 'has no such topic')
            found.append(f'metadata.yaml says {listed[topic]!r:.40} messages on {topic}, '
                         f'the MCAP {where}')
    return found


class BagReader:
    """Read a bag that ``BagWriter`` (or ``ros2 bag record -s mcap``) wrote."""

    def __init__(self, path: str | os.PathLike):
        """
        Open a bag directory (or its ``.mcap`` file), check it and walk its records once.

        :raises BagError: for a missing path, a directory that is not a bag, a cut file or
            a record that runs past the end of the file.
        """
        self.path, self.metadata, self.mcap_path = _bag_files(path)
        _check_complete(self.mcap_path)
        try:
            self.scan = mcap_scan.scan(self.mcap_path)
        except (mcap_scan.RecordError, OSError) as error:
            raise BagError(f'{self.mcap_path}: {error}') from error
        if self.scan.damage:
            raise BagError(f'{self.mcap_path} is damaged ({self.scan.damage}): '
                           f'{RECOVER_HINT.format(path=self.path)}')
        self.skipped: Counter = Counter(self.scan.skipped)
        self.channels = {}
        for channel_id, channel in self.scan.channels.items():
            if channel.schema_id in self.scan.schemas:
                self.channels[channel_id] = channel
            else:
                self.skipped['channels without their schema'] += 1
        undefined = sum(count for channel_id, count in self.scan.counts.items()
                        if channel_id not in self.channels)
        if undefined:
            self.skipped['messages on an undefined channel'] = undefined
        counts = Counter()
        for channel_id, channel in self.channels.items():
            counts[channel.topic] += self.scan.counts[channel_id]
        self.counts = dict(counts)
        self.warnings = metadata_differences(self.metadata, self.counts,
                                             sum(self.counts.values()))
        self._warned: set[str] = set()

    def topics(self) -> dict[str, str]:
        """Return ``{topic: type name}``, e.g. ``{'/scan': 'sensor_msgs/msg/LaserScan'}``."""
        return {channel.topic: self.scan.schemas[channel.schema_id].name
                for channel in self.channels.values()}

    def known_topics(self) -> dict[str, str]:
        """Return the topics whose type qrl_nav defines, in CDR (the ones ``messages`` decodes)."""
        return {channel.topic: self.scan.schemas[channel.schema_id].name
                for channel in self.channels.values()
                if self.scan.schemas[channel.schema_id].name in MSG_DEFINITIONS
                and channel.message_encoding == 'cdr'}

    def qos(self, topic: str) -> str:
        """Return how a topic was offered: ``'sensor'``, ``'latched'`` or ``'reliable'``."""
        for channel in self.channels.values():
            if channel.topic == topic:
                return qos_name(_profiles(channel))
        raise BagError(f'{self.path}: no topic {topic}')

    def _skip(self, reason: str, error: Exception) -> None:
        """Count a skipped record; warn the first time for each reason."""
        self.skipped[reason] += 1
        if reason not in self._warned:
            self._warned.add(reason)
            warnings.warn(f'{self.mcap_path}: skipping {reason} (first: {error}); '
                          'BagReader.skipped counts them', RuntimeWarning, stacklevel=3)

    def raw_messages(self, topics: list[str] | None = None):
        """Yield ``(topic, timestamp_ns, cdr_bytes)`` in log-time order."""
        wanted = {channel_id for channel_id, channel in self.channels.items()
                  if topics is None or channel.topic in topics}
        for cluster in _time_clusters([s for s in self.scan.segments if s.channels & wanted]):
            found = []
            for segment in cluster:
                try:
                    found.extend(mcap_scan.segment_messages(self.mcap_path, segment, wanted))
                except (mcap_scan.RecordError, OSError) as error:
                    raise BagError(f'{self.mcap_path}: {error}') from error
            found.sort(key=lambda message: message[1])  # stable: file order within a time
            for channel_id, timestamp_ns, data in found:
                yield self.channels[channel_id].topic, timestamp_ns, data

    def messages(self, topics: list[str] | None = None, on_error: str = 'skip'):
        """
        Yield ``(topic, timestamp_ns, msg)``, deserialized into ``transport.msgs`` classes.

        :param topics: only these topics (all when None).
        :param on_error: ``'skip'`` a message whose bytes do not decode (counted in
            :attr:`skipped`, one warning per topic) or ``'raise'`` a ``BagError``.
        """
        if on_error not in ON_ERROR:
            raise BagError(f'on_error {on_error!r} is not one of {list(ON_ERROR)}')
        known = self.known_topics()
        unknown = sorted(set(topics or []) - set(known))
        if unknown:
            raise BagError(f'{self.path}: cannot decode {", ".join(unknown)}: no such topic, '
                           f'or a type qrl_nav does not define')
        classes = {topic: transport.msgs.by_type_name(type_name)
                   for topic, type_name in known.items()}
        for topic, timestamp_ns, data in self.raw_messages(topics or list(known)):
            try:
                msg = deserialize_checked(data, classes[topic], known[topic],
                                          transport.deserialize)
            except CdrError as error:
                if on_error == 'raise':
                    raise BagError(f'{self.mcap_path}: the message on {topic} at '
                                   f'{timestamp_ns} ns does not decode: {error}') from error
                self._skip(f'undecodable messages on {topic}', error)
                continue
            yield topic, timestamp_ns, msg

    def info(self) -> dict:
        """Return path, size, start/end/duration, counts per topic, types, what was skipped."""
        segments = [s for s in self.scan.segments if s.channels & set(self.channels)]
        start_ns = min((s.start_ns for s in segments), default=0)
        end_ns = max((s.end_ns for s in segments), default=0)
        custom_data = self.metadata.get('custom_data') or {}
        return {
            'path': str(self.path), 'file': self.mcap_path.name,
            'size_bytes': self.mcap_path.stat().st_size, 'storage': 'mcap',
            'start_ns': start_ns, 'end_ns': end_ns, 'duration_s': (end_ns - start_ns) / 1e9,
            'message_count': sum(self.counts.values()),
            'topics': {topic: {'type': type_name, 'count': self.counts.get(topic, 0)}
                       for topic, type_name in self.topics().items()},
            'custom_data': ({str(k): str(v) for k, v in custom_data.items()}
                            if isinstance(custom_data, dict) else {}),
            'skipped': dict(self.skipped), 'warnings': list(self.warnings),
        }


def _time_clusters(segments: list) -> list[list]:
    """Group segments whose time ranges overlap (their messages interleave in time)."""
    clusters, end_ns = [], None
    for segment in sorted(segments, key=lambda s: (s.start_ns, s.offset)):
        if clusters and segment.start_ns < end_ns:
            clusters[-1].append(segment)
            end_ns = max(end_ns, segment.end_ns)
        else:
            clusters.append([segment])
            end_ns = segment.end_ns
    return clusters


def _listed_topics(info: dict) -> dict[str, dict]:
    """Return metadata.yaml's well-formed topic entries: ``{name: {'type', 'qos'}}``."""
    entries = info.get('topics_with_message_count')
    listed = {}
    for entry in entries if isinstance(entries, list) else []:
        topic = entry.get('topic_metadata') if isinstance(entry, dict) else None
        if isinstance(topic, dict) and isinstance(topic.get('name'), str) and isinstance(
                topic.get('type'), str):
            qos = topic.get('offered_qos_profiles')
            listed[topic['name']] = {'type': topic['type'], 'qos': qos if isinstance(
                qos, list) and all(isinstance(p, dict) for p in qos) else None}
    return listed


def _profiles(channel) -> list:
    """Return a channel's offered QoS profiles (rosbag2's channel metadata), [] if unreadable."""
    try:
        profiles = yaml.safe_load(channel.metadata.get('offered_qos_profiles', ''))
    except yaml.YAMLError:
        return []
    return [p for p in profiles if isinstance(p, dict)] if isinstance(profiles, list) else []


def qos_name(profiles: list) -> str:
    """Name offered QoS profiles (metadata v9 strings, or the enum numbers of older ones)."""
    if any(str(p.get('reliability')) in ('best_effort', '2') for p in profiles):
        return 'sensor'
    if profiles and all(str(p.get('durability')) in ('transient_local', '1') for p in profiles):
        return 'latched'
    return 'reliable'


def recover_bag(path: str | os.PathLike) -> dict:
    """
    Rebuild a bag whose recorder died: keep every complete chunk, rewrite index and summary.

    The original file is replaced (atomically) and ``metadata.yaml`` rewritten from what was
    kept. A complete bag is rewritten unchanged in content. Damaged chunks before the cut
    are dropped and counted.

    :param path: the bag directory.
    :return: ``{'messages', 'topics', 'bytes_before', 'bytes_after', 'bytes_dropped',
        'skipped'}``.
    """
    path, info, mcap_path = _bag_files(path)
    try:
        found = mcap_scan.scan(mcap_path, keep_messages=True)
    except mcap_scan.RecordError as error:
        raise BagError(f'{mcap_path}: {error}; nothing to recover') from error
    bytes_before = found.size
    good_end = found.good_end if found.damage else bytes_before
    listed = _listed_topics(info)
    custom_data = info.get('custom_data')

    tmp_dir = path / '.recover'
    if tmp_dir.exists():
        for leftover in tmp_dir.iterdir():
            leftover.unlink()
        tmp_dir.rmdir()
    writer = BagWriter(tmp_dir, custom_data=custom_data if isinstance(custom_data, dict)
                       else {}, flush_interval_s=0)
    topic_of = {}
    for channel in found.channels.values():
        schema = found.schemas.get(channel.schema_id)
        if schema is None or schema.name not in MSG_DEFINITIONS:
            continue
        # the channel's own profiles, so metadata.yaml and the MCAP agree (rosbags checks)
        writer.add_topic(channel.topic, schema.name, _profiles(channel)
                         or listed.get(channel.topic, {}).get('qos') or 'reliable')
        topic_of[channel.id] = channel.topic
    # Topics whose channel record was in the lost chunk: metadata.yaml (written at
    # add_topic) still names them, so the recovered bag declares them with zero messages.
    for name, entry in listed.items():
        if name not in writer.topics and entry['type'] in MSG_DEFINITIONS:
            writer.add_topic(name, entry['type'])
            writer.topics[name]['qos'] = entry['qos'] or writer.topics[name]['qos']
    for channel_id, log_time, data in sorted(found.messages, key=lambda m: m[1]):
        if channel_id in topic_of:
            writer.write_raw(topic_of[channel_id], data, log_time)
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
            'bytes_dropped': bytes_before - good_end, 'skipped': dict(found.skipped)}


def odom_path(path: str | os.PathLike, topic: str = '/odom') -> list[tuple[float, float]]:
    """Return the robot's (x, y) positions from a bag's odometry topic."""
    return [(msg.pose.pose.position.x, msg.pose.pose.position.y)
            for _, _, msg in BagReader(path).messages([topic])]
