# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Launch files and the parameter YAML of the three nodes.

The launch files load under launch_ros (skipped without it); every YAML key is a
parameter its node declares, and the YAML defaults are the library's (DiffDrive,
FeatureConfig, TrainConfig, DDPGConfig).
"""

import importlib.util
import json
import os
from pathlib import Path
import subprocess
import sys
import textwrap

from node_processes import domain_id
import pytest
import yaml

from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import DDPGConfig
from qrl_nav.mdp.features import LIDAR_ANGLES_RAD, FeatureConfig
from qrl_nav.mdp.kinematics import DiffDrive

REPO = Path(__file__).resolve().parent.parent
NODES = ('sim_node', 'agent_node', 'trainer_node')


def params(node: str) -> dict:
    document = yaml.safe_load((REPO / 'config' / f'{node}.yaml').read_text())
    return document[f'/**/{node}']['ros__parameters']


def flatten(values: dict, prefix: str = '') -> dict:
    flat = {}
    for key, value in values.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def test_yaml_defaults_are_the_library_defaults():
    drive, features = DiffDrive(), FeatureConfig()
    for node in NODES:
        values = params(node)
        for name in ('wheel_radius_m', 'wheel_separation_m', 'wheel_speed_min_radps',
                     'wheel_speed_max_radps'):
            assert values[name] == getattr(drive, name), (node, name)
        if node != 'agent_node':  # a policy carries its own range
            assert values['max_range_m'] == features.max_range_m
    assert params('sim_node')['base_radius_m'] == drive.base_radius_m
    assert params('agent_node')['lidar_angles_rad'] == list(LIDAR_ANGLES_RAD)
    trainer = params('trainer_node')
    defaults = TrainConfig()
    for name in ('model', 'maze', 'seed', 'steps', 'checkpoint_every', 'feature_scaling',
                 'reward_variant', 'max_episode_steps', 'threads'):
        assert trainer[name] == getattr(defaults, name), name
    assert trainer['ddpg'] == DDPGConfig().to_dict()


# Builds the three nodes with their YAML files and prints what they declared.
DECLARED = """
import json, sys
from qrl_nav import transport
args = ['x', '--ros-args']
for node in ('sim_node', 'agent_node', 'trainer_node'):
    args += ['--params-file', f'config/{node}.yaml']
args += ['--params-file', sys.argv[2]]  # last: its entries win, as a later -p would
transport.init(args)
from sim_node.node import SimNode
from qrl_nav.nodes.agent_node import AgentNode
from qrl_nav.nodes.trainer_node import TrainerNode
declared = {}
for cls in (SimNode, AgentNode, TrainerNode):
    node = cls()
    declared[node.get_name()] = {k: p.value for k, p in node.impl.parameters.parameters.items()}
    node.destroy_node()
transport.try_shutdown()
print(json.dumps(declared))
"""


@pytest.mark.dds
def test_every_yaml_key_is_a_declared_parameter(tmp_path, request):
    env = dict(os.environ)
    env.pop('CYCLONEDDS_URI', None)
    env['ROS_DOMAIN_ID'] = domain_id(request.node.name)
    env['QRL_NAV_DDS_TAG'] = f'qrl_nav_launch_{os.getpid()}_{request.node.name}'
    env['QRL_NAV_TRANSPORT'] = 'dds'
    env['PYTHONPATH'] = str(REPO) + os.pathsep + env.get('PYTHONPATH', '')
    overrides = tmp_path / 'overrides.yaml'
    overrides.write_text(yaml.safe_dump({
        'agent_node': {'ros__parameters': {'policy': 'c_7_7', 'allow_untrained': True}},
        'trainer_node': {'ros__parameters': {'output_dir': str(tmp_path / 'run'),
                                             'record_bag': False}}}))
    result = subprocess.run([sys.executable, '-c', textwrap.dedent(DECLARED), str(tmp_path),
                             str(overrides)],
                            env=env, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    declared = json.loads(result.stdout.strip().splitlines()[-1])
    for node in NODES:
        for name, value in flatten(params(node)).items():
            assert name in declared[node], f'{node}.yaml: {name} is not a parameter'
            if name not in ('output_dir', 'record_bag'):
                assert declared[node][name] == value, (node, name)


def load_launch_file(name: str):
    spec = importlib.util.spec_from_file_location(name.replace('.', '_'),
                                                  REPO / 'launch' / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_robot_profiles_set_declared_agent_parameters_within_their_ranges():
    from qrl_nav.nodes.agent_node import PARAMETERS
    profiles = sorted((REPO / 'config' / 'robots').glob('*.yaml'))
    assert {path.stem for path in profiles} >= {'turtlebot2', 'turtlebot3_burger',
                                                 'turtlebot3_waffle_pi'}
    for path in profiles:
        values = yaml.safe_load(path.read_text())['/**/agent_node']['ros__parameters']
        for name, value in values.items():
            assert name in PARAMETERS, f'{path.name}: {name} is no agent_node parameter'
            param = PARAMETERS[name]
            assert type(value) is type(param.default), (path.name, name)
            if param.choices:
                assert value in param.choices, (path.name, name)
    burger = yaml.safe_load((REPO / 'config' / 'robots' / 'turtlebot3_burger.yaml').read_text())
    assert burger['/**/agent_node']['ros__parameters']['max_linear_mps'] == 0.22


@pytest.mark.parametrize('namespace', ['', '/robot1', '/fleet/robot1'])
def test_shipped_parameter_files_reach_their_nodes_under_any_namespace(namespace):
    """deploy.launch.py namespace:=... keeps the profile: a bare agent_node: key would not."""
    from qrl_nav.transport import ros_args
    files = [*(REPO / 'config' / f'{node}.yaml' for node in NODES),
             *sorted((REPO / 'config' / 'robots').glob('*.yaml'))]
    for path in files:
        for key, values in ros_args.load_params_file(str(path)):
            node = key.rpartition('/')[2]
            for name, value in values.items():
                found = ros_args.find_override(name, f'{namespace}/{node}', [(key, values)])
                assert found[:2] == (True, value), (path.name, key, name, namespace)


def test_deploy_launch_takes_a_robot_a_params_file_a_namespace_and_sim_time():
    pytest.importorskip('launch_ros', reason='launch_ros is not importable from this venv; '
                        'test_ros2.py runs the launch file under ros2 launch')
    from launch.actions import DeclareLaunchArgument
    description = load_launch_file('deploy.launch.py').generate_launch_description()
    declared = {entity.name for entity in description.entities
                if isinstance(entity, DeclareLaunchArgument)}
    assert declared >= {'policy', 'robot', 'params_file', 'namespace', 'use_sim_time', 'sim'}


@pytest.mark.parametrize('name, executables', [
    ('train.launch.py', {'sim_node', 'agent_node', 'trainer_node'}),
])
def test_launch_files_describe_the_nodes(name, executables):
    pytest.importorskip('launch_ros', reason='launch_ros is not importable from this venv; '
                        'test_ros2.py runs both launch files under ros2 launch')
    from launch_ros.actions import Node

    description = load_launch_file(name).generate_launch_description()
    nodes = [entity for entity in description.entities if isinstance(entity, Node)]
    assert {node.node_executable for node in nodes} == executables
    assert all(node.node_package == 'qrl_nav' for node in nodes)
