# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Hostile bytes: the CDR decoder and the bag reader over random, mutated and crafted input.

Each case must end in a result, a ``CdrError`` / ``BagError`` or a skipped record with a
count: never another exception, a hang (every example runs under an alarm) or an
allocation beyond a bound that a believed length (of gigabytes) would break (tracemalloc
peak per example; one crafted bag also under an address-space limit in a subprocess).
Property-based with ``hypothesis``, bounded by ``max_examples`` so that the file runs in
seconds.
"""

import contextlib
import functools
import math
import os
from pathlib import Path
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import textwrap
import tracemalloc
import warnings

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
import pytest
import yaml

from qrl_nav import bag
from qrl_nav.bag import mcap_scan
from qrl_nav.errors import BagError, CdrError
from qrl_nav.transport import cdr, dds
from qrl_nav.transport import dds_msgs as msgs
from qrl_nav.transport.msg_defs import MSG_DEFINITIONS, parse_fields

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / 'bags' / 'example_3x3'
TYPE_NAMES = sorted(MSG_DEFINITIONS)
TIME_LIMIT_S = 10
SETTINGS = settings(max_examples=60, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])
HUGE = (0xFFFFFFFF, 0x7FFFFFFF, 0x40000000, 1 << 63, (1 << 64) - 1)


@pytest.fixture(autouse=True)
def dds_backend(monkeypatch):
    """Bag code decodes through the transport: pin the DDS backend (no participant)."""
    monkeypatch.setenv('QRL_NAV_TRANSPORT', 'dds')


@contextlib.contextmanager
def bounded(memory_bytes: int, seconds: float = TIME_LIMIT_S):
    """Fail when the block runs longer than ``seconds`` or allocates past ``memory_bytes``."""
    def alarm(signum, frame):
        raise TimeoutError(f'still running after {seconds} s: a hang')

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    tracemalloc.start()
    try:
        yield
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert peak <= memory_bytes, f'peak allocation {peak} bytes, bound {memory_bytes}'


# ----------------------------------------------------------------------------- CDR

def sample_messages() -> list[tuple[str, bytes]]:
    """Real CDR of every type: defaults, one with filled sequences, and the example bag's."""
    samples = [(name, dds.serialize(msgs.STRUCTS[name]())) for name in TYPE_NAMES]
    scan = msgs.LaserScan(ranges=[0.5, 1.0, math.inf], intensities=[1.0])
    scan.header.frame_id = 'base_scan'
    array = msgs.Float32MultiArray(data=[1.0, 2.0], layout=msgs.MultiArrayLayout(
        dim=[msgs.MultiArrayDimension(label='wheels', size=2, stride=2)]))
    tf = msgs.TFMessage(transforms=[msgs.TransformStamped(child_frame_id='base_link')] * 2)
    for name, msg in (('sensor_msgs/msg/LaserScan', scan),
                      ('std_msgs/msg/Float32MultiArray', array), ('tf2_msgs/msg/TFMessage', tf)):
        samples.append((name, dds.serialize(msg)))
    reader = bag.BagReader(EXAMPLE)
    types = reader.topics()
    seen = set()
    for topic, _, data in reader.raw_messages():
        if topic not in seen:
            seen.add(topic)
            samples.append((types[topic], data))
    return samples


SAMPLES = sample_messages()


def decode(type_name: str, data: bytes):
    """Decode like the bag reader does; return the message, or None for a CdrError."""
    try:
        return cdr.deserialize_checked(data, msgs.STRUCTS[type_name], type_name,
                                       dds.deserialize)
    except CdrError:
        return None


def cdr_bound(data: bytes) -> int:
    return 64 * len(data) + (256 << 10)  # Python objects of a decoded message; never GBs


def has_lengths(type_name: str) -> bool:
    """Return whether a type holds a string or a sequence, at any depth."""
    return any(spec.base_type == 'string' or spec.array_size == 0
               or (spec.base_type in MSG_DEFINITIONS and has_lengths(spec.base_type))
               for spec in parse_fields(type_name))


def test_samples_decode_and_their_sizes_are_exact() -> None:
    for type_name, data in SAMPLES:
        assert cdr.check_cdr(data, type_name) == len(data), type_name
        assert decode(type_name, data) is not None, type_name


@SETTINGS
@given(type_name=st.sampled_from(TYPE_NAMES), data=st.binary(max_size=600))
def test_random_bytes_decode_or_raise_cdr_error(type_name: str, data: bytes) -> None:
    with bounded(cdr_bound(data)):
        decode(type_name, data)


@st.composite
def mutated_sample(draw) -> tuple[str, bytes]:
    """Draw a real message with bytes overwritten, 4-byte words set huge, cut or extended."""
    type_name, data = draw(st.sampled_from(SAMPLES))
    data = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(['byte', 'word', 'cut', 'extend']))
        if kind == 'byte' and data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        elif kind == 'word' and len(data) >= 8:
            offset = 4 + 4 * draw(st.integers(0, (len(data) - 8) // 4))
            data[offset:offset + 4] = struct.pack('<I', draw(st.sampled_from(HUGE[:3])))
        elif kind == 'cut':
            del data[draw(st.integers(0, len(data))):]
        else:
            data += draw(st.binary(max_size=16))
    return type_name, bytes(data)


@SETTINGS
@given(sample=mutated_sample())
def test_mutated_messages_decode_or_raise_cdr_error(sample: tuple[str, bytes]) -> None:
    type_name, data = sample
    with bounded(cdr_bound(data)):
        decode(type_name, data)


@pytest.mark.parametrize('type_name,data', SAMPLES, ids=[name for name, _ in SAMPLES])
def test_every_length_prefix_claiming_gigabytes_is_refused(type_name: str,
                                                           data: bytes) -> None:
    """Each aligned word set to 2**31 - 1: a length there is refused, nothing allocated."""
    refused = 0
    for offset in range(4, len(data) - 3, 4):
        mutated = bytearray(data)
        mutated[offset:offset + 4] = struct.pack('<I', 0x7FFFFFFF)
        with bounded(cdr_bound(data)):
            try:
                cdr.check_cdr(bytes(mutated), type_name)
            except CdrError as error:
                assert type_name in str(error) and ('left' in str(error) or 'bound' in str(error))
                refused += 1
    assert refused or not has_lengths(type_name)


def test_a_claimed_gigabyte_scan_names_field_and_bytes() -> None:
    data = bytearray(dds.serialize(msgs.LaserScan(ranges=[1.0, 2.0, 3.0])))
    data[48:52] = struct.pack('<I', 0x7FFFFFFF)  # the ranges count
    with pytest.raises(CdrError, match=r'LaserScan: ranges needs 2147483647 x 4 = 8589934588 '
                                       r'bytes, 16 are left at byte 52'):
        cdr.check_cdr(bytes(data), 'sensor_msgs/msg/LaserScan')
    with pytest.raises(CdrError, match='not plain CDR'):
        cdr.check_cdr(b'\x00\x06\x00\x00' + bytes(data[4:]), 'sensor_msgs/msg/LaserScan')


# ----------------------------------------------------------------------------- bags

def write_bag(path: Path, steps: int = 12, chunk_size: int = 1024,
              raw_scan: bytes | None = None) -> Path:
    """Write a small bag of scans, odometry and twists, several chunks long (+ raw bytes)."""
    with bag.BagWriter(path, custom_data={'qrl_nav.maze': '3x3'}, chunk_size=chunk_size,
                       flush_interval_s=0) as writer:
        writer.add_topic('/scan', msgs.LaserScan, 'sensor')
        writer.add_topic('/odom', msgs.Odometry)
        writer.add_topic('/cmd_vel', msgs.Twist)
        for step in range(steps):
            stamp_ns = 1_000_000_000 + step * 100_000_000
            writer.write('/scan', msgs.LaserScan(ranges=[0.5 + step / 100] * 24), stamp_ns)
            odom = msgs.Odometry(child_frame_id='base_link')
            odom.pose.pose.position.x = 0.1 * step
            writer.write('/odom', odom, stamp_ns + 1)
            writer.write('/cmd_vel', msgs.Twist(linear=msgs.Vector3(x=0.2)), stamp_ns + 2)
        if raw_scan is not None:
            writer.write_raw('/scan', raw_scan, 2_000_000_000)
    return path


def top_records(data: bytes) -> list[tuple[int, int, int]]:
    """Return ``(offset, opcode, length with header)`` of a complete MCAP's records."""
    found, offset = [], 8
    while offset < len(data) - 8:
        opcode, length = struct.unpack_from('<BQ', data, offset)
        found.append((offset, opcode, 9 + length))
        offset += 9 + length
    return found


def read_all(path: Path) -> dict:
    """Open, inspect and decode a bag the way the CLI and offline training do."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # skips warn; they are counted
        try:
            reader = bag.BagReader(path)
            info = reader.info()
            decoded = sum(1 for _ in reader.messages())
        except BagError as error:
            return {'error': str(error)}
    return {'info': info, 'decoded': decoded, 'skipped': dict(reader.skipped)}


def bag_bound(path: Path) -> int:
    """Memory a read may take: a few times the file and its largest real chunk."""
    return 16 * path.stat().st_size + (2 << 20)


@functools.cache
def real_bags() -> dict[str, tuple[bytes, bytes, int]]:
    """Return ``{name: (mcap bytes, metadata.yaml bytes, messages)}`` of two real bags."""
    found = {}
    with tempfile.TemporaryDirectory() as scratch:
        for folder in (EXAMPLE, write_bag(Path(scratch) / 'fresh')):
            (mcap_path,) = folder.glob('*.mcap')
            found[folder.name] = (mcap_path.read_bytes(),
                                  (folder / 'metadata.yaml').read_bytes(),
                                  bag.BagReader(folder).info()['message_count'])
    return found


def planted(tmp_path: Path, name: str, mcap: bytes, metadata: bytes | None = None) -> Path:
    """Write a bag directory holding ``mcap`` as its file (metadata from a real bag)."""
    folder = tmp_path / 'case'
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir()
    info = yaml.safe_load(metadata) if metadata else None
    file_name = (info['rosbag2_bagfile_information']['relative_file_paths'][0] if info
                 else f'{name}_0.mcap')
    (folder / file_name).write_bytes(mcap)
    (folder / 'metadata.yaml').write_bytes(metadata or yaml.safe_dump(
        {'rosbag2_bagfile_information': {'storage_identifier': 'mcap',
                                         'relative_file_paths': [file_name]}}).encode())
    return folder


def test_real_bags_read_clean(tmp_path: Path) -> None:
    for name, (mcap, metadata, _) in real_bags().items():
        folder = planted(tmp_path, name, mcap, metadata)
        with bounded(bag_bound(folder / next(f.name for f in folder.glob('*.mcap')))):
            result = read_all(folder)
        assert result['skipped'] == {} and result['info']['warnings'] == [], result
        assert result['decoded'] == result['info']['message_count'] > 0


@SETTINGS
@given(data=st.binary(max_size=2048), framed=st.booleans())
def test_random_files_are_a_bag_error_or_read(tmp_path: Path, data: bytes,
                                              framed: bool) -> None:
    mcap = mcap_scan.MAGIC + data + mcap_scan.MAGIC if framed else data
    folder = planted(tmp_path, 'random', mcap)
    with bounded(bag_bound(folder / 'random_0.mcap')):
        read_all(folder)


@st.composite
def mutated_bag(draw) -> tuple[str, bytes]:
    """Draw a real bag's MCAP with bytes, words or records changed, cut or reordered."""
    name = draw(st.sampled_from(sorted(real_bags())))
    data = bytearray(real_bags()[name][0])
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(['byte', 'word', 'cut', 'swap', 'drop']))
        records = top_records(bytes(data)) if kind in ('swap', 'drop') else []
        if kind in ('byte', 'word') and len(data) < 8:
            continue  # cut short by an earlier mutation
        if kind == 'byte':
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        elif kind == 'word':  # a length, size, count or offset set to something huge
            offset = draw(st.integers(0, len(data) - 8))
            data[offset:offset + 8] = struct.pack('<Q', draw(st.sampled_from(HUGE)))
        elif kind == 'cut':
            del data[draw(st.integers(0, len(data))):]
        elif len(records) > 3:  # records of the data section reordered or dropped
            first, second = sorted(draw(st.lists(st.integers(1, len(records) - 2), min_size=2,
                                                 max_size=2, unique=True)))
            (a, _, a_len), (b, _, b_len) = records[first], records[second]
            if kind == 'swap':
                data[a:b + b_len] = (data[b:b + b_len] + data[a + a_len:b] + data[a:a + a_len])
            else:
                del data[a:a + a_len]
    return name, bytes(data)


@SETTINGS
@given(sample=mutated_bag())
def test_mutated_bags_are_a_bag_error_or_read_with_counts(tmp_path: Path,
                                                          sample: tuple[str, bytes]) -> None:
    name, mcap = sample
    folder = planted(tmp_path, name, mcap, real_bags()[name][1])
    (mcap_path,) = folder.glob('*.mcap')
    with bounded(bag_bound(mcap_path)):
        result = read_all(folder)
    if 'info' in result:
        lost = real_bags()[name][2] - result['decoded']
        # every message not read back is explained: a skip, or a count metadata disagrees on
        assert lost <= 0 or result['skipped'] or result['info']['warnings'], result


# ----------------------------------------------------------------------------- crafted

def record_offsets(mcap: bytes, opcode: int) -> list[int]:
    return [offset for offset, code, _ in top_records(mcap) if code == opcode]


def test_a_chunk_claiming_a_terabyte_is_skipped_and_counted(tmp_path: Path) -> None:
    folder = write_bag(tmp_path / 'bag')
    (mcap_path,) = folder.glob('*.mcap')
    data = bytearray(mcap_path.read_bytes())
    chunk = record_offsets(bytes(data), mcap_scan.CHUNK)[1]
    data[chunk + 9 + 16:chunk + 9 + 24] = struct.pack('<Q', 1 << 40)  # uncompressed size
    mcap_path.write_bytes(bytes(data))
    with bounded(bag_bound(mcap_path)):
        result = read_all(folder)
    assert result['skipped'] == {'damaged chunks': 1}
    assert 0 < result['decoded'] < 36
    assert any('metadata.yaml says' in warning for warning in result['info']['warnings'])


def test_a_record_claiming_past_the_end_is_a_bag_error_naming_recover(tmp_path: Path) -> None:
    folder = write_bag(tmp_path / 'bag')
    (mcap_path,) = folder.glob('*.mcap')
    data = bytearray(mcap_path.read_bytes())
    chunk = record_offsets(bytes(data), mcap_scan.CHUNK)[2]
    data[chunk + 1:chunk + 9] = struct.pack('<Q', 1 << 62)
    mcap_path.write_bytes(bytes(data))
    with bounded(bag_bound(mcap_path)), pytest.raises(
            BagError, match=rf'damaged \(the record at byte {chunk} .* claims 4611686018427387904 '
                            r'bytes.*qrl-nav bag recover'):
        bag.BagReader(folder)
    result = bag.recover_bag(folder)  # keeps what precedes the damage
    assert 0 < result['messages'] < 36
    assert read_all(folder)['decoded'] == result['messages']


def test_a_message_claiming_gigabytes_is_skipped_with_a_count(tmp_path: Path) -> None:
    scan = bytearray(dds.serialize(msgs.LaserScan(ranges=[1.0, 2.0, 3.0])))
    scan[48:52] = struct.pack('<I', 0x7FFFFFFF)
    with bag.BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic('/scan', msgs.LaserScan, 'sensor')
        writer.write('/scan', msgs.LaserScan(ranges=[1.0]), 1)
        writer.write_raw('/scan', bytes(scan), 2)
        writer.write('/scan', msgs.LaserScan(ranges=[3.0]), 3)
    reader = bag.BagReader(tmp_path / 'bag')
    with bounded(bag_bound(reader.mcap_path)), pytest.warns(
            RuntimeWarning, match=r'skipping undecodable messages on /scan.*ranges needs '
                                  r'2147483647 x 4'):
        ranges = [msg.ranges for _, _, msg in reader.messages()]
    assert ranges == [[1.0], [3.0]] and reader.skipped == {'undecodable messages on /scan': 1}
    with pytest.raises(BagError, match=r'the message on /scan at 2 ns does not decode'):
        list(bag.BagReader(tmp_path / 'bag').messages(on_error='raise'))


GIGABYTE_READER = """
    import resource, sys, warnings
    from qrl_nav import bag
    limit = int(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    warnings.simplefilter('ignore')
    reader = bag.BagReader(sys.argv[1])
    decoded = sum(1 for _ in reader.messages())
    print(decoded, dict(reader.skipped))
"""


def test_gigabyte_claims_read_under_an_address_space_limit(tmp_path: Path) -> None:
    """C allocations count too: the reader runs with 512 MiB more address space than idle."""
    scan = bytearray(dds.serialize(msgs.LaserScan(ranges=[1.0, 2.0, 3.0])))
    scan[48:52] = struct.pack('<I', 0x7FFFFFFF)
    folder = write_bag(tmp_path / 'bag', raw_scan=bytes(scan))
    (mcap_path,) = folder.glob('*.mcap')
    data = bytearray(mcap_path.read_bytes())
    chunk = record_offsets(bytes(data), mcap_scan.CHUNK)[1]
    data[chunk + 9 + 16:chunk + 9 + 24] = struct.pack('<Q', (1 << 64) - 1)
    mcap_path.write_bytes(bytes(data))
    env = {**os.environ, 'QRL_NAV_TRANSPORT': 'dds',
           'PYTHONPATH': str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', '')}
    idle = subprocess.run(
        [sys.executable, '-c', 'import resource; from qrl_nav import bag; from qrl_nav.'
         'transport import dds_msgs; print(open("/proc/self/statm").read().split()[0])'],
        env=env, cwd=REPO, capture_output=True, text=True, check=True, timeout=60)
    limit = int(idle.stdout.split()[-1]) * resource.getpagesize() + (512 << 20)
    result = subprocess.run([sys.executable, '-c', textwrap.dedent(GIGABYTE_READER),
                             str(folder), str(limit)], env=env, cwd=REPO, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "'damaged chunks': 1" in result.stdout
    assert "'undecodable messages on /scan': 1" in result.stdout


# ----------------------------------------------------------------------------- metadata

EXAMPLE_FILES = (next(EXAMPLE.glob('*.mcap')).read_bytes(),
                 (EXAMPLE / 'metadata.yaml').read_bytes())


LIES = {
    'file outside': ('relative_file_paths', ['../../etc/passwd']),
    'absolute file': ('relative_file_paths', ['/etc/passwd']),
    'two files': ('relative_file_paths', ['a_0.mcap', 'b_0.mcap']),
    'missing file': ('relative_file_paths', ['gone_0.mcap']),
    'file not a string': ('relative_file_paths', [{'path': 'x'}]),
    'not mcap': ('storage_identifier', 'sqlite3'),
}


@pytest.mark.parametrize('lie', sorted(LIES))
def test_metadata_lying_about_its_files_is_a_bag_error(tmp_path: Path, lie: str) -> None:
    folder = write_bag(tmp_path / 'bag')
    document = yaml.safe_load((folder / 'metadata.yaml').read_text())
    key, value = LIES[lie]
    document['rosbag2_bagfile_information'][key] = value
    (folder / 'metadata.yaml').write_text(yaml.safe_dump(document))
    with pytest.raises(BagError, match=r'metadata|single-file MCAP|outside the bag'):
        bag.BagReader(folder)


@SETTINGS
@given(total=st.one_of(st.integers(-5, 10 ** 12), st.text(max_size=5), st.none()),
       scans=st.one_of(st.integers(-5, 10 ** 12), st.lists(st.integers(), max_size=3)),
       extra=st.booleans())
@example(total=122, scans=0, extra=True)  # the example bag's true total, a lying files[0]
def test_metadata_lying_about_counts_is_read_with_warnings(tmp_path: Path, total, scans,
                                                           extra: bool) -> None:
    folder = planted(tmp_path, 'bag', *EXAMPLE_FILES)
    document = yaml.safe_load((folder / 'metadata.yaml').read_text())
    info = document['rosbag2_bagfile_information']
    true_total = info['message_count']  # what the example bag holds (its metadata is true)
    info['message_count'] = total
    topics = info['topics_with_message_count']
    next(t for t in topics if t['topic_metadata']['name'] == '/scan')['message_count'] = scans
    if extra:
        topics.append({'topic_metadata': {'name': '/ghost', 'type': 'std_msgs/msg/Bool'},
                       'message_count': 7})
        info['files'][0].update(path='other_0.mcap', message_count=3)
    (folder / 'metadata.yaml').write_text(yaml.safe_dump(document))
    result = read_all(folder)
    warned = ' '.join(result['info']['warnings'])
    assert result['decoded'] == true_total and result['skipped'] == {}
    # the top-level count's own warning: extra's files[0] entry has a message_count too
    assert (('metadata.yaml says message_count' in warned)
            == (total != true_total or isinstance(total, bool)))
    assert ('on /scan' in warned) == (scans != 17)
    assert ('/ghost' in warned) == extra
    assert ("files[0] names 'other_0.mcap'" in warned) == extra
    assert ('files[0] says message_count 3,' in warned) == extra


@pytest.mark.parametrize('text', ['[1, 2', 'just text', '- a list',
                                  'rosbag2_bagfile_information: 3', '\xff\xfe'])
def test_metadata_that_is_not_rosbag2_is_a_bag_error(tmp_path: Path, text: str) -> None:
    folder = planted(tmp_path, 'bag', *EXAMPLE_FILES)
    (folder / 'metadata.yaml').write_bytes(text.encode('latin-1'))
    with pytest.raises(BagError, match=r'metadata\.yaml: not'):
        bag.BagReader(folder)
