# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
sim_node, agent_node and trainer_node as real processes over Cyclone DDS on loopback.

Every process is a ``subprocess`` child with the test's own ROS_DOMAIN_ID and Discovery
Tag and the shipped loopback config; no participant exists in the pytest process. Every
wait has a deadline, and the fixture kills whatever is left when a test ends.
"""

import json
import math
from pathlib import Path
import re
import time

from node_processes import wait_for
import numpy as np
import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.dds


# -- training over topics --------------------------------------------------------------

def test_lockstep_training_resume_bag_and_env_equality(procs, tmp_path):
    """Sim, agent and trainer in lockstep; the trainer is SIGKILLed and resumes."""
    from env_replay import replay_in_env

    from qrl_nav.learner.checkpoint import CHECKPOINT_FORMAT, load_file
    from qrl_nav.mdp.kinematics import twist_command

    run = tmp_path / 'run'
    params = tmp_path / 'trainer.yaml'
    params.write_text(yaml.safe_dump({'trainer_node': {'ros__parameters': {
        'model': 'c_7_7', 'maze': '3x3', 'seed': 3, 'steps': 240, 'checkpoint_every': 60,
        'max_episode_steps': 25, 'output_dir': str(run), 'publish_weights_every': 5,
        'ddpg': {'learning_starts': 80, 'batch_size': 16, 'buffer_size': 1000}}}}))
    procs.start('sim', 'sim_node.node', '--ros-args', '-p', 'lockstep:=true',
                '-p', 'cmd_type:=twist_stamped', '-r', 'cmd_vel:=/trainer/cmd_vel')
    procs.start('agent', 'qrl_nav.nodes.agent_node', '--ros-args', '-p', 'policy:=c_7_7',
                '-p', 'allow_untrained:=true',
                '-p', 'lockstep:=true', '-p', 'cmd_type:=twist_stamped',
                '-p', 'exploration_noise:=1.0', '-p', 'seed:=3',
                '-p', 'accept_policy_weights:=true')
    trainer = procs.start('trainer', 'qrl_nav.nodes.trainer_node', '--ros-args',
                          '--params-file', str(params))
    checkpoint = run / 'checkpoint.pt'
    wait_for(checkpoint.exists, 60, 'the first checkpoint', procs)
    trainer.kill()  # SIGKILL mid-run
    trainer.wait(10)
    saved_step = load_file(checkpoint, CHECKPOINT_FORMAT)['global_step']
    assert 60 <= saved_step < 240
    procs.start('resumed', 'qrl_nav.nodes.trainer_node', '--ros-args', '--params-file',
                str(params))
    assert procs.wait('resumed', 60) == 0, procs.logs()
    assert f'resuming {run} at step {saved_step}' in (procs.log_dir / 'resumed.err').read_text()
    summary = json.loads((run / 'summary.json').read_text())
    assert summary['steps'] == 240

    # The transitions equal the in-process environment's for the same actions.
    state = load_file(checkpoint, CHECKPOINT_FORMAT)
    buffer = state['buffer']
    assert len(buffer['obs']) == 240
    errors = replay_in_env(buffer['obs'], buffer['actions'], buffer['rewards'],
                           buffer['next_obs'], buffer['dones'], '3x3', 25)
    assert errors['done_mismatches'] == 0, errors
    assert errors['obs_error'] <= 1e-6 and errors['next_obs_error'] <= 1e-6, errors
    assert errors['reward_error'] <= 1e-6, errors
    # Random actions until learning_starts, from the trainer's seed + 1 generator.
    expected = np.random.default_rng(4).uniform(0.0, 10.0, size=(80, 2)).astype(np.float32)
    np.testing.assert_array_equal(buffer['actions'][:80], expected)

    # The resumed run's bag, read by rosbags: its commands are the stored actions.
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = run / 'bag_1'
    commands, counts = {}, {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, _, raw in reader.messages():
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == '/trainer/cmd_vel':
                msg = reader.deserialize(raw, connection.msgtype)
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                commands[stamp] = twist_command(msg.twist.linear.x, msg.twist.angular.z)
    assert counts['/scan'] >= 240 - saved_step and counts['/odom'] >= 240 - saved_step
    assert counts['/initialpose'] >= 1 and counts['/policy_weights'] >= 1
    assert counts['/cmd_vel'] >= 240 - saved_step
    recorded = np.array([commands[stamp] for stamp in sorted(commands)], dtype=np.float32)
    np.testing.assert_array_equal(recorded, buffer['actions'][saved_step:])

    # The SIGKILLed trainer's bag is recovered from its complete chunks.
    from qrl_nav.bag import recover_bag

    recovered = recover_bag(run / 'bag_0')
    assert recovered['messages'] > 0
    with AnyReader([run / 'bag_0'],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert sum(1 for _ in reader.messages()) == recovered['messages']

    agent_log = (procs.log_dir / 'agent.err').read_text()
    # every update is logged with its publisher: a DDS writer GUID (32 hex digits)
    assert re.search(r'policy weights update 1 \(121 values\) from writer [0-9a-f]{32} '
                     r'of participant [0-9a-f]{32}', agent_log), agent_log[-2000:]
    assert 'refused' not in agent_log and 'dropped' not in agent_log

    # Clean exit on SIGTERM.
    assert procs.stop('agent') == 0, procs.logs()
    assert procs.stop('sim') == 0, procs.logs()


# -- faults ----------------------------------------------------------------------------

FAULT_DRIVER = """
import json, math, sys, time
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init([])
node = transport.Node('fault_driver')
scan_pub = node.create_publisher(msgs.LaserScan, 'scan', transport.SENSOR_QOS)
odom_pub = node.create_publisher(msgs.Odometry, 'odom', transport.RELIABLE_QOS)
commands = []
node.create_subscription(
    msgs.Twist, 'cmd_vel',
    lambda m: commands.append((time.monotonic(), m.linear.x, m.angular.z)),
    transport.RELIABLE_QOS)

def scan(ranges, increment):
    return msgs.LaserScan(angle_min=-math.pi, angle_increment=increment,
                          angle_max=-math.pi + (len(ranges) - 1) * increment,
                          range_max=5.0, ranges=ranges)

full = 2 * math.pi / 360
phases = [('nan', scan([math.nan] * 360, full)),
          ('short', scan([1.0] * 100, full)),
          ('good', scan([2.0] * 360, full))]
odom = msgs.Odometry()
deadline = time.monotonic() + 30
while not (scan_pub.get_subscription_count() and odom_pub.get_subscription_count()
           and node.impl.subscriptions[0].get_publisher_count()):
    if time.monotonic() > deadline:
        sys.exit('agent_node never appeared')
    transport.spin_once(node, 0.05)
marks = {}
for name, msg in phases:
    marks[name] = time.monotonic()
    end = marks[name] + 1.2
    while time.monotonic() < end:
        scan_pub.publish(msg)
        odom_pub.publish(odom)
        transport.spin_once(node, 0.05)
marks['stop'] = time.monotonic()
while time.monotonic() < marks['stop'] + 1.5:
    transport.spin_once(node, 0.02)
print(json.dumps({'marks': marks, 'commands': commands}), flush=True)
"""


def test_agent_survives_bad_scans_and_zeroes_stale_sensors(procs):
    agent = procs.start('agent', 'qrl_nav.nodes.agent_node', '--ros-args', '-p', 'policy:=c_7_7',
                        '-p', 'allow_untrained:=true',
                        '-p', 'rate_hz:=20.0', '-p', 'watchdog_timeout_s:=0.5')
    procs.start('driver', code=FAULT_DRIVER)
    assert procs.wait('driver', 60) == 0, procs.logs()
    result = json.loads(procs.output('driver'))
    marks, commands = result['marks'], result['commands']
    assert agent.poll() is None, procs.logs()  # NaN and short scans did not crash it
    assert all(math.isfinite(x) and math.isfinite(z) for _, x, z in commands)

    def between(start, end):
        return [(x, z) for t, x, z in commands if start <= t < end]

    # Bad scans: zero commands only (after the first tick of each phase).
    for phase, following in (('nan', 'short'), ('short', 'good')):
        seen = between(marks[phase] + 0.15, marks[following])
        assert seen and all(c == (0.0, 0.0) for c in seen), (phase, seen)
    assert any(c != (0.0, 0.0) for c in between(marks['good'] + 0.15, marks['stop']))
    # Stale sensors: zero within the 0.5 s watchdog (+ one 50 ms tick and delivery).
    first_zero = min(t for t, x, z in commands if t > marks['stop'] and (x, z) == (0.0, 0.0))
    assert first_zero - marks['stop'] <= 0.5 + 0.2, first_zero - marks['stop']
    assert all(c == (0.0, 0.0) for c in between(first_zero, math.inf))
    assert procs.stop('agent') == 0, procs.logs()


RECORDER = """
import json, os, sys, time
from qrl_nav import transport
from qrl_nav.transport import msgs
transport.init([])
node = transport.Node('recorder')
commands = []
sub = node.create_subscription(
    msgs.Twist, 'cmd_vel',
    lambda m: commands.append((time.monotonic(), m.linear.x, m.angular.z)),
    transport.RELIABLE_QOS)
stop_file = sys.argv[1]
deadline = time.monotonic() + 60
while time.monotonic() < deadline and not os.path.exists(stop_file):
    transport.spin_once(node, 0.02)
print(json.dumps(commands), flush=True)
"""


def test_killing_sim_node_stops_the_agent(procs, tmp_path):
    sim = procs.start('sim', 'sim_node.node', '--ros-args', '-p', 'lockstep:=false',
                      '-p', 'control_period_s:=0.1')
    procs.start('agent', 'qrl_nav.nodes.agent_node', '--ros-args', '-p', 'policy:=c_7_7',
                '-p', 'allow_untrained:=true',
                '-p', 'rate_hz:=10.0')
    stop_file = tmp_path / 'stop'
    procs.start('recorder', str(stop_file), code=RECORDER)
    # Wait until the agent drives (a non-zero command), then kill the simulator.
    wait_for(lambda: 'c_7_7' in (procs.log_dir / 'agent.err').read_text()
             and 'maze 3x3' in (procs.log_dir / 'sim.err').read_text(), 40, 'the nodes', procs)
    time.sleep(3.0)
    sim.kill()
    killed = time.monotonic()
    time.sleep(2.0)
    stop_file.touch()
    assert procs.wait('recorder', 40) == 0, procs.logs()
    commands = json.loads(procs.output('recorder'))
    before = [(x, z) for t, x, z in commands if t < killed]
    after = [(x, z) for t, x, z in commands if t > killed + 0.5 + 0.2]
    assert any(c != (0.0, 0.0) for c in before), commands[:5]
    assert after and all(c == (0.0, 0.0) for c in after)
    assert procs.stop('agent') == 0, procs.logs()


@pytest.mark.slow
def test_bench_lockstep_reports_a_rate(procs):
    """bench_lockstep runs (in a child: it creates a participant); not a timing check."""
    procs.start('bench', code="""
        import json
        from qrl_nav.bench.topics import bench_lockstep
        print(json.dumps(bench_lockstep(100, scan_rays=24, timeout_s=60)))
    """)
    assert procs.wait('bench', 120) == 0, procs.logs()
    result = json.loads(procs.output('bench').strip().splitlines()[-1])
    assert result['steps'] == 100 and result['steps_per_s'] > 0
    assert set(result['cpu_ms_per_step']) == {'sim_node', 'agent_node'}


@pytest.mark.dds
def test_agent_node_refuses_a_model_name_unless_untrained_weights_are_allowed(procs):
    """A forgotten maze suffix (c_256_256 for c_256_256_3x3) must not drive a robot."""
    procs.start('refused', 'qrl_nav.nodes.agent_node', '--ros-args', '-p', 'policy:=c_256_256')
    assert procs.wait('refused', 60) == 2
    log = (procs.log_dir / 'refused.err').read_text()
    assert 'allow_untrained:=true' in log and 'c_256_256_3x3' in log
    assert 'Traceback' not in log


@pytest.mark.dds
def test_agent_node_drives_a_second_robot_to_the_goal(procs):
    """
    Drive a robot that is not sim_node to the goal, with the Burger's profile at 2 Hz.

    Its own 360-ray LiDAR over 0..2 pi with a 3.5 m range, best-effort odometry at 25 Hz,
    TurtleBot3 Burger limits and TwistStamped commands; the shipped q_8_5_3x3.
    """
    robot = (REPO / 'test' / 'second_robot.py').read_text()
    procs.start('robot', '3x3', '120', code=robot)
    agent = procs.start('agent', 'qrl_nav.nodes.agent_node', '--ros-args',
                        '-p', 'policy:=q_8_5_3x3',
                        '--params-file', str(REPO / 'config' / 'robots' /
                                             'turtlebot3_burger.yaml'))
    assert procs.wait('robot', 180) == 0, procs.output('robot') + procs.logs()
    result = json.loads(procs.output('robot').strip().splitlines()[-1])
    assert result['outcome'] == 'goal', result
    log = (procs.log_dir / 'agent.err').read_text()
    assert 'range_max 3.5 m' in log  # the one warning of a shorter LiDAR
    assert agent.poll() is None, procs.logs()
