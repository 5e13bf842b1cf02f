# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Deploy a policy: agent_node on a robot, or against sim_node in free-running mode.

    ros2 launch qrl_nav deploy.launch.py policy:=q_8_5_3x3 robot:=turtlebot3_burger sim:=false
    ros2 launch qrl_nav deploy.launch.py policy:=q_8_5_3x3 sim:=true maze:=3x3

``robot`` picks a profile, ``config/robots/<robot>.yaml`` (wheel geometry, velocity limits,
the command type the base takes); ``params_file`` adds the user's own parameter file after
it (its values win); ``namespace`` puts the nodes, and with them their relative topics,
under a namespace; ``use_sim_time`` defaults to ``sim``. With ``sim:=false`` only
agent_node starts: remap its topics to the robot's driver and LiDAR. It publishes a zero
command whenever scan or odom is older than the watchdog, and one when it shuts down; it
refuses untrained weights and weights on ``/policy_weights``: the policy it loaded is the
one it runs.
"""

from pathlib import Path

from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

# ruff sees the launch/ folder as first-party; launch is the ROS package.
from launch import LaunchDescription  # noqa: I001

ARGUMENTS = {
    'policy': ('', 'shipped policy name, policy.pt, run directory or checkpoint.pt'),
    'robot': ('turtlebot2', 'robot profile: config/robots/<robot>.yaml (turtlebot2, '
                            'turtlebot3_burger, turtlebot3_waffle_pi)'),
    'params_file': ('', 'a parameter file of your own, loaded after the profile'),
    'namespace': ('', 'namespace of the nodes and their topics'),
    'use_sim_time': ('', "the nodes' clock: true, false, or empty for the value of sim"),
    'sim': ('true', 'also start sim_node (free-running, wall-clock rate)'),
    'maze': ('3x3', 'sim_node maze'),
    'rate_hz': ('2.0', 'command rate: 2.0, the 0.5 s action the policy was trained with'),
    'scan_topic': ('scan', 'sensor_msgs/LaserScan input'),
    'odom_topic': ('odom', 'nav_msgs/Odometry input (twist in the body frame)'),
    'cmd_vel_topic': ('cmd_vel', 'command output'),
}


def nodes(context) -> list[Node]:
    """Build sim_node and agent_node from the launch arguments' values."""
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    config = Path(FindPackageShare('qrl_nav').perform(context)) / 'config'
    profile = config / 'robots' / f'{value["robot"]}.yaml'
    if not profile.is_file():
        known = sorted(path.stem for path in (config / 'robots').glob('*.yaml'))
        raise RuntimeError(f'robot:={value["robot"]}: no profile {profile}; known: {known}')
    files = [str(profile)] + ([value['params_file']] if value['params_file'] else [])
    sim = value['sim'].lower() == 'true'
    sim_time = (value['use_sim_time'] or value['sim']).lower() == 'true'
    remappings = [('scan', value['scan_topic']), ('odom', value['odom_topic']),
                  ('cmd_vel', value['cmd_vel_topic'])]
    agent = Node(
        package='qrl_nav', executable='agent_node', name='agent_node', output='screen',
        namespace=value['namespace'],
        parameters=[str(config / 'agent_node.yaml'), *files,
                    {'policy': value['policy'], 'rate_hz': float(value['rate_hz']),
                     'lockstep': False, 'use_sim_time': sim_time,
                     'allow_untrained': False,  # a model name's random weights never drive
                     'accept_policy_weights': False}],  # nobody replaces a deployed policy
        remappings=remappings)
    if not sim:
        return [agent]
    simulator = Node(
        package='qrl_nav', executable='sim_node', name='sim_node', output='screen',
        namespace=value['namespace'],
        parameters=[str(config / 'sim_node.yaml'), *files,
                    {'maze': value['maze'], 'lockstep': False, 'use_sim_time': sim_time}],
        remappings=remappings)
    return [simulator, agent]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, description) in ARGUMENTS.items()),
        OpaqueFunction(function=nodes),
    ])
