# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Train over topics: sim_node, agent_node and trainer_node in lockstep.

    ros2 launch qrl_nav train.launch.py model:=c_256_256 maze:=3x3 seed:=1 steps:=120000

The trainer answers every observation (sim_node's ``cmd_vel`` is remapped to
``/trainer/cmd_vel``): it forwards agent_node's exploring command, or a uniform random
one before ``learning_starts``, or resets the episode (see ``qrl_nav/nodes/topic_trainer.py``).
Every node runs on sim time (``use_sim_time``: sim_node's ``/clock``). agent_node takes
the trainer's weights on ``/policy_weights`` (``accept_policy_weights: true``, which
only this launch sets). The launch ends when the trainer has spent its steps.
"""

# ruff sees the launch/ folder as first-party; launch is the ROS package.
from launch import LaunchDescription  # noqa: I001
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

MODEL_OPTIONS = ('feature_scaling', 'circuit_actor_output', 'circuit_layer0', 'circuit_encoding')
ARGUMENTS = {
    'model': ('q_8_5', 'zoo model name, e.g. q_8_5, h_4_5, c_256_256'),
    'maze': ('3x3', 'maze name or maze YAML path'),
    'seed': ('1', 'seed of the learner, its random actions and the exploration noise'),
    'steps': ('120000', 'environment steps to train'),
    'exploration_noise': ('1.0', 'agent_node Gaussian noise std, rad/s per wheel'),
    'learning_starts': ('5000', 'uniform random actions and no updates before this step'),
    'feature_scaling': ('raw', "circuit input: 'raw' or 'pi'"),
    'circuit_actor_output': ('linear', "circuit actor: 'linear' (paper) or 'tanh'"),
    'circuit_layer0': ('entangled', "circuit layer 0: 'entangled' (paper) or 'rotations'"),
    'circuit_encoding': ('xyz', "encoding axes: 'xyz' (X, Y, Z, X, ...), 'x', 'y' or 'z'"),
    'output_dir': ('runs/trainer_node', 'run directory: checkpoint, policy, log, bags'),
}


def generate_launch_description() -> LaunchDescription:
    config = PathJoinSubstitution([FindPackageShare('qrl_nav'), 'config'])
    arg = {name: LaunchConfiguration(name) for name in ARGUMENTS}
    # The circuit options, given alike to the agent and the trainer (one circuit for both).
    model_options = {name: arg[name] for name in MODEL_OPTIONS}
    sim = Node(
        package='qrl_nav', executable='sim_node', name='sim_node', output='screen',
        parameters=[PathJoinSubstitution([config, 'sim_node.yaml']),
                    {'maze': arg['maze'], 'lockstep': True, 'cmd_type': 'twist_stamped',
                     'use_sim_time': True}],
        remappings=[('cmd_vel', '/trainer/cmd_vel')])
    agent = Node(
        package='qrl_nav', executable='agent_node', name='agent_node', output='screen',
        parameters=[PathJoinSubstitution([config, 'agent_node.yaml']),
                    {'policy': arg['model'], 'lockstep': True, 'cmd_type': 'twist_stamped',
                     'exploration_noise': arg['exploration_noise'], 'seed': arg['seed'],
                     'accept_policy_weights': True,  # the trainer's learner drives it
                     'allow_untrained': True,  # fresh weights until the learner's arrive
                     **model_options, 'use_sim_time': True}])
    trainer = Node(
        package='qrl_nav', executable='trainer_node', name='trainer_node', output='screen',
        parameters=[PathJoinSubstitution([config, 'trainer_node.yaml']),
                    {'model': arg['model'], 'maze': arg['maze'], 'seed': arg['seed'],
                     'steps': arg['steps'], 'output_dir': arg['output_dir'],
                     **model_options, 'ddpg.learning_starts': arg['learning_starts'],
                     'use_sim_time': True}])
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, description) in ARGUMENTS.items()),
        sim, agent, trainer,
        RegisterEventHandler(OnProcessExit(target_action=trainer,
                                           on_exit=[EmitEvent(event=Shutdown())])),
    ])
