# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Hostile messages through real processes over DDS: the nodes stay up and never publish NaN.

Two agent_node processes (one deployed: ``accept_policy_weights`` false; one trusting:
true) get every case of ``hostile_driver.py`` from a third process: oversized arrays (a
LaserScan of 10^7 rays, a weight vector of 10^7 floats, a 10 MiB frame id), length
prefixes that lie, NaN and inf in ranges, layout, orientation and twist, stamps at the
ends of the int32 range, weight vectors of the wrong length or with NaN, and a flood. A
sim_node in lockstep gets hostile commands and resets. What must hold: every command is
finite, unusable input gives zero, good input after it drives again, the watchdog zeroes
the robot when the input stops, memory does not grow with what was sent, and the logs
say what was refused without repeating themselves. The slow variant floods for 2 minutes.
"""

import json
import math
from pathlib import Path
import re

from node_processes import REPO
import pytest

pytestmark = pytest.mark.dds
DRIVER = Path(__file__).resolve().parent / 'hostile_driver.py'
STOP_AFTER_S = 1.5  # the 0.5 s watchdog has long fired by then
MIB = 1024


def commands_between(commands: list, start: float, end: float) -> list:
    return [(x, z) for t, x, z in commands if start <= t < end]


@pytest.mark.parametrize('flood_s', [3.0, pytest.param(120.0, marks=pytest.mark.slow)])
def test_agents_survive_hostile_messages(procs, tmp_path, flood_s):
    agent_args = ('qrl_nav.nodes.agent_node', '--ros-args', '-p', 'policy:=c_7_7',
                  '-p', 'allow_untrained:=true',
                  '-p', 'rate_hz:=20.0', '-p', 'watchdog_timeout_s:=0.5')
    deployed = procs.start('deployed', *agent_args)
    trusting = procs.start('trusting', *agent_args, '-p', 'accept_policy_weights:=true',
                           '-r', 'cmd_vel:=/cmd_vel_trusting', '-r', '__node:=trusting_agent')
    out = tmp_path / 'driver.json'
    # The intruder is not bound by our config: it sends samples over its MaxSampleSize.
    shipped = (REPO / 'qrl_nav' / 'config' / 'cyclonedds_loopback.xml').read_text()
    assert '<MaxSampleSize>8MiB</MaxSampleSize>' in shipped
    unbounded = tmp_path / 'intruder.xml'
    unbounded.write_text(re.sub(r'<Internal>.*</Internal>', '', shipped, flags=re.S))
    procs.start('driver', str(out), str(deployed.pid), str(trusting.pid),
                code=DRIVER.read_text(), env={'CYCLONEDDS_URI': unbounded.as_uri(),
                                              'HOSTILE_FLOOD_S': str(flood_s)})
    assert procs.wait('driver', 150 + flood_s) == 0, procs.logs()
    result = json.loads(out.read_text())
    marks, phases = result['marks'], result['phases']
    ends = {name: marks[following] for name, following in zip(phases, phases[1:] + ['stop'])}
    assert deployed.poll() is None and trusting.poll() is None, procs.logs()

    for agent in ('deployed', 'trusting'):
        commands = result['commands'][agent]
        assert len(commands) > 100, (agent, len(commands))
        assert all(math.isfinite(x) and math.isfinite(z) for _, x, z in commands)
        for phase in result['zero_only']:
            # Once the phase's input reached the agent (its first zero), only zeros.
            seen = commands_between(commands, marks[phase], ends[phase])
            assert (0.0, 0.0) in seen, (agent, phase, seen)
            after = seen[seen.index((0.0, 0.0)):]
            assert all(c == (0.0, 0.0) for c in after), (agent, phase, seen)
        for phase in result['driving']:
            seen = commands_between(commands, marks[phase], ends[phase])
            assert any(c != (0.0, 0.0) for c in seen), (agent, phase, seen)
        # The watchdog: once the input stops, zero (and only zero) after its timeout.
        late = commands_between(commands, marks['stop'] + STOP_AFTER_S, math.inf)
        assert late and all(c == (0.0, 0.0) for c in late), (agent, late)

    # Memory: samples over 8 MiB are dropped by Cyclone as they arrive (MaxSampleSize in
    # the loopback config), larger weight vectors than the actor's before decoding; the
    # flood leaves nothing behind.
    memory = result['memory']
    for index, agent in enumerate(('deployed', 'trusting')):
        peak = memory['end'][index]['VmHWM'] - memory['good'][index]['VmRSS']
        assert peak < 100 * MIB, (agent, memory)
        grown = memory['end'][index]['VmRSS'] - memory['flood'][index]['VmRSS']
        assert grown < 20 * MIB, (agent, memory)

    deployed_log = (procs.log_dir / 'deployed.err').read_text()
    trusting_log = (procs.log_dir / 'trusting.err').read_text()
    writer = result['weights_writer']
    # The deployed agent refused every weight vector; logged once, with the sender.
    refusals = re.findall(r'refused policy_weights from (.*?): (.*?) \((\d+) refused so far\)',
                          deployed_log)
    duration_s = marks['stop'] - marks['good']
    assert refusals and len(refusals) <= 1 + duration_s / 10, refusals  # once per 10 s
    assert refusals[0][0] == f'writer {writer} of participant {refusals[0][0][-32:]}'
    assert refusals[0][1] == 'accept_policy_weights is false'
    assert 'policy weights update' not in deployed_log
    # The trusting agent took the three good vectors, named their writer, refused the rest.
    updates = re.findall(r'policy weights update (\d+) \(121 values\) from writer (\w+) ',
                         trusting_log)
    assert [int(n) for n, _ in updates] == [1, 2, 3] and {w for _, w in updates} == {writer}
    assert '120 values, the actor c_7_7 has 121' in trusting_log
    # Oversized messages were dropped undecoded, and said so without repeating themselves.
    for log in (deployed_log, trusting_log):
        assert re.search(r'dropping oversize \(40000016 > 8388608\) sample .* rt/policy_weights',
                         log), log
        assert re.search(r'dropping oversize \(10486468 > 8388608\) sample .* rt/odom', log), log
        assert re.search(r'/policy_weights: dropped a message from writer \w+ of participant '
                         r'\w+ \(1 dropped so far\): std_msgs/msg/Float32MultiArray: '
                         r'400,016 bytes, more than the 4,596 this subscription takes', log), log
        assert len(re.findall('dropped a message', log)) == 1, log  # once per topic per 10 s
        assert log.count('unusable observation') <= 12, log  # throttled to 1 per s
    assert result['flood_messages'] > 1000 * flood_s  # scans, odometry and short weights


def test_receivers_drop_lying_and_oversized_bytes_before_decoding():
    """What every subscription does with its bytes (both backends share the Receiver)."""
    import struct

    from qrl_nav.transport import dds, dds_msgs
    from qrl_nav.transport.receive import Receiver

    received, warnings = [], []
    receiver = Receiver('/scan', dds_msgs.LaserScan, 'sensor_msgs/msg/LaserScan',
                        received.append, dds.deserialize, warnings.append, max_bytes=10**6)
    good = dds.serialize(dds_msgs.LaserScan(ranges=[2.0] * 360))
    empty = dds.serialize(dds_msgs.LaserScan())  # ..., uint32 0 ranges, uint32 0 intensities
    lying = empty[:-8] + struct.pack('<I', 2**31) + b'\0' * 64 + struct.pack('<I', 0)
    oversized = empty[:-8] + struct.pack('<I', 300_000) + b'\0' * 1_200_000 + b'\0' * 4
    for data in (good, lying, b'\0\1\0\0' * 3, b'junk', oversized, good):
        receiver(data, lambda: 'writer 7')
    assert len(received) == 2 and received[0].ranges == [2.0] * 360
    assert receiver.dropped == 4 and receiver.received == 2
    # one warning for the four (at most one per 10 s), naming the first cause
    assert len(warnings) == 1 and 'ranges needs 2147483648 x 4' in warnings[0]
    assert warnings[0].startswith('/scan: dropped a message from writer 7 (1 dropped so far)')
    receiver._warned_s = -math.inf  # as if 10 s had passed
    receiver(oversized, lambda: 'writer 7')
    assert '1,200,056 bytes, more than the 1,000,000' in warnings[-1]
    assert '(5 dropped so far)' in warnings[-1]

def test_sim_node_ignores_hostile_commands_and_resets(procs, tmp_path):
    """A lockstep sim_node: NaN/inf/stamped-elsewhere answers and bad resets change nothing."""
    procs.start('sim', 'sim_node.node', '--ros-args', '-p', 'lockstep:=true',
                '-p', 'cmd_type:=twist_stamped', '-p', 'scan_rays:=24',
                '-p', 'resend_period_s:=0.2')
    procs.start('driver', code=SIM_DRIVER)
    assert procs.wait('driver', 90) == 0, procs.logs()
    report = json.loads(procs.output('driver').strip().splitlines()[-1])
    assert procs.children['sim'].poll() is None, procs.logs()
    # Nothing hostile answered the pending observation: it was still resent, same stamp.
    assert report['pending_after_hostile'] == report['first']
    # A proper answer steps once (0.5 s of sim time); the odometry stays finite.
    assert report['after_answer'] == report['first'] + 500_000_000
    assert all(math.isfinite(v) for v in report['poses'])
    log = (procs.log_dir / 'sim.err').read_text()
    assert 'ignoring a command with NaN or inf' in log and 'ignoring initialpose' in log
    assert log.count('ignoring') <= 4, log  # throttled


SIM_DRIVER = """
import json, math, sys, time
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init([])
node = transport.Node('sim_intruder')
cmd = node.create_publisher(msgs.TwistStamped, '/cmd_vel', transport.RELIABLE_QOS)
pose_pub = node.create_publisher(msgs.PoseWithCovarianceStamped, 'initialpose',
                                 transport.RELIABLE_QOS)
odoms = []
node.create_subscription(msgs.Odometry, 'odom', odoms.append, transport.RELIABLE_QOS)

def stamp(msg):
    return transport.time_to_ns(msg.header.stamp)

def wait(predicate, what):
    deadline = time.monotonic() + 30
    while not predicate():
        if time.monotonic() > deadline:
            sys.exit(f'no {what}')
        transport.spin_once(node, 0.05)

wait(lambda: odoms and cmd.get_subscription_count() and pose_pub.get_subscription_count(),
     'sim_node')
END_NS = (2**31 - 1) * 10**9  # the last stamp a builtin_interfaces/Time holds
first = stamp(odoms[-1])

def twist(linear, angular, ns):
    msg = msgs.TwistStamped()
    msg.twist.linear.x, msg.twist.angular.z = linear, angular
    msg.header.stamp = transport.ns_to_time(ns)
    return msg

def pose(x, y, qw, ns):
    msg = msgs.PoseWithCovarianceStamped()
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.w = qw
    msg.header.stamp = transport.ns_to_time(ns)
    return msg

hostile = [twist(math.nan, 0.0, first), twist(0.1, math.inf, first),
           twist(0.1, 0.0, first + 1), twist(0.1, 0.0, END_NS), twist(0.1, 0.0, -END_NS),
           pose(math.nan, 0.5, 1.0, first), pose(0.5, 0.5, math.nan, first),
           pose(1e308, 1e308, 1.0, first), pose(0.0, 0.0, 1.0, first),
           pose(0.5, 0.5, 1.0, first + 7), pose(0.5, 0.5, 1.0, END_NS)]
for _ in range(20):
    for msg in hostile:
        (cmd if isinstance(msg, msgs.TwistStamped) else pose_pub).publish(msg)
    transport.spin_once(node, 0.02)
odoms.clear()
wait(lambda: odoms, 'resend')  # the pending observation is resent every 0.2 s
pending = stamp(odoms[-1])
cmd.publish(twist(0.1, 0.0, first))
wait(lambda: any(stamp(o) != first for o in odoms), 'next observation')
after = max(stamp(o) for o in odoms)
poses = [v for o in odoms for v in (o.pose.pose.position.x, o.pose.pose.position.y)]
print(json.dumps({'first': first, 'pending_after_hostile': pending, 'after_answer': after,
                  'poses': poses}), flush=True)
"""
