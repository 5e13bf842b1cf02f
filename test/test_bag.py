# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Bags: written by qrl_nav, read back by rosbags and mcap_ros2; truncation and recovery."""

import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from node_processes import domain_id
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
import yaml

from qrl_nav import bag
from qrl_nav.errors import BagError
from qrl_nav.transport import dds
from qrl_nav.transport import dds_msgs as msgs
from qrl_nav.transport.common import ns_to_time
from qrl_nav.transport.msg_defs import type_hash

REPO = Path(__file__).resolve().parent.parent
START_NS = 1_700_000_000_000_000_000
STEP_NS = 500_000_000
STEPS = 40


@pytest.fixture(autouse=True)
def dds_backend(monkeypatch):
    """Bag code serializes through the transport: pin the DDS backend (no participant)."""
    monkeypatch.setenv('QRL_NAV_TRANSPORT', 'dds')


def scan_at(step: int):
    scan = msgs.LaserScan(angle_min=-math.pi / 4, angle_max=math.pi / 4,
                          angle_increment=math.pi / 4, range_max=3.5,
                          ranges=[0.5 + step / 100, 1.0, math.inf])
    scan.header.stamp = ns_to_time(START_NS + step * STEP_NS, msgs.Time)
    scan.header.frame_id = 'base_scan'
    return scan


def odom_at(step: int):
    odom = msgs.Odometry(child_frame_id='base_link')
    odom.header.frame_id = 'odom'
    odom.pose.pose.position.x = 0.5 + 0.01 * step
    odom.pose.pose.position.y = 0.5
    odom.twist.twist.linear.x = 0.2
    return odom


def write_episode(path: Path, steps: int = STEPS, **kwargs) -> None:
    with bag.BagWriter(path, custom_data={'qrl_nav.maze': '3x3'}, **kwargs) as writer:
        writer.add_topic('/scan', msgs.LaserScan, 'sensor')
        writer.add_topic('/odom', msgs.Odometry)
        writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist')
        for step in range(steps):
            stamp_ns = START_NS + step * STEP_NS
            writer.write('/scan', scan_at(step), stamp_ns)
            writer.write('/odom', odom_at(step), stamp_ns + 1000)
            writer.write('/cmd_vel', msgs.Twist(angular=msgs.Vector3(z=0.1 * step)),
                         stamp_ns + 2000)


def test_rosbags_reads_the_bag(tmp_path):
    write_episode(tmp_path / 'episode')
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([tmp_path / 'episode'], default_typestore=typestore) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {'/scan': STEPS, '/odom': STEPS, '/cmd_vel': STEPS}
        digests = {c.topic: c.digest for c in reader.connections}
        assert digests['/scan'] == type_hash('sensor_msgs/msg/LaserScan')
        scan_qos = [c for c in reader.connections if c.topic == '/scan'][0]
        assert scan_qos.ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'
        scans = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                 if c.topic == '/scan']
    assert scans[3].header.frame_id == 'base_scan'
    assert scans[3].header.stamp.sec == (START_NS + 3 * STEP_NS) // 10**9
    assert list(scans[3].ranges) == pytest.approx([0.53, 1.0, math.inf])


def test_mcap_ros2_decodes_the_bag(tmp_path):
    write_episode(tmp_path / 'episode')
    with open(tmp_path / 'episode' / 'episode_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        odom_schema = [s for s in summary.schemas.values() if s.name == 'nav_msgs/msg/Odometry']
        assert b'\nMSG: geometry_msgs/Quaternion\n' in odom_schema[0].data
        for channel in summary.channels.values():
            assert yaml.safe_load(channel.metadata['offered_qos_profiles'])[0]['history'] == (
                'keep_last')
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        odoms = [decoded for _, _, _, decoded in reader.iter_decoded_messages(topics=['/odom'])]
    assert len(odoms) == STEPS
    assert odoms[-1].pose.pose.position.x == pytest.approx(0.5 + 0.01 * (STEPS - 1))
    assert odoms[-1].child_frame_id == 'base_link'


def test_metadata_yaml_and_own_reader(tmp_path):
    write_episode(tmp_path / 'episode')
    info = yaml.safe_load((tmp_path / 'episode' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['episode_0.mcap']
    assert info['message_count'] == 3 * STEPS
    assert info['starting_time']['nanoseconds_since_epoch'] == START_NS
    assert info['duration']['nanoseconds'] == (STEPS - 1) * STEP_NS + 2000
    assert info['custom_data'] == {'qrl_nav.maze': '3x3'}
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    scan = topics['/scan']
    assert scan['message_count'] == STEPS
    assert scan['topic_metadata']['type'] == 'sensor_msgs/msg/LaserScan'
    assert scan['topic_metadata']['serialization_format'] == 'cdr'
    assert scan['topic_metadata']['type_description_hash'] == type_hash(
        'sensor_msgs/msg/LaserScan')
    assert scan['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    assert scan['topic_metadata']['offered_qos_profiles'][0]['depth'] == 5
    assert topics['/odom']['topic_metadata']['offered_qos_profiles'][0]['reliability'] == (
        'reliable')

    reader = bag.BagReader(tmp_path / 'episode')
    assert reader.topics() == {'/scan': 'sensor_msgs/msg/LaserScan',
                               '/odom': 'nav_msgs/msg/Odometry',
                               '/cmd_vel': 'geometry_msgs/msg/Twist'}
    assert reader.info()['topics']['/odom']['count'] == STEPS
    assert reader.info()['duration_s'] == pytest.approx(((STEPS - 1) * STEP_NS + 2000) / 1e9)
    messages = list(reader.messages(['/cmd_vel']))
    assert [m.angular.z for _, _, m in messages] == pytest.approx([0.1 * s for s in range(STEPS)])
    assert bag.odom_path(tmp_path / 'episode')[2] == pytest.approx((0.52, 0.5))


def test_bad_bags_give_clear_errors(tmp_path):
    with pytest.raises(BagError, match='no such bag'):
        bag.BagReader(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='not a rosbag2 bag'):
        bag.BagReader(tmp_path / 'empty')
    write_episode(tmp_path / 'cut', flush_interval_s=0, chunk_size=1024)
    mcap_path = tmp_path / 'cut' / 'cut_0.mcap'
    data = mcap_path.read_bytes()
    mcap_path.write_bytes(data[:len(data) * 2 // 3])
    with pytest.raises(BagError, match=r'cut_0\.mcap is truncated.*qrl-nav bag recover'):
        bag.BagReader(tmp_path / 'cut')
    with pytest.raises(BagError, match='already exists'):
        bag.BagWriter(tmp_path / 'cut')


def test_recover_keeps_complete_chunks(tmp_path):
    write_episode(tmp_path / 'cut', flush_interval_s=0, chunk_size=1024)
    mcap_path = tmp_path / 'cut' / 'cut_0.mcap'
    data = mcap_path.read_bytes()
    mcap_path.write_bytes(data[:len(data) // 2])
    result = bag.recover_bag(tmp_path / 'cut')
    assert 0 < result['messages'] < 3 * STEPS
    assert result['bytes_dropped'] > 0
    reader = bag.BagReader(tmp_path / 'cut')
    kept = [m.pose.pose.position.x for _, _, m in reader.messages(['/odom'])]
    assert kept == pytest.approx([0.5 + 0.01 * s for s in range(len(kept))])  # a prefix
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([tmp_path / 'cut'], default_typestore=typestore) as rosbags_reader:
        assert sum(c.msgcount for c in rosbags_reader.connections) == result['messages']


# Writes /odom with x = message index; prints the count after each flush (a closed chunk).
RECORDER = """
import sys
from qrl_nav import bag
from qrl_nav.transport import dds_msgs as msgs
writer = bag.BagWriter(sys.argv[1], chunk_size=1 << 20, flush_interval_s=0)
writer.add_topic('/odom', msgs.Odometry)
for index in range(1_000_000):
    odom = msgs.Odometry()
    odom.pose.pose.position.x = float(index)
    writer.write('/odom', odom, 1_000_000_000 + index)
    if index % 50 == 49:
        writer.flush()
        print(index + 1, flush=True)
"""


def test_sigkilled_recorder_loses_at_most_its_last_chunk(tmp_path):
    env = dict(os.environ, QRL_NAV_TRANSPORT='dds',
               PYTHONPATH=str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    recorder = subprocess.Popen(
        [sys.executable, '-c', textwrap.dedent(RECORDER), str(tmp_path / 'killed')], env=env,
        stdout=subprocess.PIPE, text=True, cwd=REPO)
    flushed = 0
    try:
        while flushed < 300:
            line = recorder.stdout.readline()
            assert line, 'recorder exited early'
            flushed = int(line)
    finally:
        recorder.send_signal(signal.SIGKILL)
        recorder.communicate(timeout=10)
    with pytest.raises(BagError, match='truncated'):
        bag.BagReader(tmp_path / 'killed')
    result = bag.recover_bag(tmp_path / 'killed')
    assert result['messages'] >= flushed  # everything flushed before the kill survived
    kept = [m.pose.pose.position.x for _, _, m in bag.BagReader(tmp_path / 'killed').messages()]
    assert kept == [float(i) for i in range(len(kept))]
    info = yaml.safe_load((tmp_path / 'killed' / 'metadata.yaml').read_text())
    assert info['rosbag2_bagfile_information']['message_count'] == len(kept)


def test_serialize_matches_writer(tmp_path):
    # write() is write_raw(transport.serialize(msg)): the stored bytes are the CDR bytes.
    with bag.BagWriter(tmp_path / 'raw') as writer:
        writer.add_topic('/cmd_vel', msgs.Twist)
        writer.write_raw('/cmd_vel', dds.serialize(msgs.Twist(linear=msgs.Vector3(x=1.0))), 5)
    (_, _, data), = bag.BagReader(tmp_path / 'raw').raw_messages()
    assert dds.deserialize(data, msgs.Twist).linear.x == 1.0


SHIPPED_BAGS = sorted(path.parent for path in (REPO / 'bags').glob('*/metadata.yaml'))


@pytest.mark.parametrize('bag_dir', SHIPPED_BAGS, ids=lambda path: path.name)
def test_shipped_bags_read_by_rosbags_and_mcap_ros2(bag_dir):
    ours = bag.BagReader(bag_dir).info()
    assert ours['size_bytes'] < 1_000_000
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag_dir], default_typestore=typestore) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
    assert counts == {topic: entry['count'] for topic, entry in ours['topics'].items()}
    with open(bag_dir / ours['file'], 'rb') as stream:
        decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()])
                       .iter_decoded_messages())
    assert len(decoded) == ours['message_count']


# Counts what arrives per topic until /clock and /odom have argv[1] samples, or for 20 s.
LISTENER = """
import json, sys, time
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init()
node = transport.Node('listener')
counts = {'/clock': 0, '/odom': 0, '/scan': 0}
def counter(topic):
    def callback(msg):
        counts[topic] += 1
    return callback
node.create_subscription(msgs.Clock, '/clock', counter('/clock'), transport.RELIABLE_QOS)
node.create_subscription(msgs.Odometry, '/odom', counter('/odom'), transport.RELIABLE_QOS)
node.create_subscription(msgs.LaserScan, '/scan', counter('/scan'), transport.SENSOR_QOS)
print('ready', flush=True)
deadline = time.monotonic() + 20
while min(counts['/clock'], counts['/odom']) < int(sys.argv[1]) and (
        time.monotonic() < deadline):
    transport.spin_once(node, 0.05)
print(json.dumps(counts), flush=True)
"""


@pytest.mark.dds
def test_replay_republishes_over_dds(tmp_path):
    example = SHIPPED_BAGS[0]
    counts = bag.BagReader(example).info()['topics']
    env = dict(os.environ, QRL_NAV_TRANSPORT='dds', QRL_NAV_DDS_TAG=f'replay_{os.getpid()}',
               PYTHONPATH=str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    env.pop('CYCLONEDDS_URI', None)
    domain = domain_id('test_replay_republishes_over_dds')
    listener = subprocess.Popen(
        [sys.executable, '-c', LISTENER, str(counts['/clock']['count'])],
        env=dict(env, ROS_DOMAIN_ID=domain), stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        assert listener.stdout.readline().strip() == 'ready'
        replay = subprocess.run(
            [sys.executable, '-m', 'qrl_nav.cli', 'bag', 'replay', str(example), '--rate', '8',
             '--topics', '/clock', '/odom', '/scan', '--domain-id', domain],
            env=env, capture_output=True, text=True, timeout=30, cwd=REPO)
        assert replay.returncode == 0, replay.stderr
        assert 'replayed' in replay.stdout
        received = json.loads(listener.communicate(timeout=30)[0].strip().splitlines()[-1])
    finally:
        if listener.poll() is None:
            listener.kill()
            listener.communicate()
    assert received['/clock'] == counts['/clock']['count']
    assert received['/odom'] == counts['/odom']['count']
    assert received['/scan'] >= counts['/scan']['count'] - 2  # best effort


def test_reads_a_bag_rosbags_wrote_with_a_foreign_type(tmp_path):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    string_type = typestore.types['std_msgs/msg/String']
    vector_type = typestore.types['geometry_msgs/msg/Vector3']
    twist_type = typestore.types['geometry_msgs/msg/Twist']
    with Writer(tmp_path / 'other', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        chatter = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=typestore)
        cmd_vel = writer.add_connection('/cmd_vel', 'geometry_msgs/msg/Twist',
                                        typestore=typestore)
        for step in range(3):
            writer.write(chatter, 10 + step, typestore.serialize_cdr(
                string_type(data=f'hello {step}'), 'std_msgs/msg/String'))
            twist = twist_type(linear=vector_type(x=0.5 * step, y=0.0, z=0.0),
                               angular=vector_type(x=0.0, y=0.0, z=-1.0))
            writer.write(cmd_vel, 20 + step, typestore.serialize_cdr(
                twist, 'geometry_msgs/msg/Twist'))
    reader = bag.BagReader(tmp_path / 'other')
    assert reader.topics() == {'/chatter': 'std_msgs/msg/String',
                               '/cmd_vel': 'geometry_msgs/msg/Twist'}
    assert reader.info()['topics']['/chatter']['count'] == 3
    decoded = [(topic, stamp, msg.linear.x) for topic, stamp, msg in reader.messages()]
    assert decoded == [('/cmd_vel', 20, 0.0), ('/cmd_vel', 21, 0.5), ('/cmd_vel', 22, 1.0)]
    with pytest.raises(BagError, match='cannot decode /chatter'):
        list(reader.messages(['/chatter']))
