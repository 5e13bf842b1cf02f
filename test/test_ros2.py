# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The package on a real ROS 2 Jazzy, driven as a user drives it (colcon, ros2 verbs).

``colcon build``, ``ros2 run``, ``ros2 launch``, ``ros2 node / topic / param / bag``, under
rclpy and mixed with the standalone DDS backend. These tests run wherever
``/opt/ros/jazzy`` holds ROS 2 (``.ci/run`` installs the bundle of ``../shared/ros2-jazzy``)
and skip, saying so, elsewhere.

The package is built once per module with ``colcon build --packages-select qrl_nav`` into
a temporary workspace, without ``--symlink-install``: the tests then run what ``setup.py``
installs (scripts, launch and config files, mazes, policies), as a user's ``colcon build``
does, and a file missing from the install fails here. ``ros2 run`` and ``ros2 launch`` get
their own process group so a SIGINT reaches the nodes as Ctrl-C in a terminal does.
Traffic stays on loopback: every process uses the project's loopback Cyclone config with a
Discovery Tag and a domain id per test, and the ``ros2`` verbs run with ``--no-daemon``, so
no daemon outlives a test. One module, longer than most, because every test shares the one
colcon build.
"""

import json
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import textwrap
import time

from node_processes import REPO, Processes, domain_id, wait_for
import numpy as np
import pytest
import yaml

ROS_SETUP = Path('/opt/ros/jazzy/setup.bash')
LOOPBACK_CONFIG = REPO / 'qrl_nav' / 'config' / 'cyclonedds_loopback.xml'
pytestmark = [
    pytest.mark.ros2,
    pytest.mark.skipif(not ROS_SETUP.is_file(), reason=(
        'ROS 2 Jazzy is not installed at /opt/ros/jazzy (.ci/run installs it from '
        '../shared/ros2-jazzy)')),
]
LOCKSTEP = ('-p', 'lockstep:=true', '-p', 'cmd_type:=twist_stamped')


def sourced_env(scripts: list[Path], env: dict) -> dict:
    """Return the environment after ``source``-ing bash scripts, as a user's shell has it."""
    command = ' && '.join(f'source {script}' for script in scripts) + ' && env -0'
    out = subprocess.run(['bash', '-c', command], env=env, capture_output=True, check=True,
                         timeout=60).stdout
    return dict(item.split('=', 1) for item in out.decode().split('\0') if '=' in item)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Build qrl_nav into a colcon workspace; return it and its sourced environment."""
    colcon = Path(sys.executable).parent / 'colcon'
    if not colcon.exists():
        pytest.fail(f'{colcon} is missing: the test extras install colcon-common-extensions '
                    "(pip install -e '.[test]')")
    ws = tmp_path_factory.mktemp('ros2_ws')
    (ws / 'src').mkdir()
    (ws / 'src' / 'qrl_nav').symlink_to(REPO)
    base = {key: value for key, value in os.environ.items() if key != 'PYTHONPATH'}
    ros = sourced_env([ROS_SETUP], base)
    build = subprocess.run([str(colcon), 'build', '--packages-select', 'qrl_nav'], cwd=ws,
                           env=ros, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    env = sourced_env([ROS_SETUP, ws / 'install' / 'setup.bash'], base)
    return ws, env


@pytest.fixture
def ros(workspace, tmp_path, request):
    """Run the processes and ``ros2`` verbs of one test in its own domain and Tag."""
    ws, env = workspace
    env = dict(env)
    env.update({
        'ROS_DOMAIN_ID': domain_id(request.node.name),
        'QRL_NAV_DDS_TAG': f'qrl_nav_ros2_{os.getpid()}_{request.node.name}',
        'CYCLONEDDS_URI': LOOPBACK_CONFIG.as_uri(), 'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp',
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_LOG_DIR': str(tmp_path / 'ros_log'),
        'ROS_HOME': str(tmp_path / 'ros_home'), 'PYTHONUNBUFFERED': '1'})
    processes = Ros(env, ws, tmp_path / 'logs')
    yield processes
    processes.kill_all()


class Ros(Processes):
    """Children of one test, each in its own process group, with their output in files."""

    log_suffix = '.log'  # stdout and stderr together, as a shell shows them

    def __init__(self, env: dict, ws: Path, log_dir: Path) -> None:
        super().__init__(env, log_dir)
        self.ws = ws
        log_dir.mkdir()

    def start(self, name: str, *argv: str, **env) -> subprocess.Popen:
        """Start ``argv`` (e.g. ``'ros2', 'run', ...``) in a new session, as from a shell."""
        with open(self.log_dir / f'{name}.log', 'w') as log:
            child = subprocess.Popen(list(argv), env={**self.env, **env}, cwd=self.ws,
                                     stdout=log, stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        self.children[name] = child
        return child

    def start_dds(self, name: str, module: str, *args: str) -> subprocess.Popen:
        """Start a node on the standalone DDS backend (same install, same config)."""
        return self.start(name, sys.executable, '-m', module, *args, QRL_NAV_TRANSPORT='dds')

    def log(self, name: str) -> str:
        return (self.log_dir / f'{name}.log').read_text()

    def interrupt(self, name: str, timeout_s: float = 20.0) -> int:
        """Ctrl-C: SIGINT to the child's process group; return its exit code."""
        os.killpg(self.children[name].pid, signal.SIGINT)
        return self.wait(name, timeout_s)

    def kill_all(self) -> None:
        for child in self.children.values():
            if child.poll() is None:
                os.killpg(child.pid, signal.SIGKILL)
                child.wait(10)

    def ros2(self, *args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
        """Run a ``ros2`` verb to its end."""
        return subprocess.run(['ros2', *args], env=self.env, cwd=self.ws, capture_output=True,
                              text=True, timeout=timeout_s)

    def ros2_ok(self, *args: str, expect: str = '', timeout_s: float = 60.0,
                tries: int = 5) -> str:
        """Run a ``ros2`` verb until it succeeds and prints ``expect``; return its output."""
        for _ in range(tries):
            result = self.ros2(*args, timeout_s=timeout_s)
            out = result.stdout + result.stderr
            if result.returncode == 0 and expect in out:
                return out
            time.sleep(1.0)
        pytest.fail(f'ros2 {" ".join(args)} (rc {result.returncode}) never printed '
                    f'{expect!r}:\n{out}\n{self.logs()}')


# -- colcon -----------------------------------------------------------------------------

def test_colcon_build_installs_the_nodes_launch_and_config_files(ros):
    share = ros.ws / 'install' / 'qrl_nav' / 'share' / 'qrl_nav'
    for name in ('launch/train.launch.py', 'launch/deploy.launch.py', 'config/sim_node.yaml',
                 'config/agent_node.yaml', 'config/trainer_node.yaml',
                 'config/mazes/maze_3x3.yaml', 'package.xml'):
        assert (share / name).is_file(), name
    out = ros.ros2_ok('pkg', 'executables', 'qrl_nav')
    assert {line.split()[1] for line in out.splitlines() if line.strip()} >= {
        'sim_node', 'agent_node', 'trainer_node'}
    # the installed scripts run the venv's interpreter (it has torch, pybullet, ...)
    script = ros.ws / 'install' / 'qrl_nav' / 'lib' / 'qrl_nav' / 'agent_node'
    assert script.read_text().splitlines()[0] == f'#!{sys.executable}'


# -- training under rclpy ---------------------------------------------------------------

def test_ros2_run_lockstep_training_equals_the_environment(ros, tmp_path):
    """``ros2 run`` of the three nodes: a short DDPG run whose transitions are MazeEnv's."""
    from env_replay import replay_in_env

    from qrl_nav.learner.checkpoint import CHECKPOINT_FORMAT, load_file

    run = tmp_path / 'run'
    params = tmp_path / 'trainer.yaml'
    params.write_text(yaml.safe_dump({'trainer_node': {'ros__parameters': {
        'model': 'c_7_7', 'maze': '3x3', 'seed': 3, 'steps': 300, 'max_episode_steps': 25,
        'output_dir': str(run), 'publish_weights_every': 5, 'use_sim_time': True,
        'ddpg': {'learning_starts': 100, 'batch_size': 16, 'buffer_size': 1000}}}}))
    ros.start('sim', 'ros2', 'run', 'qrl_nav', 'sim_node', '--ros-args', *LOCKSTEP,
              '-p', 'use_sim_time:=true', '-r', 'cmd_vel:=/trainer/cmd_vel')
    # integers for float parameters, as a user types them
    ros.start('agent', 'ros2', 'run', 'qrl_nav', 'agent_node', '--ros-args', *LOCKSTEP,
              '-p', 'policy:=c_7_7', '-p', 'exploration_noise:=1', '-p', 'allow_untrained:=true',
              '-p', 'max_linear_mps:=5',
              '-p', 'seed:=3', '-p', 'use_sim_time:=true', '-p', 'accept_policy_weights:=true')
    ros.start('trainer', 'ros2', 'run', 'qrl_nav', 'trainer_node', '--ros-args',
              '--params-file', str(params))
    assert ros.wait('trainer', 240) == 0, ros.logs()
    summary = json.loads((run / 'summary.json').read_text())
    assert summary['steps'] == 300 and (run / 'policy.pt').is_file()
    buffer = load_file(run / 'checkpoint.pt', CHECKPOINT_FORMAT)['buffer']
    errors = replay_in_env(buffer['obs'], buffer['actions'], buffer['rewards'],
                           buffer['next_obs'], buffer['dones'], '3x3', 25)
    assert errors['transitions'] == 300 and errors['done_mismatches'] == 0, errors
    assert max(errors['obs_error'], errors['next_obs_error'], errors['reward_error']) <= 1e-6
    # every update is logged with its publisher as the rclpy graph shows it
    assert re.search(r'policy weights update 1 \(121 values\) from /trainer_node \(gid '
                     r'[0-9a-f]+\)', ros.log('agent')), ros.log('agent')[-2000:]
    assert ros.interrupt('agent') == 0, ros.logs()
    assert ros.interrupt('sim') == 0, ros.logs()
    # the trainer's bag, as ros2 bag sees it
    out = ros.ros2_ok('bag', 'info', str(run / 'bag_0'), expect='/trainer/cmd_vel')
    for topic in ('/scan', '/odom', '/map', '/tf_static', '/goal_marker', '/path'):
        assert f'Topic: {topic} ' in out, out


def test_ros2_launch_train(ros, tmp_path):
    """``ros2 launch qrl_nav train.launch.py``: the launch ends when the steps are spent."""
    run = tmp_path / 'launch_run'
    ros.start('launch', 'ros2', 'launch', 'qrl_nav', 'train.launch.py', 'model:=c_7_7',
              'steps:=150', 'learning_starts:=60', 'exploration_noise:=1', 'seed:=2',
              f'output_dir:={run}')
    assert ros.wait('launch', 240) == 0, ros.logs()
    summary = json.loads((run / 'summary.json').read_text())
    assert summary['steps'] == 150 and summary['model'] == 'c_7_7'
    assert (run / 'episodes.csv').is_file() and (run / 'bag_0' / 'metadata.yaml').is_file()
    log = ros.log('launch')
    assert 'exploration noise 1.0' in log  # the launch file's '1' reached it as a float
    assert 'policy_weights accepted' in log and 'policy weights update 1 ' in log


# -- deploy under rclpy -----------------------------------------------------------------

PROBE = """
import json, sys, time
import rclpy
from rclpy.qos import QoSProfile, DurabilityPolicy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry, OccupancyGrid
rclpy.init()
node = rclpy.create_node('probe')
odom, commands, grid = [], [], []

def on_odom(m):
    odom.append((m.pose.pose.position.x, m.pose.pose.position.y))
    if (odom[-1][0] - 2.5) ** 2 + (odom[-1][1] - 2.5) ** 2 < 0.4 ** 2:
        print('reached the goal', flush=True)

node.create_subscription(Odometry, '/odom', on_odom, 10)
node.create_subscription(Twist, '/cmd_vel', lambda m: commands.append(
    (time.monotonic(), m.linear.x, m.angular.z)), 10)
node.create_subscription(OccupancyGrid, '/map', lambda m: grid.append(
    (m.info.width, m.info.height, m.header.frame_id, sum(1 for c in m.data if c == 100))),
    QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
stop = sys.argv[1]
deadline = time.monotonic() + 120
import os
while time.monotonic() < deadline and not os.path.exists(stop):
    rclpy.spin_once(node, timeout_sec=0.05)
t_end = time.monotonic() + 3
while time.monotonic() < t_end:  # the agent's last word after the launch stops
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps({'odom': odom, 'commands': commands, 'grid': grid}), flush=True)
"""


def probe_report(ros: Ros, name: str = 'probe') -> dict:
    return json.loads(ros.log(name).strip().splitlines()[-1])


def test_ros2_launch_deploy_drives_to_the_goal_and_the_cli_sees_it(ros, tmp_path):
    """``ros2 launch qrl_nav deploy.launch.py sim:=true``, free-running, and the ros2 verbs."""
    stop = tmp_path / 'stop'
    ros.start('probe', sys.executable, '-c', textwrap.dedent(PROBE), str(stop))
    ros.start('launch', 'ros2', 'launch', 'qrl_nav', 'deploy.launch.py',
              'policy:=c_256_256_3x3', 'sim:=true')
    assert '/sim_node' in ros.ros2_ok('node', 'list', '--no-daemon', expect='/agent_node',
                                      tries=20)
    # conventions: reliable odometry taken best effort by a free-running agent (so that it
    # matches best-effort drivers too), sensor-data scans, latched map and static transforms
    out = ros.ros2_ok('topic', 'info', '-v', '/odom', '--no-daemon', expect='Subscription')
    assert 'RELIABLE' in out and 'BEST_EFFORT' in out, out
    assert 'BEST_EFFORT' in ros.ros2_ok('topic', 'info', '-v', '/scan', '--no-daemon',
                                        expect='Subscription')
    assert 'TRANSIENT_LOCAL' in ros.ros2_ok('topic', 'info', '-v', '/map', '--no-daemon',
                                            expect='Publisher count: 1')
    out = ros.ros2_ok('topic', 'echo', '--once', '--no-daemon', '/tf_static',
                      '--qos-durability', 'transient_local', '--qos-reliability', 'reliable',
                      expect='base_scan')
    assert 'child_frame_id: odom' in out and 'frame_id: base_link' in out
    # the deploy guide's checks of the scan and the odometry (docs/deploy.md)
    assert 'range_max' in ros.ros2_ok('topic', 'echo', '--once', '--no-daemon', '/scan',
                                      expect='angle_increment')
    assert 'angular' in ros.ros2_ok('topic', 'echo', '--once', '--no-daemon', '/odom',
                                    expect='twist')
    out = ros.ros2_ok('param', 'get', '/agent_node', 'use_sim_time', '--no-daemon',
                      expect='Boolean value is: True')
    out = ros.ros2_ok('param', 'describe', '/agent_node', 'max_range_override_m', '--no-daemon',
                      expect='Read only: true')
    assert 'LiDAR range' in out and 'Min value: 0.0' in out and 'Max value: 100.0' in out
    assert 'Set parameter successful' in ros.ros2_ok(
        'param', 'set', '/agent_node', 'watchdog_timeout_s', '1', '--no-daemon')
    refused = ros.ros2('param', 'set', '/agent_node', 'max_range_override_m', '4.0',
                       '--no-daemon')
    assert 'read-only' in refused.stdout + refused.stderr
    # a deployed agent refuses new weights, and names who sent them (read-only switch)
    ros.ros2_ok('param', 'get', '/agent_node', 'accept_policy_weights', '--no-daemon',
                expect='Boolean value is: False')
    refused = ros.ros2('param', 'set', '/agent_node', 'accept_policy_weights', 'true',
                       '--no-daemon')
    assert 'read-only' in refused.stdout + refused.stderr
    # The sender is named from the graph when the refusal is logged; a `--once` publisher
    # can be gone by then on a loaded machine (logged as unknown), so this one keeps publishing.
    ros.start('intruder', 'ros2', 'topic', 'pub', '-r', '1', '-n', 'weights_intruder',
              '/policy_weights', 'std_msgs/msg/Float32MultiArray', '{data: [1.0, 2.0]}')
    wait_for(lambda: re.search(r'refused policy_weights from /weights_intruder \(gid '
                               r'[0-9a-f]+\): accept_policy_weights is false',
                               ros.log('launch')), 45, 'the refusal', ros)
    ros.interrupt('intruder')  # ros2 topic pub ends on Ctrl-C with a non-zero code
    wait_for(lambda: 'reached the goal' in ros.log('probe'), 90, 'the robot at the goal', ros)
    assert ros.interrupt('launch') == 0, ros.logs()
    stop.touch()
    assert ros.wait('probe', 30) == 0, ros.logs()
    report = probe_report(ros)
    assert report['grid'] and report['grid'][0][:3] == [62, 62, 'map'], report['grid']
    assert report['grid'][0][3] > 500  # the walls and boxes of the 3x3 maze
    goal_x, goal_y = 2.5, 2.5
    assert min(math.dist(p, (goal_x, goal_y)) for p in report['odom']) < 0.4
    assert report['commands'] and report['commands'][-1][1:] == [0.0, 0.0]  # stopped



FEEDER = """
import json, math, os, sys, time
import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import LaserScan
rclpy.init()
node = rclpy.create_node('robot')
stop, scan_topic, odom_topic, cmd_topic, cmd_type = sys.argv[1:6]
scan_pub = node.create_publisher(LaserScan, scan_topic, qos_profile_sensor_data)
odom_pub = node.create_publisher(Odometry, odom_topic, 10)
commands = []

def on_command(msg):
    twist = msg.twist if cmd_type == 'twist_stamped' else msg
    commands.append((time.monotonic(), twist.linear.x, twist.angular.z))

node.create_subscription(TwistStamped if cmd_type == 'twist_stamped' else Twist, cmd_topic,
                         on_command, 10)
scan = LaserScan(angle_min=-math.pi, angle_increment=2 * math.pi / 360,
                 angle_max=math.pi - 2 * math.pi / 360, range_max=5.0, ranges=[2.0] * 360)
while not os.path.exists(stop):
    scan_pub.publish(scan)
    odom_pub.publish(Odometry())
    rclpy.spin_once(node, timeout_sec=0.05)
end = time.monotonic() + 2
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps({'commands': commands, 'now': time.monotonic()}), flush=True)
"""


ROBOT_TOPICS = ('/front/scan', '/wheel/odom', '/base/cmd_vel', 'twist_stamped')


@pytest.mark.parametrize('how', ['run', 'launch'])
def test_agent_node_drives_a_robot_and_stops_it_when_it_shuts_down(ros, tmp_path, how):
    """
    Drive a robot's topics with agent_node; at Ctrl-C its last command is zero.

    ``run``: ``ros2 run qrl_nav agent_node`` on /scan, /odom, /cmd_vel. ``launch``: the
    README's robot deploy, ``deploy.launch.py sim:=false`` under a namespace, remapped to
    other topic names, with the Burger profile's TwistStamped commands and limits.
    """
    stop = tmp_path / 'stop'
    topics = ('/scan', '/odom', '/cmd_vel', 'twist') if how == 'run' else ROBOT_TOPICS
    ros.start('robot', sys.executable, '-c', textwrap.dedent(FEEDER), str(stop), *topics)
    if how == 'run':
        ros.start('agent', 'ros2', 'run', 'qrl_nav', 'agent_node', '--ros-args',
                  '-p', 'policy:=c_256_256_3x3', '-p', 'rate_hz:=10')
    else:
        assert topics[3] == 'twist_stamped'  # what the Burger profile's base takes
        ros.start('agent', 'ros2', 'launch', 'qrl_nav', 'deploy.launch.py',
                  'policy:=c_256_256_3x3', 'sim:=false', 'robot:=turtlebot3_burger',
                  'namespace:=robot1', f'scan_topic:={topics[0]}', f'odom_topic:={topics[1]}',
                  f'cmd_vel_topic:={topics[2]}', 'rate_hz:=10')
    wait_for(lambda: 'c_256_256_3x3' in ros.log('agent'), 60, 'agent_node', ros)
    if how == 'launch':
        ros.ros2_ok('param', 'get', '/robot1/agent_node', 'max_linear_mps', '--no-daemon',
                    expect='Double value is: 0.22')  # the profile, under the namespace
    time.sleep(3.0)  # driving: sensors fresh, the policy's commands
    interrupted = time.monotonic()
    assert ros.interrupt('agent') == 0, ros.logs()
    stop.touch()
    assert ros.wait('robot', 30) == 0, ros.logs()
    commands = probe_report(ros, 'robot')['commands']
    before = [c for c in commands if c[0] < interrupted]
    assert before and all(c[1:] != [0.0, 0.0] for c in before[-5:]), before[-5:]
    assert commands[-1][1:] == [0.0, 0.0] and commands[-1][0] >= interrupted


# -- deploy, bags -----------------------------------------------------------------------

def test_ros2_run_agent_node_drives_a_second_robot_over_rclpy(ros):
    """The second robot of test_integration (3.5 m LiDAR, best-effort odometry) under rclpy."""
    ros.start('robot', sys.executable, str(REPO / 'test' / 'second_robot.py'), '3x3', '120')
    ros.start('agent', 'ros2', 'run', 'qrl_nav', 'agent_node', '--ros-args',
              '-p', 'policy:=q_8_5_3x3', '--params-file',
              str(REPO / 'config' / 'robots' / 'turtlebot3_burger.yaml'))
    assert ros.wait('robot', 180) == 0, ros.logs()
    report = [line for line in ros.log('robot').splitlines() if line.startswith('{')][-1]
    assert json.loads(report)['outcome'] == 'goal', report
    assert ros.interrupt('agent') == 0, ros.logs()


def test_ros2_run_refuses_a_model_name_unless_untrained_weights_are_allowed(ros):
    """A forgotten maze suffix must not drive a robot at random."""
    refused = ros.ros2('run', 'qrl_nav', 'agent_node', '--ros-args', '-p', 'policy:=c_256_256')
    text = refused.stdout + refused.stderr
    assert refused.returncode != 0 and 'allow_untrained' in text and 'c_256_256_3x3' in text
    ros.start('agent', 'ros2', 'run', 'qrl_nav', 'agent_node', '--ros-args',
              '-p', 'policy:=c_256_256', '-p', 'allow_untrained:=true')
    wait_for(lambda: 'fresh, untrained weights' in ros.log('agent'), 60, 'agent_node', ros)
    assert ros.interrupt('agent') == 0, ros.logs()


def test_deploy_over_rclpy_scores_as_the_in_process_evaluation(ros, tmp_path):
    """q_8_5_3x3 on 3x3 over rclpy: 10 lockstep episodes from the evaluation's 10 starts."""
    from qrl_nav.bag import BagReader
    from qrl_nav.learner.checkpoint import load_policy
    from qrl_nav.learner.evaluation import evaluate_actor, evaluation_config

    actor, metadata = load_policy('q_8_5_3x3')
    config = evaluation_config(actor, metadata, maze='3x3')
    expected = evaluate_actor(actor, config, 10, record_paths=True)
    run, recorded = tmp_path / 'deploy', tmp_path / 'recorded'
    topics = ('/scan', '/odom', '/collision', '/clock', '/tf', '/cmd_vel', '/trainer/cmd_vel',
              '/initialpose', '/map', '/tf_static', '/goal_marker', '/path')
    ros.start('record', 'ros2', 'bag', 'record', '-s', 'mcap', '-o', str(recorded), *topics)
    ros.start('sim', 'ros2', 'run', 'qrl_nav', 'sim_node', '--ros-args', *LOCKSTEP,
              '-r', 'cmd_vel:=/trainer/cmd_vel')
    ros.start('agent', 'ros2', 'run', 'qrl_nav', 'agent_node', '--ros-args', *LOCKSTEP,
              '-p', 'policy:=q_8_5_3x3')
    ros.start('runner', 'ros2', 'run', 'qrl_nav', 'trainer_node', '--ros-args',
              '-p', 'learn:=false', '-p', 'episodes:=10', '-p', 'model:=c_7_7',
              '-p', f'output_dir:={run}', '-p', f'eval_seed:={config.eval_seed}',
              '-p', f'eval_start_noise_m:={config.eval_start_noise_m}',
              '-p', f'eval_start_noise_yaw_rad:={config.eval_start_noise_yaw_rad}')
    assert ros.wait('runner', 300) == 0, ros.logs()
    for name in ('record', 'agent', 'sim'):
        assert ros.interrupt(name) == 0, ros.logs()
    summary = json.loads((run / 'summary.json').read_text())
    details = summary['episodes_detail']
    print('over rclpy:', {k: summary[k] for k in ('successes', 'reward_mean', 'steps_mean')},
          'in-process:', {k: expected[k] for k in ('successes', 'reward_mean', 'steps_mean')})
    assert summary['episodes'] == 10 and summary['successes'] == expected['successes'] == 10
    assert summary['steps_mean'] == pytest.approx(expected['steps_mean'], abs=0.5)
    assert summary['reward_mean'] == pytest.approx(expected['reward_mean'], abs=0.05)
    # ten distinct episodes, from the evaluation's ten start poses
    by_stamp = {(msg.header.stamp.sec, msg.header.stamp.nanosec):  # a resend repeats one
                (msg.pose.pose.position.x, msg.pose.pose.position.y)
                for _, _, msg in BagReader(run / 'bag_0').messages(['/initialpose'])}
    starts = [by_stamp[stamp] for stamp in sorted(by_stamp)]
    assert len(starts) == 10 and len({(round(x, 6), round(y, 6)) for x, y in starts}) == 10
    np.testing.assert_allclose(starts, [path[0] for path in expected['paths']], atol=1e-9)
    assert len({d['steps'] for d in details}) >= 1 and len({d['return'] for d in details}) > 1

    # the session as ros2 bag record saw it: read by qrl-nav bag, learned from offline
    assert (recorded / 'metadata.yaml').is_file(), ros.logs()
    qrl_nav = [sys.executable, '-m', 'qrl_nav.cli']
    info = subprocess.run([*qrl_nav, 'bag', 'info', str(recorded), '--json'], env=ros.env,
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    counts = {topic: value['count'] for topic, value in json.loads(info.stdout)['topics'].items()}
    assert counts['/trainer/cmd_vel'] >= summary['steps'] and counts['/initialpose'] >= 10
    assert counts['/map'] == 1 and counts['/tf_static'] == 1
    trained = subprocess.run([*qrl_nav, 'train', '--from-bag', str(recorded), '--model',
                              'c_7_7', '--maze', '3x3', '--steps', '40', '--quiet', '--out',
                              str(tmp_path / 'offline')], env=ros.env, capture_output=True,
                             text=True, timeout=300)
    assert trained.returncode == 0, trained.stdout + trained.stderr
    offline = json.loads((tmp_path / 'offline' / 'summary.json').read_text())
    assert offline['transitions'] == summary['steps'], offline
    replay = subprocess.run([*qrl_nav, 'bag', 'replay', str(recorded), '--fast', '--delay', '0',
                             '--topics', '/odom', '/map'], env=ros.env, capture_output=True,
                            text=True, timeout=120)
    assert replay.returncode == 0 and 'replayed' in replay.stdout + replay.stderr, replay

    # ros2 bag accepts the bags qrl_nav writes: the runner's bag plays back in full
    out = ros.ros2_ok('bag', 'info', str(run / 'bag_0'), expect='/initialpose')
    assert f'Count: {counts["/initialpose"]} ' in out.split('/initialpose')[1].splitlines()[0]
    played = ros.ros2('bag', 'play', str(run / 'bag_0'), '--rate', '4', '--delay', '1',
                      timeout_s=120)
    assert played.returncode == 0, played.stdout + played.stderr


COUNTER = """
import json, os, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool
rclpy.init()
node = rclpy.create_node('counter')
counts = {'/scan': 0, '/collision': 0, '/map': 0}
def count(topic):
    def callback(msg):
        counts[topic] += 1
    return callback
node.create_subscription(LaserScan, '/scan', count('/scan'), qos_profile_sensor_data)
node.create_subscription(Bool, '/collision', count('/collision'), 100)
node.create_subscription(OccupancyGrid, '/map', count('/map'),
                         QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
print('ready', flush=True)
stop = sys.argv[1]
while not os.path.exists(stop):
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps(counts), flush=True)
"""


@pytest.mark.parametrize('bag', ['example', 'trainer'])
def test_ros2_bag_plays_the_bags_qrl_nav_writes(ros, tmp_path, bag):
    """``ros2 bag info`` and ``ros2 bag play``: bags/example_3x3 and a trainer_node bag."""
    from qrl_nav.bag import BagReader, BagWriter
    from qrl_nav.transport import dds_msgs

    if bag == 'example':
        path = REPO / 'bags' / 'example_3x3'
    else:  # what trainer_node writes, latched map included (its writer, its topics)
        from qrl_nav.mdp.kinematics import DiffDrive
        from qrl_nav.nodes.trainer_node import BAG_TOPICS
        from sim_node.node import Simulator

        path = tmp_path / 'bag_0'
        sim = Simulator('3x3', 360, 5.0, 0.5, DiffDrive(), lockstep=True)
        try:
            writer = BagWriter(path, custom_data={'qrl_nav.maze': '3x3'})
            for topic, (type_name, qos) in BAG_TOPICS.items():
                writer.add_topic(topic, getattr(dds_msgs, type_name, None)
                                 or dds_msgs.STRUCTS[f'{_package(type_name)}/msg/{type_name}'],
                                 qos)
            static = sim.static_messages()
            for key in ('tf_static', 'map', 'goal_marker'):
                writer.write('/' + key, static[key], 1_000)
            for step in range(12):
                messages = sim.reset(0.5, 0.5, 0.0) if step == 0 else sim.command((4.0, 5.0))
                for key in ('scan', 'odom', 'collision', 'clock', 'tf'):
                    writer.write('/' + key, messages[key], 2_000 + step * 10**8)
            writer.close()
        finally:
            sim.close()
    counts = {topic: value['count'] for topic, value in BagReader(path).info()['topics'].items()}
    out = ros.ros2_ok('bag', 'info', str(path), expect='Storage id:        mcap')
    for topic, count in counts.items():
        assert f'Topic: {topic} ' in out and f'Count: {count} ' in out, (topic, out)
    stop = tmp_path / 'stop'
    counter = ros.start('counter', sys.executable, '-c', textwrap.dedent(COUNTER), str(stop))
    wait_for(lambda: 'ready' in ros.log('counter'), 60, 'the counter', ros)
    time.sleep(1.0)
    # --delay: let the player's publishers match the counter before the first message
    played = ros.ros2('bag', 'play', str(path), '--delay', '1', timeout_s=120)
    assert played.returncode == 0, played.stdout + played.stderr
    time.sleep(1.0)
    stop.touch()
    assert counter.wait(30) == 0, ros.logs()
    received = probe_report(ros, 'counter')
    assert received['/collision'] == counts['/collision'] > 0  # reliable: every one
    assert 0 < received['/scan'] <= counts['/scan']  # sensor data: best effort
    assert received['/map'] == counts.get('/map', 0)


def _package(type_name: str) -> str:
    return {'OccupancyGrid': 'nav_msgs', 'Marker': 'visualization_msgs',
            'Path': 'nav_msgs'}[type_name]


# -- parameter overrides ----------------------------------------------------------------

# Parameter sources as a user writes them: entries for every node, for agent_node by a bare
# name, in any namespace, in one namespace, one level down, by its absolute name, nested
# under its namespace; -p for every node and for agent_node.
OVERRIDE_SOURCES = {
    'W': ('/**', 4), 'B': ('agent_node', 2), 'A': ('/**/agent_node', 1),
    'N': ('/robot1/agent_node', 6), 'S': ('/*/agent_node', 7), 'R': ('/agent_node', 8),
    'M': (('robot1', 'agent_node'), 9), 'p': ('-p', 'a:=3'), 'q': ('-p', 'agent_node:a:=5')}
RCLPY_OVERRIDES = """
import json, sys
import rclpy
from rclpy.node import Node
cases = json.loads(sys.argv[1])
values = {}
for case, (namespace, args) in cases.items():
    rclpy.init(args=['--ros-args', *args])
    node = Node('agent_node', namespace=namespace,
                automatically_declare_parameters_from_overrides=True)
    values[case] = node.get_parameter('a').value if node.has_parameter('a') else None
    node.destroy_node()
    rclpy.shutdown()
print(json.dumps(values))
"""


def test_parameter_overrides_resolve_as_rclpy_resolves_them(tmp_path, request):
    """The standalone backend's override order and name matching, against rclpy's own."""
    from itertools import permutations

    from qrl_nav.transport import ros_args

    args = {}
    for letter, (key, value) in OVERRIDE_SOURCES.items():
        if key == '-p':
            args[letter] = ['-p', value]
        else:
            document = {'ros__parameters': {'a': value}}
            for name in reversed((key,) if isinstance(key, str) else key):  # nested: robot1:
                document = {name: document}
            path = tmp_path / f'{letter}.yaml'
            path.write_text(yaml.safe_dump(document))
            args[letter] = ['--params-file', str(path)]
    orders = [*permutations(OVERRIDE_SOURCES, 2), *permutations('WBARpq', 3)]
    cases = {f'{namespace}|{"".join(order)}': (namespace, sum((args[s] for s in order), []))
             for namespace in ('', 'robot1', 'x/y') for order in orders}
    env = sourced_env([ROS_SETUP], {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'})
    env.update({'ROS_DOMAIN_ID': domain_id(request.node.name), 'ROS_LOG_DIR': str(tmp_path),
                'CYCLONEDDS_URI': LOOPBACK_CONFIG.as_uri()})
    result = subprocess.run([sys.executable, '-c', RCLPY_OVERRIDES, json.dumps(cases)],
                            env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    rclpy_values = json.loads(result.stdout.strip().splitlines()[-1])
    ours = {}
    for case, (namespace, case_args) in cases.items():
        overrides = ros_args.parse_ros_args(['node', '--ros-args', *case_args])[0]
        name = f'/{namespace}/agent_node' if namespace else '/agent_node'
        found, value, _ = ros_args.find_override('a', name, overrides)
        ours[case] = value if found else None
    differ = {case: (rclpy_values[case], ours[case]) for case in cases
              if rclpy_values[case] != ours[case]}
    assert not differ, f'(rclpy, ours) differ: {differ}'
    assert rclpy_values['|BWR'] == 8 and rclpy_values['|BWq'] == 4  # the order is rcl's
    assert rclpy_values['robot1|BA'] == 1 and rclpy_values['robot1|AB'] == 1


# -- mixed graphs -----------------------------------------------------------------------

def test_mixed_graphs_and_ros2_param_on_both_backends(ros, tmp_path):
    """
    Run rclpy sim_node with DDS agent_node, then the reverse; ``ros2 param`` on both.

    Episodes run in both graphs, and ``ros2 param`` tells the same of a parameter
    whichever backend serves it.
    """
    described, listed = {}, {}
    for sim_backend, agent_backend in (('rclpy', 'dds'), ('dds', 'rclpy')):
        run = tmp_path / f'{sim_backend}_sim'
        sim_args = ('--ros-args', *LOCKSTEP, '-r', 'cmd_vel:=/trainer/cmd_vel')
        agent_args = ('--ros-args', *LOCKSTEP, '-p', 'policy:=c_256_256_3x3',
                      '-p', 'max_linear_mps:=5')
        runner_args = ('--ros-args', '-p', 'learn:=false', '-p', 'episodes:=2',
                       '-p', 'model:=c_7_7', '-p', f'output_dir:={run}')
        for name, module, args, backend in (
                ('sim', 'sim_node.node', sim_args, sim_backend),
                ('agent', 'qrl_nav.nodes.agent_node', agent_args, agent_backend),
                ('runner', 'qrl_nav.nodes.trainer_node', runner_args, sim_backend)):
            if backend == 'dds':
                ros.start_dds(f'{name}_{sim_backend}', module, *args)
            else:
                executable = 'sim_node' if name == 'sim' else module.rsplit('.', 1)[1]
                ros.start(f'{name}_{sim_backend}', 'ros2', 'run', 'qrl_nav', executable, *args)
        out = ros.ros2_ok('param', 'describe', '/agent_node', 'max_linear_mps', 'cmd_type',
                          'exploration_noise', '--no-daemon', expect='Parameter name', tries=20)
        described[agent_backend] = out
        listed[agent_backend] = set(ros.ros2_ok('param', 'list', '/agent_node',
                                                '--no-daemon').split())
        assert 'Double value is: 5.0' in ros.ros2_ok('param', 'get', '/agent_node',
                                                     'max_linear_mps', '--no-daemon')
        assert 'Set parameter successful' in ros.ros2_ok(
            'param', 'set', '/agent_node', 'watchdog_timeout_s', '2', '--no-daemon')
        assert 'Double value is: 2.0' in ros.ros2_ok('param', 'get', '/agent_node',
                                                     'watchdog_timeout_s', '--no-daemon')
        out = ros.ros2('param', 'set', '/agent_node', 'exploration_noise', '20.0',
                       '--no-daemon')
        assert 'out of range' in out.stdout + out.stderr, out
        assert ros.wait(f'runner_{sim_backend}', 180) == 0, ros.logs()
        summary = json.loads((run / 'summary.json').read_text())
        assert summary['episodes'] == 2 and summary['successes'] == 2, summary
        for name in ('agent', 'sim'):
            assert ros.interrupt(f'{name}_{sim_backend}') == 0, ros.logs()
    assert described['dds'] == described['rclpy']
    assert 'Additional constraints: one of: twist, twist_stamped' in described['dds']
    # rclpy adds one parameter of its own (it serves type descriptions; the DDS backend not)
    assert listed['rclpy'] - listed['dds'] == {'start_type_description_service'}
    assert listed['dds'] <= listed['rclpy']
