# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Model zoo: names, weight counts (paper Table 1), action heads, critics, determinism."""

import argparse
import copy
import json
import math

import pytest
import torch

from qrl_nav.errors import ConfigError
from qrl_nav.models import zoo
from qrl_nav.models.zoo import (
    PAPER_MODELS,
    ModelSpec,
    build_actor_critic,
    parse_model_name,
    weight_counts,
)

TABLE_1_TOTALS = {
    'q_4_3': 267, 'q_4_5': 427, 'q_8_3': 531, 'q_8_5': 851,
    'h_4_3': 381, 'h_4_5': 541, 'h_8_3': 645, 'h_8_5': 965,
    'c_7_7': 248, 'c_10_10': 413, 'c_12_12': 543, 'c_16_16': 851, 'c_256_256': 136451,
}


def seeded(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def observations(batch: int, seed: int = 1) -> torch.Tensor:
    """Observations within the feature bounds (LiDAR, speeds in [0, 1], yaw in [-pi, pi])."""
    obs = torch.rand(batch, 6, generator=seeded(seed))
    obs[:, 3] = (obs[:, 3] * 2 - 1) * math.pi
    return obs


def test_paper_models_are_table_1() -> None:
    assert PAPER_MODELS == tuple(TABLE_1_TOTALS)


@pytest.mark.parametrize('name', PAPER_MODELS)
def test_weight_counts_match_table_1(name: str) -> None:
    counts = weight_counts(name)
    assert counts['total'] == TABLE_1_TOTALS[name]
    assert counts['actor'] + counts['critic'] == counts['total']
    spec = parse_model_name(name)
    if spec.family != 'classical':
        q, layers = spec.qubits, spec.layers
        pre_actor, pre_critic = (42, 72) if spec.family == 'hybrid' else (0, 0)
        assert counts['actor'] == pre_actor + 3 * q + 3 * layers * q + 6 * layers * q + 2
        assert counts['critic'] == pre_critic + 3 * q + 3 * layers * q + 8 * layers * q + 1


def test_models_command_json(capsys: pytest.CaptureFixture) -> None:
    parser = argparse.ArgumentParser()
    zoo.add_commands(parser.add_subparsers())
    args = parser.parse_args(['models', '--json'])
    assert args.func(args) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0] == {'name': 'q_4_3', 'actor': 122, 'critic': 145, 'total': 267}
    assert {row['name']: row['total'] for row in rows} == TABLE_1_TOTALS
    args = parser.parse_args(['models', 'q_5_2'])
    assert args.func(args) == 0
    assert '| q_5_2 | quantum |' in capsys.readouterr().out


@pytest.mark.parametrize('name,spec', [
    ('q_8_5', ModelSpec('q_8_5', 'quantum', 8, 5)),
    ('h_4_3', ModelSpec('h_4_3', 'hybrid', 4, 3)),
    ('c_256_256', ModelSpec('c_256_256', 'classical', hidden=(256, 256))),
    ('q_5_2', ModelSpec('q_5_2', 'quantum', 5, 2)),
    ('c_3_9', ModelSpec('c_3_9', 'classical', hidden=(3, 9))),
])
def test_parse_model_name(name: str, spec: ModelSpec) -> None:
    assert parse_model_name(name) == spec


@pytest.mark.parametrize('name', ['x_4_3', 'q_8', 'q_8_5_1', 'Q_8_5', 'q_1_3', 'q_4_0',
                                  'c_0_5', 'q_99_1', '', 'q_a_b'])
def test_bad_model_names_list_families_and_patterns(name: str) -> None:
    with pytest.raises(ConfigError) as raised:
        parse_model_name(name)
    message = str(raised.value)
    assert repr(name) in message
    for text in ('quantum', 'hybrid', 'classical', 'q_<qubits>_<layers>',
                 'h_<qubits>_<layers>', 'c_<hidden1>_<hidden2>'):
        assert text in message
    with pytest.raises(ConfigError):
        build_actor_critic(name)


@pytest.mark.parametrize('name', ['q_4_3', 'h_4_3', 'c_7_7'])
def test_action_head(name: str) -> None:
    actor, critic = build_actor_critic(name, generator=seeded())
    for module in (actor, critic):
        assert module.model_name == name
        assert torch.equal(module.action_scale, torch.tensor([5.0, 5.0]))
        assert torch.equal(module.action_bias, torch.tensor([5.0, 5.0]))
    obs = observations(32)
    actions = actor(obs)
    assert actions.shape == (32, 2)
    # tanh and <Z> with unit output weights both lie in [-1, 1]: actions in [0, 10]
    assert bool(((actions >= 0.0) & (actions <= 10.0)).all())
    assert critic(obs, actions).shape == (32, 1)
    assert actor(obs[:1]).shape == (1, 2)


def test_action_bounds_set_scale_and_bias() -> None:
    actor, critic = build_actor_critic('q_4_3', action_low=-2.0, action_high=6.0)
    assert torch.equal(actor.action_scale, torch.tensor([4.0, 4.0]))
    assert torch.equal(critic.action_bias, torch.tensor([2.0, 2.0]))
    with pytest.raises(ConfigError, match=r'\[3.0, 1.0\]'):
        build_actor_critic('q_4_3', action_low=3.0, action_high=1.0)


def test_quantum_actor_is_bias_plus_scale_times_weighted_expectations() -> None:
    actor, _ = build_actor_critic('q_4_3', dtype=torch.float64, generator=seeded())
    with torch.no_grad():
        actor.output_weights.copy_(torch.tensor([0.5, -2.0]))
    obs = observations(5).double()
    expectations = actor.circuit(obs)
    want = 5.0 + 5.0 * expectations * torch.tensor([0.5, -2.0], dtype=torch.float64)
    assert torch.allclose(actor(obs), want)


@pytest.mark.parametrize('name', ['q_4_3', 'h_4_3'])
def test_tanh_circuit_actor_squashes_the_weighted_expectations(name: str) -> None:
    actor, _ = build_actor_critic(name, dtype=torch.float64, generator=seeded(),
                                  circuit_actor_output='tanh')
    linear, _ = build_actor_critic(name, dtype=torch.float64, generator=seeded())
    weights = torch.tensor([30.0, -0.4], dtype=torch.float64)
    with torch.no_grad():
        actor.output_weights.copy_(weights)
        linear.output_weights.copy_(weights)
    obs = observations(16).double()
    # Same weights, same circuit: tanh(w <Z>) where the paper's map has w <Z>.
    want = 5.0 + 5.0 * torch.tanh((linear(obs) - 5.0) / 5.0)
    assert torch.allclose(actor(obs), want)
    assert bool(((actor(obs) >= 0.0) & (actor(obs) <= 10.0)).all())
    assert not bool(((linear(obs) >= 0.0) & (linear(obs) <= 10.0)).all())


def test_unknown_circuit_actor_output_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"circuit_actor_output: 'relu'.*'linear', 'tanh'"):
        build_actor_critic('q_4_3', circuit_actor_output='relu')


def test_unknown_circuit_layer0_and_encoding_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"circuit_layer0: 'cz'.*'entangled', 'rotations'"):
        build_actor_critic('q_4_3', circuit_layer0='cz')
    with pytest.raises(ConfigError, match=r"circuit_encoding: 'zyx'.*'xyz', 'x', 'y', 'z'"):
        build_actor_critic('h_4_3', circuit_encoding='zyx')
    with pytest.raises(ConfigError, match='circuit_layer0'):
        build_actor_critic('q_4_3', layer0='rotations')


@pytest.mark.parametrize('name', ['q_4_3', 'q_8_5', 'h_4_5'])
@pytest.mark.parametrize('layer0', ['entangled', 'rotations'])
@pytest.mark.parametrize('encoding', ['xyz', 'x'])
def test_circuit_options_reach_both_circuits_and_keep_the_weights(name: str, layer0: str,
                                                                  encoding: str) -> None:
    """The options change the gates of actor and critic, never the number of weights."""
    actor, critic = build_actor_critic(name, circuit_layer0=layer0, circuit_encoding=encoding)
    for module in (actor, critic):
        assert (module.circuit.layer0, module.circuit.encoding) == (layer0, encoding)
    total = sum(zoo.count_weights(module) for module in (actor, critic))
    assert total == TABLE_1_TOTALS[name]


def test_default_circuit_is_the_papers_and_options_change_it() -> None:
    actor, _ = build_actor_critic('q_4_3', generator=seeded())
    assert (actor.circuit.layer0, actor.circuit.encoding) == ('entangled', 'xyz')
    obs = observations(5)
    outputs = {}
    for layer0 in ('entangled', 'rotations'):
        for encoding in ('xyz', 'x'):
            other, _ = build_actor_critic('q_4_3', circuit_layer0=layer0,
                                          circuit_encoding=encoding, generator=seeded())
            other.load_state_dict(actor.state_dict())
            outputs[layer0, encoding] = other(obs).detach()
    assert torch.equal(outputs['entangled', 'xyz'], actor(obs).detach())
    values = list(outputs.values())
    assert all(not torch.allclose(a, b) for i, a in enumerate(values) for b in values[i + 1:])


@pytest.mark.parametrize('name', ['q_4_3', 'h_4_3', 'c_7_7'])
def test_critic_normalises_action_to_unit_range(name: str) -> None:
    _, critic = build_actor_critic(name, dtype=torch.float64, generator=seeded())
    obs = observations(4).double()
    action = torch.tensor([[0.0, 10.0], [5.0, 5.0], [2.5, 7.5], [10.0, 0.0]],
                          dtype=torch.float64)
    normalised = torch.cat([obs, torch.tensor([[-1.0, 1.0], [0.0, 0.0], [-0.5, 0.5],
                                               [1.0, -1.0]], dtype=torch.float64)], dim=1)
    if name.startswith('c_'):
        want = critic.net(normalised)
    else:
        want = critic.circuit(critic.pre_layer(normalised)) * critic.output_weights
    assert torch.allclose(critic(obs, action), want)


@pytest.mark.parametrize('name', ['q_4_3', 'h_4_3', 'c_7_7'])
def test_parameter_groups_cover_every_weight_once(name: str) -> None:
    for module in build_actor_critic(name):
        groups = module.parameter_groups()
        assert set(groups) == {'output', 'body'}
        ids = [id(p) for group in groups.values() for p in group]
        assert len(ids) == len(set(ids))
        assert set(ids) == {id(p) for p in module.parameters()}
        if name.startswith('c_'):
            assert groups['output'] == []
        else:
            assert groups['output'] == [module.output_weights]


@pytest.mark.parametrize('name', ['q_4_3', 'h_4_3', 'c_7_7'])
def test_generator_fixes_the_weights(name: str) -> None:
    first = build_actor_critic(name, generator=seeded(3))
    second = build_actor_critic(name, generator=seeded(3))
    other = build_actor_critic(name, generator=seeded(4))
    for a, b, c in zip(first, second, other):
        for (key, value), same in zip(a.state_dict().items(), b.state_dict().values()):
            assert torch.equal(value, same), key
        assert any(not torch.equal(x, y) for x, y in zip(a.parameters(), c.parameters()))
    torch.manual_seed(7)
    global_first = build_actor_critic(name)
    torch.manual_seed(7)
    global_second = build_actor_critic(name)
    for a, b in zip(global_first, global_second):
        assert all(torch.equal(x, y) for x, y in zip(a.parameters(), b.parameters()))


def test_circuit_init_is_standard_normal_and_output_weights_one() -> None:
    actor, critic = build_actor_critic('q_8_5', generator=seeded())
    values = torch.cat([actor.circuit.weights.flatten(), actor.circuit.lambdas.flatten(),
                        critic.circuit.lambdas.flatten()])
    assert abs(values.mean().item()) < 0.15 and abs(values.std().item() - 1.0) < 0.1
    assert torch.equal(actor.output_weights, torch.ones(2))
    assert torch.equal(critic.output_weights, torch.ones(1))


def test_float64_and_gradients_through_the_action() -> None:
    actor, critic = build_actor_critic('q_4_3', dtype=torch.float64, generator=seeded())
    obs = observations(3).double()
    assert actor(obs).dtype == torch.float64
    # the DDPG actor loss backpropagates through the critic's action input
    loss = -critic(obs, actor(obs)).mean()
    loss.backward()
    assert all(p.grad is not None for p in actor.parameters())


def test_feature_scaling_pi_maps_bounds_to_pi() -> None:
    actor, critic = build_actor_critic('q_4_3', feature_scaling='pi', dtype=torch.float64)
    low = torch.tensor([zoo.OBS_LOW], dtype=torch.float64)
    high = torch.tensor([zoo.OBS_HIGH], dtype=torch.float64)
    assert torch.allclose(actor.input_scaling(low), torch.full((1, 6), -math.pi,
                                                               dtype=torch.float64))
    assert torch.allclose(actor.input_scaling(high), torch.full((1, 6), math.pi,
                                                                dtype=torch.float64))
    both = torch.cat([high, torch.ones(1, 2, dtype=torch.float64)], dim=1)
    assert torch.allclose(critic.input_scaling(both), torch.full((1, 8), math.pi,
                                                                 dtype=torch.float64))
    raw_actor, _ = build_actor_critic('q_4_3', dtype=torch.float64)
    assert isinstance(raw_actor.input_scaling, torch.nn.Identity)
    # same weights, different scaling: different actions
    raw_actor.load_state_dict(actor.state_dict(), strict=False)
    obs = observations(2).double()
    assert not torch.allclose(raw_actor(obs), actor(obs))
    with pytest.raises(ConfigError, match="'unit' is not one of"):
        build_actor_critic('q_4_3', feature_scaling='unit')


def test_modules_deepcopy_for_target_networks() -> None:
    actor, critic = build_actor_critic('h_4_3')
    obs = observations(2)
    assert torch.equal(copy.deepcopy(actor)(obs), actor(obs))
    assert torch.equal(copy.deepcopy(critic)(obs, actor(obs)), critic(obs, actor(obs)))


def test_bench_record_for_a_classical_model() -> None:
    from qrl_nav.bench.circuits import bench_model
    from qrl_nav.bench.cli import markdown

    record = bench_model('c_7_7', ('qrl_nav',), {'qrl_nav': 2}, compile=False)
    assert record['model'] == 'c_7_7'
    assert set(record['update_ms']) == {'qrl_nav'} and record['update_ms']['qrl_nav'] > 0
    assert record['ratio_vs_default_qubit'] is None
    assert '| c_7_7 | qrl_nav |' in markdown([record])


def test_bench_record_for_a_circuit_model_has_both_own_backends() -> None:
    from qrl_nav.bench.circuits import bench_model, build_backend
    from qrl_nav.bench.cli import markdown

    record = bench_model('q_4_3', ('qrl_nav', 'qrl_nav_torch'),
                         {'qrl_nav': 2, 'qrl_nav_torch': 1}, compile=False)
    assert set(record['update_ms']) == {'qrl_nav', 'qrl_nav_torch'}
    assert all(value > 0 for value in record['update_ms'].values())
    assert record['ratio_vs_default_qubit'] is None
    assert record['ratio_vs_default_qubit_by_backend'] == {'qrl_nav': None,
                                                           'qrl_nav_torch': None}
    assert '| q_4_3 | qrl_nav_torch |' in markdown([record])
    # torch.compile reaches the torch simulator only; the kernel is compiled C already
    actor, critic = build_backend('q_4_3', 'qrl_nav_torch', compile=True)
    assert actor.circuit.method == critic.circuit.method == 'blocks' and actor.circuit.compile
    actor, _ = build_backend('q_4_3', 'qrl_nav', compile=True)
    assert actor.circuit.method == 'kernel' and not actor.circuit.compile
    with pytest.raises(ValueError, match='backend must be one of'):
        build_backend('q_4_3', 'qrl', compile=False)


def test_compile_flag_reaches_circuits_and_is_ignored_for_mlps() -> None:
    actor, critic = build_actor_critic('q_4_3', compile=True)
    assert actor.circuit.compile and critic.circuit.compile
    classical_actor, _ = build_actor_critic('c_7_7', compile=True, generator=seeded())
    eager_actor, _ = build_actor_critic('c_7_7', generator=seeded())
    assert type(classical_actor) is type(eager_actor)  # not wrapped by torch.compile
    obs = observations(8)
    assert torch.equal(classical_actor(obs), eager_actor(obs))
    with pytest.raises(ConfigError, match='circuit options'):
        build_actor_critic('c_7_7', method='blocks')


def test_bench_json_holds_env_rates_and_each_update_beside_its_baseline(capsys) -> None:
    """`qrl-nav bench --json`: env steps/s of both drive models; our update and CleanRL's."""
    from qrl_nav.cli import main

    assert main(['bench', '--models', 'c_7_7', '--quick', '--json', '--stacked', '0',
                 '--no-pennylane']) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report['env_steps_per_s']) == {'physics', 'kinematic', 'physics_dt_0.02'}
    assert all(rate > 0 for rate in report['env_steps_per_s'].values())
    (record,) = report['models']
    assert record['model'] == 'c_7_7' and set(record['update_ms']) == {'qrl_nav', 'cleanrl'}
    assert record['ratio_vs_cleanrl'] == pytest.approx(
        record['update_ms']['cleanrl'] / record['update_ms']['qrl_nav'], rel=0.01)
