# SPDX-License-Identifier: Apache-2.0
"""
Deploy a policy: agent_node against a robot, or against sim_node in free-running mode.

    ros2 launch qrl_nav deploy.launch.py policy:=c_256_256_3x3 sim:=true maze:=3x3
    ros2 launch qrl_nav deploy.launch.py policy:=runs/c_256_256_3x3_s1 sim:=false
        scan_topic:=/scan odom_topic:=/odom cmd_vel_topic:=/cmd_vel cmd_type:=twist_stamped

(the second command on one line).

With ``sim:=false`` only agent_node starts; point its topics at the robot's driver and
LiDAR. It publishes a zero command whenever scan or odom is older than the watchdog, and
one when it shuts down. It refuses weights on ``/policy_weights`` (``accept_policy_weights:
false``): the policy it loaded is the one it runs. With ``sim:=true`` both nodes run on sim
time (``use_sim_time``); on a robot, on its clock.
"""

# ruff sees the launch/ folder as first-party; launch is the ROS package.
from launch import LaunchDescription  # noqa: I001
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = {
    'policy': ('', 'shipped policy name, policy.pt, run directory or checkpoint.pt'),
    'sim': ('true', 'also start sim_node (free-running, wall-clock rate)'),
    'maze': ('3x3', 'sim_node maze'),
    'cmd_type': ('twist', "'twist' or 'twist_stamped' on cmd_vel"),
    'rate_hz': ('2.0', 'command rate'),
    'scan_topic': ('scan', 'sensor_msgs/LaserScan input'),
    'odom_topic': ('odom', 'nav_msgs/Odometry input (twist in the body frame)'),
    'cmd_vel_topic': ('cmd_vel', 'command output'),
}


def generate_launch_description() -> LaunchDescription:
    config = PathJoinSubstitution([FindPackageShare('qrl_nav'), 'config'])
    arg = {name: LaunchConfiguration(name) for name in ARGUMENTS}
    sim = Node(
        package='qrl_nav', executable='sim_node', name='sim_node', output='screen',
        condition=IfCondition(arg['sim']),
        parameters=[PathJoinSubstitution([config, 'sim_node.yaml']),
                    {'maze': arg['maze'], 'lockstep': False, 'cmd_type': arg['cmd_type'],
                     'use_sim_time': arg['sim']}],
        remappings=[('scan', arg['scan_topic']), ('odom', arg['odom_topic']),
                    ('cmd_vel', arg['cmd_vel_topic'])])
    agent = Node(
        package='qrl_nav', executable='agent_node', name='agent_node', output='screen',
        parameters=[PathJoinSubstitution([config, 'agent_node.yaml']),
                    {'policy': arg['policy'], 'cmd_type': arg['cmd_type'],
                     'rate_hz': arg['rate_hz'], 'lockstep': False, 'use_sim_time': arg['sim'],
                     'accept_policy_weights': False}],  # nobody replaces a deployed policy
        remappings=[('scan', arg['scan_topic']), ('odom', arg['odom_topic']),
                    ('cmd_vel', arg['cmd_vel_topic'])])
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, description) in ARGUMENTS.items()),
        sim, agent,
    ])
