# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Test helper (a process of its own): feed agent_node hostile messages over DDS, phase by phase.

Run by ``test_hostile.py`` as ``python hostile_driver.py OUT.json AGENT_PID...``. Each phase
publishes its scan and odometry at 20 Hz for ``PHASE_S``, and its extra messages in its
first ``EXTRA_TICKS`` ticks;
the commands of both agents (``/cmd_vel`` of the deployed one, ``/cmd_vel_trusting`` of
the one that accepts weights) are recorded with their arrival time, and the agents'
resident memory at every phase boundary. Oversized messages are written as crafted bytes
with the binding's raw write (building 10^7 Python floats would take seconds); bytes whose
lengths lie cannot be sent this way (the binding's write refuses them, BAD_PARAMETER), so
``test_hostile.py`` feeds those to a subscription's receiver in-process.
"""

import json
import math
import os
from pathlib import Path
import struct
import sys
import time

import numpy as np

from qrl_nav import transport
from qrl_nav.transport import cyclone_raw, msgs

PHASE_S = 1.0
FLOOD_S = float(os.environ.get('HOSTILE_FLOOD_S', '3'))  # the slow variant floods longer
RATE_S = 0.05
EXTRA_TICKS = 3  # a phase's extra messages go out in its first ticks only
HUGE_RAYS = 10**7
ACTOR_WEIGHTS = 121  # c_7_7's actor
FULL_CIRCLE = 2 * math.pi / 360


def scan(ranges, increment=FULL_CIRCLE, angle_min=-math.pi, sec=0):
    msg = msgs.LaserScan(angle_min=angle_min, angle_increment=increment,
                         angle_max=angle_min + (len(ranges) - 1) * increment, range_max=5.0,
                         ranges=list(ranges))
    msg.header.stamp.sec = sec
    return msg


def odom(qw=1.0, linear=0.1, angular=0.0):
    msg = msgs.Odometry()
    msg.pose.pose.position.x = msg.pose.pose.position.y = 0.5
    msg.pose.pose.orientation.w = qw
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = linear, angular
    return msg


def with_array(empty_message, count: int, payload: bytes, tail: bytes = b'') -> bytes:
    """Serialize a message whose last sequence(s) are empty, then put ``count`` + payload there."""
    data = transport.serialize(empty_message)
    # An empty sequence is a uint32 0; the LaserScan's ranges are followed by intensities.
    head = data[:-4 - len(tail)]
    return head + struct.pack('<I', count) + payload + tail


GOOD_SCAN = scan([2.0] * 360)
GOOD_ODOM = odom()
HUGE_SCAN = with_array(scan([]), HUGE_RAYS, np.full(HUGE_RAYS, 2.0, '<f4').tobytes(),
                       tail=struct.pack('<I', 0))
HUGE_WEIGHTS = with_array(msgs.Float32MultiArray(), HUGE_RAYS,
                          np.zeros(HUGE_RAYS, '<f4').tobytes())
LONG_WEIGHTS = with_array(msgs.Float32MultiArray(), 10**5, np.zeros(10**5, '<f4').tobytes())
HUGE_FRAME_ODOM = transport.serialize(msgs.Odometry(child_frame_id='x' * (10 * 2**20)))

# (name, scan, odom, extra writes per tick): the extras are (publisher key, message or bytes)
PHASES = [
    ('good', GOOD_SCAN, GOOD_ODOM, []),
    ('weights_good', GOOD_SCAN, GOOD_ODOM,
     [('weights', msgs.Float32MultiArray(data=[0.01] * ACTOR_WEIGHTS))]),
    ('weights_bad', GOOD_SCAN, GOOD_ODOM,
     [('weights', msgs.Float32MultiArray(data=[0.5] * (ACTOR_WEIGHTS - 1))),
      ('weights', msgs.Float32MultiArray(data=[math.nan] * ACTOR_WEIGHTS)),
      ('weights', msgs.Float32MultiArray(data=[math.inf] * ACTOR_WEIGHTS))]),
    ('weights_huge', GOOD_SCAN, GOOD_ODOM, [('weights', HUGE_WEIGHTS),
                                            ('weights', LONG_WEIGHTS)]),
    ('nan_ranges', scan([math.nan] * 360), GOOD_ODOM, []),
    ('inf_ranges', scan([math.inf] * 180 + [-math.inf] * 180), GOOD_ODOM, []),
    ('short_scan', scan([1.0] * 100), GOOD_ODOM, []),
    ('zero_increment', scan([1.0] * 360, increment=0.0), GOOD_ODOM, []),
    ('nan_layout', scan([1.0] * 360, angle_min=math.nan), GOOD_ODOM, []),
    ('nan_odom', GOOD_SCAN, odom(qw=math.nan), []),
    ('inf_twist', GOOD_SCAN, odom(linear=math.inf, angular=-math.inf), []),
    ('zero_quaternion', GOOD_SCAN, odom(qw=0.0), []),
    ('future_stamps', scan([2.0] * 360, sec=2**31 - 1), GOOD_ODOM, []),
    ('past_stamps', scan([2.0] * 360, sec=-2**31), GOOD_ODOM, []),
    ('huge_scan', GOOD_SCAN, GOOD_ODOM, [('scan', HUGE_SCAN), ('odom', HUGE_FRAME_ODOM)]),
    ('flood', GOOD_SCAN, GOOD_ODOM, []),
    ('good_again', GOOD_SCAN, GOOD_ODOM, []),
]
ZERO_ONLY = ('nan_ranges', 'short_scan', 'zero_increment', 'nan_layout', 'nan_odom',
             'inf_twist', 'zero_quaternion')
DRIVING = ('good', 'future_stamps', 'past_stamps', 'good_again')


def rss_kib(pid: int) -> dict:
    """VmRSS and VmHWM (peak) of a process, KiB."""
    fields = dict(line.split(':', 1) for line in Path(f'/proc/{pid}/status').read_text()
                  .splitlines() if ':' in line)
    return {key: int(fields[key].split()[0]) for key in ('VmRSS', 'VmHWM')}


def main(out_path: str, pids: list[int]) -> None:
    transport.init([])
    node = transport.Node('hostile_driver')
    pubs = {'scan': node.create_publisher(msgs.LaserScan, 'scan', transport.SENSOR_QOS),
            'odom': node.create_publisher(msgs.Odometry, 'odom', transport.RELIABLE_QOS),
            'weights': node.create_publisher(msgs.Float32MultiArray, 'policy_weights',
                                             transport.RELIABLE_QOS)}
    commands = {'deployed': [], 'trusting': []}
    for name, topic in (('deployed', 'cmd_vel'), ('trusting', 'cmd_vel_trusting')):
        node.create_subscription(
            msgs.Twist, topic,
            lambda m, name=name: commands[name].append((time.monotonic(), m.linear.x,
                                                        m.angular.z)),
            transport.RELIABLE_QOS)

    def write(key: str, message) -> None:
        if isinstance(message, bytes):
            cyclone_raw.write(pubs[key].writer, message)
        else:
            pubs[key].publish(message)

    deadline = time.monotonic() + 60
    while not (all(p.get_subscription_count() >= 2 for p in pubs.values())
               and all(s.get_publisher_count() for s in node.impl.subscriptions)):
        if time.monotonic() > deadline:
            sys.exit('the agents never appeared')
        transport.spin_once(node, 0.05)
    marks, memory, flood_messages = {}, {}, 0
    for name, scan_msg, odom_msg, extras in PHASES:
        marks[name] = time.monotonic()
        memory[name] = [rss_kib(pid) for pid in pids]
        end = marks[name] + (FLOOD_S if name == 'flood' else PHASE_S)
        tick = 0
        while time.monotonic() < end:
            for key, message in extras if tick < EXTRA_TICKS else ():
                write(key, message)
            tick += 1
            if name == 'flood':  # as fast as Python publishes, no pause
                write('scan', scan_msg)
                write('odom', odom_msg)
                write('weights', msgs.Float32MultiArray(data=[1.0] * 7))
                flood_messages += 3
                transport.spin_once(node, 0.0)
                continue
            write('scan', scan_msg)
            write('odom', odom_msg)
            transport.spin_once(node, RATE_S)
    marks['stop'] = time.monotonic()
    memory['stop'] = [rss_kib(pid) for pid in pids]
    while time.monotonic() < marks['stop'] + 2.0:
        transport.spin_once(node, 0.02)
    memory['end'] = [rss_kib(pid) for pid in pids]
    Path(out_path).write_text(json.dumps({
        'marks': marks, 'commands': commands, 'memory': memory,
        'flood_messages': flood_messages, 'weights_writer': pubs['weights'].writer.get_guid().hex,
        'phases': [phase[0] for phase in PHASES], 'zero_only': ZERO_ONLY, 'driving': DRIVING}))
    node.destroy_node()
    transport.try_shutdown()


if __name__ == '__main__':
    main(sys.argv[1], [int(pid) for pid in sys.argv[2:]])
