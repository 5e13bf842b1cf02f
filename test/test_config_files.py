# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Every YAML the project reads: unknown keys, wrong types and bad ranges name file and key."""

import os
from pathlib import Path
import re
import subprocess
import sys
import textwrap

from node_processes import domain_id
import pytest
import yaml

from qrl_nav.cli import main
from qrl_nav.errors import ConfigError
from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import DDPGConfig
from qrl_nav.transport import ros_args
from sim_node.mazes import load_maze

REPO = Path(__file__).resolve().parents[1]


def write_yaml(path: Path, document) -> Path:
    path.write_text(yaml.safe_dump(document))
    return path


# ----------------------------------------------------------------------------- TrainConfig

BAD_TRAIN_CONFIGS = [
    ({'steps': '12'}, r"steps: '12' is a string, expected an int"),
    ({'seed': 1.5}, r'seed: 1\.5 is a float, expected an int'),
    ({'seed': -1}, r'seed: -1 is outside \[0, '),
    ({'steps': True}, r'steps: True is a bool, expected an int'),
    ({'steps': 0}, r'steps: 0 is outside \[1, inf\)'),
    ({'eval_episodes': 0}, r'eval_episodes: 0 is outside \[1, inf\)'),
    ({'threads': 0}, r'threads: 0 is outside \[1, inf\)'),
    ({'eval_start_noise_m': -0.1}, r'eval_start_noise_m: -0\.1 is outside \[0\.0, inf\)'),
    ({'eval_start_noise_yaw_rad': '.nan'}, r"eval_start_noise_yaw_rad: '\.nan' is a string"),
    ({'compile': 'yes please'}, r"compile: 'yes please' is a string, expected a bool"),
    ({'maze': 3}, r'maze: 3 is an int, expected a string'),
    ({'model': 'x_1_2'}, r"model 'x_1_2': unknown model name; families"),
    ({'model': 'q_99_5'}, r'qubits must be in 2\.\.'),
    ({'reward_variant': 'sparse'}, r"reward_variant: 'sparse' is not one of \['progress'"),
    ({'feature_scaling': 'unit'}, r"feature_scaling: 'unit' is not one of \['raw', 'pi'\]"),
    ({'circuit_layer0': 'ring'}, r"circuit_layer0: 'ring' is not one of"),
    ({'learning_rate': 0.1}, r"config: unknown key\(s\) \['learning_rate'\]; allowed: \["),
    ({'ddpg': 3}, r'ddpg: 3 is not a mapping'),
    ({'ddpg': {'lr': 0.1}}, r"ddpg: unknown key\(s\) \['lr'\]; allowed: \['gamma'"),
    ({'ddpg': {'learning_rate': 'fast'}}, r"ddpg\.learning_rate: 'fast' is a string, "
                                          r'expected a number'),
    ({'ddpg': {'learning_rate': 0}}, r'ddpg\.learning_rate: 0\.0 is outside \(0\.0, inf\)'),
    ({'ddpg': {'batch_size': 64.0}}, r'ddpg\.batch_size: 64\.0 is a float, expected an int'),
    ({'ddpg': {'gamma': 1.5}}, r'ddpg\.gamma: 1\.5 is outside \[0, 1\]'),
    ({'ddpg': {'clip_actions': 1}}, r'ddpg\.clip_actions: 1 is an int, expected a bool'),
    ({'ddpg': {'noise_units': 'm'}}, r"ddpg\.noise_units: 'm' is not one of"),
    ({'ddpg': {'tau': float('inf')}}, r'ddpg\.tau: inf is not a finite number'),
    ({'physics_dt_s': 0.03}, r'physics_dt_s: physics_dt_s 0\.03 does not divide 0\.5 s'),
    ({'physics_dt_s': 0}, r'physics_dt_s: physics_dt_s must be in \(0, 0\.5\]'),
]


@pytest.mark.parametrize('values,message', BAD_TRAIN_CONFIGS,
                         ids=[str(values) for values, _ in BAD_TRAIN_CONFIGS])
def test_a_bad_train_config_file_names_file_key_and_allowed(tmp_path: Path, values: dict,
                                                             message: str) -> None:
    path = write_yaml(tmp_path / 'run.yaml', {'model': 'c_7_7', **values})
    with pytest.raises(ConfigError, match=rf'^{tmp_path / "run.yaml"}: .*{message}'):
        TrainConfig.from_yaml(path)


def test_qrl_nav_train_config_reports_one_line(tmp_path: Path, capsys) -> None:
    path = write_yaml(tmp_path / 'run.yaml', {'model': 'c_7_7', 'steps': '12'})
    assert main(['train', '--config', str(path), '--out', str(tmp_path / 'r')]) == 2
    error = capsys.readouterr().err
    assert f"{path}: steps: '12' is a string, expected an int" in error
    assert 'Traceback' not in error and not (tmp_path / 'r').exists()


@pytest.mark.parametrize('text', ['[1, 2]', 'steps: [', '\xff\xfe: 1'])
def test_a_train_config_that_is_not_a_mapping_names_the_file(tmp_path: Path,
                                                              text: str) -> None:
    path = tmp_path / 'run.yaml'
    path.write_bytes(text.encode('latin-1'))
    with pytest.raises(ConfigError, match=rf'^{path}: '):
        TrainConfig.from_yaml(path)


def test_whole_numbers_widen_to_floats_and_every_shipped_config_loads() -> None:
    config = TrainConfig.from_dict({'eval_start_noise_m': 0, 'ddpg': {'learning_rate': 1}})
    assert type(config.eval_start_noise_m) is float and config.ddpg.learning_rate == 1.0
    shipped = sorted(REPO.glob('docs/results/*/config.yaml'))
    assert shipped
    for path in shipped:
        TrainConfig.from_yaml(path)
    assert DDPGConfig.from_dict(TrainConfig().ddpg.to_dict()) == DDPGConfig()


# ----------------------------------------------------------------------------- mazes

GOOD_MAZE = {'size': 3, 'start': {'xy': [0.5, 0.5]}, 'goal': {'xy': [2.5, 2.5]},
             'boxes': [{'center': [1.5, 1.5], 'half_extents': [0.2, 0.2]}]}
BAD_MAZES = [
    ({'sizes': 3}, r'maze key sizes is unknown; allowed: name, size, start'),
    ({'size': '3'}, r"maze key size must be a finite number, got '3'"),
    ({'size': 0}, r'maze key size must be positive'),
    ({'size': 1e6}, r'maze key size must be in \(0, 100\] m'),
    ({'name': ['a']}, r"maze key name must be a non-empty string, got \['a'\]"),
    ({'boxes': 5}, r'maze key boxes must be a list, got 5'),
    ({'cylinders': {'center': [1, 1]}}, r'maze key cylinders must be a list'),
    ({'boxes': [{'center': [1.5, 1.5], 'size': [1, 1]}]},
     r'maze key boxes\[0\]\.size is unknown; allowed: center, half_extents'),
    ({'boxes': [{'center': [1.5, 1.5], 'half_extents': [0.2, -1]}]},
     r'boxes\[0\]\.half_extents\[1\] must be positive'),
    ({'boxes': [{'center': [9, 1.5], 'half_extents': [0.2, 0.2]}]},
     r'boxes\[0\]\.center \(9\.0, 1\.5\) is outside the arena \[0, 3\]'),
    ({'goal': {'xy': [2.5, 'x']}}, r"goal\.xy\[1\] must be a finite number, got 'x'"),
    ({'goal': {'xy': [5, 5]}}, r'goal\.xy \(5\.0, 5\.0\) is outside the arena'),
    ({'start': {'xy': [1.5, 1.5]}}, r'start\.xy \(1\.5, 1\.5\) is inside or touching boxes'),
    ({'start': {'xy': [0.5, 0.5], 'yaw': 1}}, r'maze key start\.yaw is unknown'),
]


@pytest.mark.parametrize('change,message', BAD_MAZES, ids=[str(c) for c, _ in BAD_MAZES])
def test_a_bad_maze_file_names_file_key_and_allowed(tmp_path: Path, change: dict,
                                                    message: str) -> None:
    path = write_yaml(tmp_path / 'maze_bad.yaml', {**GOOD_MAZE, **change})
    with pytest.raises(ConfigError, match=rf'^{path}: .*{message}'):
        load_maze(path)


def test_maze_files_that_are_no_mapping_or_unreadable(tmp_path: Path) -> None:
    assert load_maze(write_yaml(tmp_path / 'maze_ok.yaml', GOOD_MAZE)).size == 3.0
    listed = write_yaml(tmp_path / 'maze_list.yaml', [1, 2])
    with pytest.raises(ConfigError, match=r'maze_list\.yaml: a maze \(keys name, size'):
        load_maze(listed)
    binary = tmp_path / 'maze_binary.yaml'
    binary.write_bytes(b'\xff\xfe\x00')
    with pytest.raises(ConfigError, match=r'maze_binary\.yaml cannot be read|not valid YAML'):
        load_maze(binary)
    folder = tmp_path / 'maze_folder.yaml'
    folder.mkdir()
    with pytest.raises(ConfigError, match='maze_folder.yaml does not exist'):
        load_maze(folder)


# ----------------------------------------------------------------------------- parameters

def params_file(path: Path, node: str, params: dict) -> Path:
    return write_yaml(path, {node: {'ros__parameters': params}})


@pytest.mark.parametrize('value,kind', [(None, 'NoneType'), ([1, 'a'], 'list'),
                                        ([1, 2.5], 'list'), ([[1]], 'list'),
                                        ([None], 'list')])
def test_a_parameter_value_no_ros_type_holds_names_file_node_and_key(
        tmp_path: Path, value, kind: str) -> None:
    path = params_file(tmp_path / 'p.yaml', 'agent_node', {'rate_hz': 2.0, 'odd': value})
    with pytest.raises(ConfigError, match=rf"--params-file {path}: agent_node: parameter "
                                          rf"'odd' is .*\({kind}\); a parameter is a bool"):
        ros_args.load_params_file(str(path))


def test_ros_parameters_must_be_a_mapping(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / 'p.yaml', {'agent_node': {'ros__parameters': [1, 2]}})
    with pytest.raises(ConfigError, match=r'agent_node\.ros__parameters is \[1, 2\], '
                                          'expected a map'):
        ros_args.load_params_file(str(path))


def test_a_parameter_of_the_wrong_type_names_its_file(tmp_path: Path) -> None:
    """The DDS node's declare path: the override from a file, checked, names the file."""
    from qrl_nav.transport.parameters import ParameterStore

    path = params_file(tmp_path / 'p.yaml', 'agent_node', {'rate_hz': 'fast', 'seed': 3})
    overrides = ros_args.load_params_file(str(path))
    found, value, source = ros_args.find_override('rate_hz', 'agent_node', overrides)
    assert (found, value, source) == (True, 'fast', f'--params-file {path}')
    store = ParameterStore('agent_node')
    with pytest.raises(ConfigError, match=r"Wrong parameter type for rate_hz: expected "
                                          r"double, got string 'fast'"):
        store.declare('rate_hz', 2.0, override=(found, value))
    found, value, _ = ros_args.find_override('seed', 'agent_node', overrides)
    assert store.declare('seed', 0, override=(found, value)).value == 3
    assert ros_args.find_override('absent', 'agent_node', overrides)[0] is False


def test_a_parameter_the_node_never_declares_is_an_error(tmp_path: Path) -> None:
    path = params_file(tmp_path / 'p.yaml', 'agent_node', {'rate_hz': 2.0, 'rate_hs': 3.0})
    wildcard = write_yaml(tmp_path / 'all.yaml', {'/**': {'ros__parameters': {'x': 1}},
                                                   'sim_node': {'ros__parameters': {'y': 2}}})
    overrides = ros_args.parse_ros_args(['n', '--ros-args', '--params-file', str(wildcard),
                                         '-p', 'z:=1'])[0]
    ros_args.check_declared('agent_node', {'rate_hz'}, overrides)  # others' and /** entries
    overrides += ros_args.load_params_file(str(path))
    with pytest.raises(ConfigError, match=rf'^--params-file {path}: agent_node has no '
                                          r'parameter rate_hs; its parameters: rate_hz, seed'):
        ros_args.check_declared('agent_node', {'rate_hz', 'seed'}, overrides)
    typo = ros_args.parse_ros_args(['n', '--ros-args', '-p', 'agent_node:rat:=1'])[0]
    with pytest.raises(ConfigError, match=r'^--ros-args -p: agent_node has no parameter rat'):
        ros_args.check_declared('agent_node', {'rate_hz'}, typo)


TYPO_NODE = """
    import sys
    from qrl_nav import transport
    transport.init(sys.argv)
    node = transport.Node('agent_node')
    node.declare_parameter('rate_hz', 2.0)
    transport.spin_once(node, 0.01)
    print('spun')
"""


@pytest.mark.dds
def test_a_node_started_with_a_typo_in_its_params_file_stops_naming_it(
        tmp_path: Path, request) -> None:
    env = {**os.environ, 'QRL_NAV_TRANSPORT': 'dds',
           'ROS_DOMAIN_ID': domain_id(request.node.name),
           'QRL_NAV_DDS_TAG': f'qrl_nav_config_{os.getpid()}',
           'PYTHONPATH': str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', '')}
    env.pop('CYCLONEDDS_URI', None)
    good = params_file(tmp_path / 'good.yaml', 'agent_node', {'rate_hz': 4.0})
    typo = params_file(tmp_path / 'typo.yaml', 'agent_node', {'rate_hs': 4.0})
    runs = {}
    for path in (good, typo):
        runs[path.name] = subprocess.run(
            [sys.executable, '-c', textwrap.dedent(TYPO_NODE), '--ros-args', '--params-file',
             str(path)], env=env, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert runs['good.yaml'].returncode == 0 and 'spun' in runs['good.yaml'].stdout
    assert runs['typo.yaml'].returncode != 0 and 'spun' not in runs['typo.yaml'].stdout
    assert (f'--params-file {typo}: /agent_node has no parameter rate_hs; its parameters: '
            'rate_hz, use_sim_time') in runs['typo.yaml'].stderr


def test_parameter_file_keys_nest_and_are_checked_as_rcl_checks_them(tmp_path: Path) -> None:
    nested = write_yaml(tmp_path / 'nested.yaml', {
        'robot1': {'agent_node': {'ros__parameters': {'rate_hz': 4.0}}},
        '/**/sim_node': {'ros__parameters': {'maze': '4x4'}}})
    overrides = ros_args.load_params_file(str(nested))
    assert sorted(key for key, _ in overrides) == ['/**/sim_node', 'robot1/agent_node']
    assert ros_args.find_override('rate_hz', '/robot1/agent_node', overrides)[:2] == (True, 4.0)
    assert not ros_args.find_override('rate_hz', '/agent_node', overrides)[0]
    assert ros_args.find_override('maze', '/a/b/sim_node', overrides)[:2] == (True, '4x4')
    for key in ('agent_*', 'agent_node/', '//agent_node', 'robot-1/agent_node', '1st'):
        bad = write_yaml(tmp_path / 'bad.yaml', {key: {'ros__parameters': {'x': 1}}})
        with pytest.raises(ConfigError, match=rf"--params-file {bad}: node "
                                              rf"'{re.escape(key)}': .* is no name"):
            ros_args.load_params_file(str(bad))
    for prefix in ('/robot1/agent_node', 'robot1/agent_node', '/**', '**', 'agent_*'):
        with pytest.raises(ConfigError, match=r'is no bare node name'):
            ros_args.parse_ros_args(['n', '--ros-args', '-p', f'{prefix}:rate_hz:=1'])


def test_the_typo_check_skips_patterns_and_warns_of_a_bare_key_under_a_namespace(
        tmp_path: Path) -> None:
    patterns = write_yaml(tmp_path / 'patterns.yaml', {
        '/robot1/*': {'ros__parameters': {'maze': '3x3'}},
        '**': {'ros__parameters': {'other': 1}},
        'agent_node': {'ros__parameters': {'rate_hs': 1.0}}})
    overrides = ros_args.load_params_file(str(patterns))
    warnings = ros_args.check_declared('/robot1/agent_node', {'rate_hz'}, overrides)
    assert warnings == [f"--params-file {patterns}: its entry 'agent_node' names /agent_node, "
                        'not this node /robot1/agent_node, so its values do not apply here; '
                        "'/**/agent_node' names agent_node in any namespace"]
    with pytest.raises(ConfigError, match='/agent_node has no parameter rate_hs'):
        ros_args.check_declared('/agent_node', {'rate_hz'}, overrides)
    # the same node, declarations and number of entries: a new typo is still found
    good = ros_args.parse_ros_args(['n', '--ros-args', '-p', 'agent_node:rate_hz:=1'])[0]
    assert ros_args.check_declared('/agent_node', {'rate_hz'}, good) == []
    typo = ros_args.parse_ros_args(['n', '--ros-args', '-p', 'agent_node:rate_hs:=1'])[0]
    with pytest.raises(ConfigError, match='has no parameter rate_hs'):
        ros_args.check_declared('/agent_node', {'rate_hz'}, typo)
