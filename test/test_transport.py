# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The DDS transport between real processes on loopback, and its argument parsing.

No participant is ever created in the pytest process (other tests may fork): every DDS
endpoint lives in a subprocess with its own ROS_DOMAIN_ID and Discovery Tag.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time
from types import SimpleNamespace

from node_processes import domain_id
import pytest

from qrl_nav.errors import ConfigError
from qrl_nav.transport import dds, dds_params, ros_args
from qrl_nav.transport.msg_defs import type_hash
from qrl_nav.transport.parameters import ParameterStore

REPO = Path(__file__).resolve().parent.parent

# Echoes /scan (sensor QoS) on /scan_back and /cmd_vel (reliable) on /cmd_vel_back.
ECHO_NODE = """
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init()
node = transport.Node('echo')
scan_back = node.create_publisher(msgs.LaserScan, '/scan_back', transport.SENSOR_QOS)
cmd_back = node.create_publisher(msgs.Twist, 'cmd_vel_back', transport.RELIABLE_QOS)
node.create_subscription(msgs.LaserScan, '/scan', scan_back.publish, transport.SENSOR_QOS)
node.create_subscription(msgs.Twist, '/cmd_vel', cmd_back.publish, 10)
print('ready', flush=True)
try:
    transport.spin(node)
except (KeyboardInterrupt, transport.ExternalShutdownException):
    print('spin ended', flush=True)
finally:
    node.destroy_node()
    transport.try_shutdown()
    print('finally ran', flush=True)
"""

# Publishes until both echoes come back; reports them, the echo's endpoints and QoS matches.
PING_NODE = """
import json, math, time
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
from cyclonedds.core import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from qrl_nav import transport
from qrl_nav.transport import dds, msgs
transport.init()
node = transport.Node('ping')
scans, twists, reliable_scans = [], [], []
scan_pub = node.create_publisher(msgs.LaserScan, '/scan', transport.SENSOR_QOS)
cmd_pub = node.create_publisher(msgs.Twist, '/cmd_vel', transport.RELIABLE_QOS)
node.create_subscription(msgs.LaserScan, '/scan_back', scans.append, transport.SENSOR_QOS)
node.create_subscription(msgs.Twist, '/cmd_vel_back', twists.append, transport.RELIABLE_QOS)
# A reliable reader must not match a best-effort writer (ROS 2's rule too).
reliable = node.create_subscription(msgs.LaserScan, '/scan_back', reliable_scans.append,
                                    transport.RELIABLE_QOS)
scan = msgs.LaserScan(angle_min=-math.pi, angle_max=math.pi, range_max=3.5,
                      ranges=[0.5, 1.25, math.inf], intensities=[1.0, 2.0, 3.0])
scan.header.frame_id = 'base_scan'
scan.header.stamp = transport.ns_to_time(1_500_000_123)
twist = msgs.Twist(linear=msgs.Vector3(x=0.25), angular=msgs.Vector3(z=-1.5))
deadline = time.monotonic() + 15
while (not scans or not twists) and time.monotonic() < deadline:
    scan_pub.publish(scan)
    cmd_pub.publish(twist)
    transport.spin_once(node, 0.05)
endpoints = {}
for sample in BuiltinDataReader(dds.participant(), BuiltinTopicDcpsPublication).take(N=100):
    if sample.topic_name.endswith('_back'):
        endpoints[sample.topic_name] = {
            'type_name': sample.type_name, 'guid': sample.key.hex,
            'user_data': sample.qos[Policy.Userdata].data.decode(),
            'best_effort': sample.qos[Policy.Reliability] == Policy.Reliability.BestEffort}
# The ROS 2 graph: the echo participant lists node 'echo' and its writers' GUIDs.
graph_qos = Qos(Policy.Reliability.Reliable(0), Policy.Durability.TransientLocal,
                Policy.DataRepresentation(use_cdrv0_representation=True))
graph_reader = DataReader(dds.participant(), Topic(
    dds.participant(), 'ros_discovery_info', msgs.ParticipantEntitiesInfo), qos=graph_qos)
graph = {}
deadline = time.monotonic() + 5
while 'echo' not in graph and time.monotonic() < deadline:
    for info in graph_reader.take(N=10):
        for node_info in getattr(info, 'node_entities_info_seq', []):
            graph[node_info.node_name] = sorted(
                bytes(gid.data).hex() for gid in node_info.writer_gid_seq)
    time.sleep(0.05)
print(json.dumps({
    'scan': scans and [scans[-1].header.frame_id, scans[-1].header.stamp.sec,
                       scans[-1].header.stamp.nanosec, scans[-1].ranges,
                       scans[-1].intensities, scans[-1].range_max],
    'twist': twists and [twists[-1].linear.x, twists[-1].angular.z],
    'reliable_reader_matches': reliable.get_publisher_count(),
    'endpoints': endpoints, 'graph': graph}))
node.destroy_node()
transport.shutdown()
"""

PARAM_NODE = """
import json, sys
from qrl_nav import transport
transport.init(sys.argv)
node = transport.Node('agent_node')
values = {name: node.declare_parameter(name, default).value for name, default in
          [('max_range', 3.5), ('maze', 'maze_3x3'), ('rate', 2.0), ('noise', 0.1),
           ('lockstep', False), ('angles', [0.0])]}
print(json.dumps(values))
node.destroy_node()
transport.shutdown()
"""

VICTIM_NODE = """
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init()
node = transport.Node('victim')
publisher = node.create_publisher(msgs.Twist, '/cmd_vel', 10)
print('ready', flush=True)
transport.spin(node)
"""

# Prints 'matched' once it sees the victim's writer, then how long until the writer is gone.
WATCHER_NODE = """
import time
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init()
node = transport.Node('watcher')
subscription = node.create_subscription(msgs.Twist, '/cmd_vel', lambda msg: None, 10)
while not subscription.get_publisher_count():
    transport.spin_once(node, 0.01)
print('matched', flush=True)
start = time.monotonic()
while subscription.get_publisher_count() and time.monotonic() - start < 15:
    transport.spin_once(node, 0.01)
print(f'{time.monotonic() - start:.3f}', flush=True)
"""

# Publishes one Twist once matched, then deletes its writer (which disposes the instance).
LEAVING_NODE = """
import time
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init()
node = transport.Node('leaving')
publisher = node.create_publisher(msgs.Twist, '/cmd_vel', 10)
while not publisher.get_subscription_count():
    transport.spin_once(node, 0.01)
publisher.publish(msgs.Twist(linear=msgs.Vector3(x=1.0)))
time.sleep(0.5)
node.destroy_node()
transport.shutdown()
"""

# Its cleanup takes a while; a second SIGINT (ros2 launch sends one after the terminal's)
# must not cut it short.
SLOW_CLEANUP_NODE = """
import time
from qrl_nav import transport
transport.init()
node = transport.Node('slow')
print('ready', flush=True)
try:
    transport.spin(node)
except (KeyboardInterrupt, transport.ExternalShutdownException):
    print('spin ended', flush=True)
finally:
    time.sleep(1.0)
    node.destroy_node()
    transport.try_shutdown()
    print('cleanup done', flush=True)
"""

# Reports what the reader took (Twist or InvalidSample) and what reached the callback.
COUNTING_NODE = """
import json, time
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init()
node = transport.Node('counting')
callbacks, taken = [], []
subscription = node.create_subscription(msgs.Twist, '/cmd_vel', callbacks.append, 10)
from qrl_nav.transport import cyclone_raw
raw_take = cyclone_raw.take  # what the subscription takes: (bytes, sample info) pairs
def take(reader, mask, n):
    pairs = raw_take(reader, mask, n)
    taken.extend('Twist' if info.valid_data else 'InvalidSample' for _, info in pairs)
    return pairs
cyclone_raw.take = take
deadline = time.monotonic() + 15
while 'InvalidSample' not in taken and time.monotonic() < deadline:
    transport.spin_once(node, 0.05)
print(json.dumps({'taken': taken, 'callbacks': [type(m).__name__ for m in callbacks]}))
"""


@pytest.fixture
def dds_env(tmp_path, request):
    """Return an environment with its own domain id, Discovery Tag and the loopback config."""
    env = dict(os.environ)
    env.pop('CYCLONEDDS_URI', None)  # each child must select the shipped loopback config
    env['ROS_DOMAIN_ID'] = domain_id(request.node.name)
    env['QRL_NAV_DDS_TAG'] = f'qrl_nav_test_{os.getpid()}_{request.node.name}'
    env['QRL_NAV_TRANSPORT'] = 'dds'
    env['PYTHONPATH'] = str(REPO) + os.pathsep + env.get('PYTHONPATH', '')
    return env


def start(code: str, env: dict, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', textwrap.dedent(code), *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO)


def wait_for_line(process: subprocess.Popen, expected: str, timeout_s: float = 20) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if line.strip() == expected:
            return
        if not line and process.poll() is not None:
            break
    process.kill()
    pytest.fail(f'child never printed {expected!r}: {process.stderr.read()}')


@pytest.mark.dds
def test_round_trip_qos_typehash_and_sigterm(dds_env):
    echo = start(ECHO_NODE, dds_env)
    try:
        wait_for_line(echo, 'ready')
        ping = subprocess.run([sys.executable, '-c', PING_NODE], env=dds_env, cwd=REPO,
                              capture_output=True, text=True, timeout=40)
        assert ping.returncode == 0, ping.stderr
        report = json.loads(ping.stdout.strip().splitlines()[-1])
        assert report['scan'] == ['base_scan', 1, 500_000_123, [0.5, 1.25, float('inf')],
                                  [1.0, 2.0, 3.0], 3.5]
        assert report['twist'] == [0.25, -1.5]
        assert report['reliable_reader_matches'] == 0
        scan_back = report['endpoints']['rt/scan_back']
        assert scan_back['type_name'] == 'sensor_msgs::msg::dds_::LaserScan_'
        assert scan_back['user_data'] == f'typehash={type_hash("sensor_msgs/msg/LaserScan")};'
        assert scan_back['best_effort']
        cmd_back = report['endpoints']['rt/cmd_vel_back']
        assert cmd_back['user_data'] == f'typehash={type_hash("geometry_msgs/msg/Twist")};'
        assert not cmd_back['best_effort']
        # the node's writers: its two topics' and the reply writer of each parameter service
        graph = report['graph']['echo']
        assert {scan_back['guid'], cmd_back['guid']} <= set(graph)
        assert len(graph) == 2 + len(dds_params.SERVICES)
        echo.send_signal(signal.SIGTERM)
        out, err = echo.communicate(timeout=10)
        assert echo.returncode == 0, err
        assert out.split() == ['spin', 'ended', 'finally', 'ran']
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.communicate()


@pytest.mark.dds
def test_a_second_sigint_does_not_cut_the_cleanup_short(dds_env):
    slow = start(SLOW_CLEANUP_NODE, dds_env)
    try:
        wait_for_line(slow, 'ready')
        time.sleep(0.5)  # spinning now
        slow.send_signal(signal.SIGINT)
        time.sleep(0.3)  # in the finally block now
        slow.send_signal(signal.SIGINT)
        out, err = slow.communicate(timeout=20)
        assert slow.returncode == 0, err
        assert out.split('\n')[-3:-1] == ['spin ended', 'cleanup done'], out + err
    finally:
        if slow.poll() is None:
            slow.kill()
            slow.communicate()


@pytest.mark.dds
def test_parameters_from_ros_args_and_params_file(dds_env, tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text(textwrap.dedent("""
        /**:
          ros__parameters:
            rate: 5.0
            noise: 0.3
        agent_node:
          ros__parameters:
            maze: maze_4x4
            noise: 0.2
            angles: [-0.785, 0.0, 0.785]
        other_node:
          ros__parameters:
            max_range: 99.0
    """))
    result = subprocess.run(
        [sys.executable, '-c', PARAM_NODE, '--ros-args', '--params-file', str(params),
         '-p', 'max_range:=2', '-p', 'lockstep:=true', '-p', 'noise:=0.9',
         '-p', 'other_node:rate:=7.0'],
        env=dds_env, cwd=REPO, capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    # As in rclpy: -p updates the file's /** entry, which agent_node's entry follows and so
    # beats; an int override of a float parameter widens; '-p other_node:...' is not ours.
    assert json.loads(result.stdout) == {
        'max_range': 2.0, 'maze': 'maze_4x4', 'rate': 5.0, 'noise': 0.2, 'lockstep': True,
        'angles': [-0.785, 0.0, 0.785]}


@pytest.mark.dds
def test_killed_peer_noticed_after_the_lease(dds_env):
    victim = start(VICTIM_NODE, dds_env)
    watcher = start(WATCHER_NODE, dds_env)
    try:
        wait_for_line(victim, 'ready')
        wait_for_line(watcher, 'matched')
        victim.send_signal(signal.SIGKILL)
        out, err = watcher.communicate(timeout=20)
        # The shipped config's LeaseDuration is 1 s (Cyclone's default: 10 s).
        assert 0.5 < float(out.split()[-1]) < 3.0, err
    finally:
        for process in (victim, watcher):
            if process.poll() is None:
                process.kill()
            process.communicate()


@pytest.mark.dds
def test_samples_without_valid_data_are_skipped(dds_env):
    counting = start(COUNTING_NODE, dds_env)
    leaving = start(LEAVING_NODE, dds_env)
    try:
        out, err = counting.communicate(timeout=30)
        assert counting.returncode == 0, err
        report = json.loads(out.strip().splitlines()[-1])
        assert report['taken'] == ['Twist', 'InvalidSample']  # the dispose, as DDS delivers it
        assert report['callbacks'] == ['Twist']
    finally:
        for process in (counting, leaving):
            if process.poll() is None:
                process.kill()
            process.communicate()


def test_parse_ros_args_rejects_bad_input(tmp_path):
    assert ros_args.parse_ros_args(['node', '-p', 'x:=1']) == ([], {})  # not after --ros-args
    overrides, remaps = ros_args.parse_ros_args(
        ['node', '--ros-args', '-p', 'x:=1', '-r', '/cmd_vel:=/robot/cmd_vel', '--', '-p'])
    assert overrides == [('/**', {'x': 1})]
    assert remaps == {'/cmd_vel': '/robot/cmd_vel'}
    with pytest.raises(ConfigError, match='expected name:=value'):
        ros_args.parse_ros_args(['--ros-args', '-p', 'x=1'])
    bad = tmp_path / 'bad.yaml'
    bad.write_text('agent_node:\n  rate: 1\n')
    with pytest.raises(ConfigError, match='no ros__parameters'):
        ros_args.parse_ros_args(['--ros-args', '--params-file', str(bad)])
    with pytest.raises(ConfigError, match='Wrong parameter type for rate'):
        ParameterStore('node').declare('rate', 1.0, override=(True, 'fast'))


def test_remaps_expand_both_names_as_rcl(monkeypatch):
    node = SimpleNamespace(namespace='/robot', name='sim_node')
    node.expand_topic = lambda topic: dds.Node.expand_topic(node, topic)
    monkeypatch.setattr(dds._state, 'remaps', {'__node': 'sim', 'cmd_vel': 'trainer/cmd_vel',
                                               '/scan': '/front/scan', '~/debug': 'dbg'})
    assert dds.Node.resolve_topic(node, 'cmd_vel') == '/robot/trainer/cmd_vel'
    assert dds.Node.resolve_topic(node, '/robot/cmd_vel') == '/robot/trainer/cmd_vel'
    assert dds.Node.resolve_topic(node, 'scan') == '/robot/scan'  # '/scan' is another name
    assert dds.Node.resolve_topic(node, '/scan') == '/front/scan'
    assert dds.Node.resolve_topic(node, '~/debug') == '/robot/dbg'
    assert dds.Node.resolve_topic(node, 'odom') == '/robot/odom'


def test_loopback_config_is_selected(monkeypatch):
    monkeypatch.delenv('CYCLONEDDS_URI', raising=False)
    uri = dds.select_loopback_config()
    text = dds.LOOPBACK_CONFIG.read_text()
    assert uri == dds.LOOPBACK_CONFIG.as_uri()
    assert '<NetworkInterface address="127.0.0.1"/>' in text  # loopback on every OS
    assert '<AllowMulticast>false</AllowMulticast>' in text
    assert '<Peer address="127.0.0.1"/>' in text
    monkeypatch.setenv('CYCLONEDDS_URI', 'file:///elsewhere.xml')
    assert dds.select_loopback_config() == 'file:///elsewhere.xml'


PRIVATE_NAMES_PROBE = """
import importlib
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from qrl_nav.transport import dds
from qrl_nav.transport.cyclone_raw import PRIVATE_NAMES
from qrl_nav.transport.dds_msgs import Bool
topic = Topic(dds.participant(), 'qrl_nav_private_names', Bool)
endpoints = {'DataWriter': DataWriter(dds.participant(), topic),
             'DataReader': DataReader(dds.participant(), topic)}
for name in PRIVATE_NAMES:
    owner, _, attribute = name.rpartition('.')
    holder = endpoints.get(owner) or importlib.import_module(owner)
    print(name, hasattr(holder, attribute))
"""


def test_the_private_cyclonedds_names_the_backend_uses_still_exist(dds_env):
    """An upgrade of cyclonedds that removes one fails here, by name."""
    from qrl_nav.transport.cyclone_raw import PRIVATE_NAMES
    result = subprocess.run([sys.executable, '-c', PRIVATE_NAMES_PROBE], env=dds_env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr[-2000:]
    found = dict(line.rsplit(' ', 1) for line in result.stdout.splitlines())
    assert set(found) == set(PRIVATE_NAMES)
    gone = [name for name, present in found.items() if present != 'True']
    assert not gone, f'cyclonedds no longer has {gone}: update qrl_nav/transport/cyclone_raw.py'
