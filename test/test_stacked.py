# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Stacked networks: several seeds in one process, each the same as its single run."""

import copy
import csv
import json

import pytest
import torch

from qrl_nav.cli import main
from qrl_nav.learner.checkpoint import load_policy
from qrl_nav.learner.ddpg import DDPG, DDPGConfig
from qrl_nav.learner.trainer import Trainer
from qrl_nav.models.stacked import network_state, stack_actors, stack_critics
from qrl_nav.models.zoo import build_actor_critic

TINY = ['--model', 'q_4_3', '--maze', '3x3', '--learning-starts', '100',
        '--checkpoint-every', '200', '--quiet']


def random_batch(generator: torch.Generator, batch: int = 64) -> dict[str, torch.Tensor]:
    return {'obs': torch.rand(batch, 6, generator=generator) * 2,
            'actions': torch.rand(batch, 2, generator=generator) * 10,
            'rewards': torch.rand(batch, generator=generator),
            'next_obs': torch.rand(batch, 6, generator=generator) * 2,
            'dones': (torch.rand(batch, generator=generator) < 0.1).float()}


OLD_CIRCUIT = {'circuit_layer0': 'rotations', 'circuit_encoding': 'xyz'}
OTHER_CIRCUIT = {'circuit_layer0': 'entangled', 'circuit_encoding': 'x'}


@pytest.mark.parametrize('model,output,options', [
    ('q_8_5', 'linear', {}), ('q_4_3', 'tanh', {}), ('q_4_3', 'linear', OLD_CIRCUIT),
    ('q_8_5', 'tanh', OLD_CIRCUIT), ('q_4_3', 'linear', OTHER_CIRCUIT),
    ('c_7_7', 'linear', {}), ('c_16_16', 'linear', {}), ('c_256_256', 'linear', {}),
    ('h_4_3', 'linear', {}), ('h_4_3', 'tanh', {})])
def test_stacked_update_is_each_network_own_update(model: str, output: str,
                                                   options: dict) -> None:
    """Three networks updated as a stack end where three separate learners end, bit for bit."""
    config = DDPGConfig(policy_frequency=1)
    singles = [DDPG(*build_actor_critic(model, circuit_actor_output=output, **options,
                                        generator=torch.Generator().manual_seed(seed)), config)
               for seed in (1, 2, 3)]
    stacked = DDPG(stack_actors([copy.deepcopy(s.actor) for s in singles]),
                   stack_critics([copy.deepcopy(s.qf1) for s in singles]), config)
    generator = torch.Generator().manual_seed(0)
    for _ in range(12):
        batches = [random_batch(generator) for _ in singles]
        single_metrics = [s.update(b) for s, b in zip(singles, batches, strict=True)]
        metrics = stacked.update({k: torch.stack([b[k] for b in batches]) for k in batches[0]})
    for index, single in enumerate(singles):
        for name in ('actor', 'qf1', 'actor_target', 'qf1_target'):
            want = getattr(single, name).state_dict()
            got = network_state(getattr(stacked, name), index, getattr(single, name))
            for key, value in want.items():
                assert torch.equal(got[key], value), (index, name, key)
        assert metrics['losses/qf1_loss'][index] == pytest.approx(
            single_metrics[index]['losses/qf1_loss'], rel=1e-6)
        assert metrics['losses/qf1_loss'][index] == single_metrics[index]['losses/qf1_loss']
    # action selection at batch 1, where bmm rounds unlike mm for small layers
    obs = torch.rand(3, 1, 6, generator=generator)
    actions = stacked.act(obs, explore=False)
    for index, single in enumerate(singles):
        assert torch.equal(actions[index], single.act(obs[index], explore=False)), index


def test_only_one_family_and_model_stack() -> None:
    mixed_family = [build_actor_critic('c_7_7')[0], build_actor_critic('q_4_3')[0]]
    with pytest.raises(ValueError, match='one family'):
        stack_actors(mixed_family)
    mixed = [build_actor_critic('q_4_3')[0], build_actor_critic('q_4_5')[0]]
    with pytest.raises(ValueError, match='one model'):
        stack_actors(mixed)
    for option, values in (('circuit_layer0', ('entangled', 'rotations')),
                           ('circuit_encoding', ('xyz', 'y'))):
        mixed = [build_actor_critic('q_4_3', **{option: value})[0] for value in values]
        with pytest.raises(ValueError, match='circuits to stack differ'):
            stack_actors(mixed)
    sizes = [build_actor_critic('c_7_7')[1], build_actor_critic('c_16_16')[1]]
    with pytest.raises(ValueError, match='one model'):
        stack_critics(sizes)


@pytest.mark.parametrize('batch,fan_in,fan_out', [(64, 256, 1), (64, 7, 7), (1, 6, 16),
                                                   (64, 256, 256), (1, 256, 2)])
def test_stacked_linear_rounds_like_nn_linear(batch: int, fan_in: int, fan_out: int) -> None:
    """Whichever way the probe picks, a stacked layer's products are nn.Linear's autograd's."""
    from qrl_nav.models.batched import linear, linear_grads

    generator = torch.Generator().manual_seed(3)
    x = torch.randn(3, batch, fan_in, generator=generator)
    weight = torch.randn(3, fan_out, fan_in, generator=generator)
    bias = torch.randn(3, fan_out, generator=generator)
    grad = torch.randn(3, batch, fan_out, generator=generator)
    out = linear(x, weight, bias)
    grad_x, grad_weight, grad_bias = linear_grads(x, weight, grad, weights=True,
                                                  input_grad=True)
    for index in range(3):
        leaves = [t[index].clone().requires_grad_() for t in (x, weight, bias)]
        want = torch.nn.functional.linear(*leaves)
        want.backward(grad[index])
        assert torch.equal(out[index], want)
        for got, leaf in zip((grad_x, grad_weight, grad_bias), leaves, strict=True):
            assert torch.equal(got[index], leaf.grad), (index, tuple(leaf.shape))


def read_rows(path) -> list[dict]:
    with open(path, newline='') as handle:
        return [{k: v for k, v in row.items() if k != 'wall_s'} for row in csv.DictReader(handle)]


@pytest.mark.parametrize('model', ['q_4_3', 'c_7_7'])
def test_seeds_in_one_process_write_the_runs_of_single_seeds(tmp_path, capsys,
                                                             model: str) -> None:
    """`train --seeds 1 2` writes two ordinary runs, equal to `--seed 1` and `--seed 2`."""
    prefix = tmp_path / 'stacked'
    tiny = [*TINY[:1], model, *TINY[2:]]
    assert main(['train', *tiny, '--seeds', '1', '2', '--steps', '500',
                 '--out', str(prefix)]) == 0
    for seed in (1, 2):
        single = tmp_path / f'single_s{seed}'
        assert main(['train', *tiny, '--seed', str(seed), '--steps', '500', '--no-eval',
                     '--out', str(single)]) == 0
        stacked = tmp_path / f'stacked_s{seed}'
        assert read_rows(stacked / 'episodes.csv') == read_rows(single / 'episodes.csv')
        stacked_actor, metadata = load_policy(str(stacked))
        single_actor, _ = load_policy(str(single))
        assert metadata['seed'] == seed
        for key, value in single_actor.state_dict().items():
            assert torch.equal(stacked_actor.state_dict()[key], value), key
        summary = json.loads((stacked / 'summary.json').read_text())
        assert summary['stacked_seeds'] == [1, 2] and summary['steps'] == 500
        # each seed's share of the process's CPU time is half of it
        assert summary['cpu_share_s'] == pytest.approx(summary['cpu_s'] / 2, abs=0.1)
        assert json.loads((stacked / 'eval.json').read_text())['episodes'] == 10
    # each seed's checkpoint is an ordinary one: it resumes alone, and its CPU time alone
    # counts in full on top of its share of the stack's
    before = json.loads((tmp_path / 'stacked_s2' / 'summary.json').read_text())
    assert main(['train', '--resume', str(tmp_path / 'stacked_s2'), '--steps', '600',
                 '--quiet', '--no-eval']) == 0
    after = json.loads((tmp_path / 'stacked_s2' / 'summary.json').read_text())
    assert after['steps'] == 600
    assert after['cpu_s'] > before['cpu_s']
    assert after['cpu_share_s'] - before['cpu_share_s'] == pytest.approx(
        after['cpu_s'] - before['cpu_s'], abs=0.2)


def test_seeds_errors_name_the_problem(tmp_path, capsys) -> None:
    assert main(['train', *TINY, '--seeds', '1', '1', '--steps', '200',
                 '--out', str(tmp_path / 'x')]) == 2
    assert 'distinct seeds' in capsys.readouterr().err
    assert main(['train', *TINY, '--seeds', '1', '2', '--seed', '3',
                 '--out', str(tmp_path / 'z')]) == 2
    assert 'exclude each other' in capsys.readouterr().err


def test_stacked_trainer_needs_one_model(tmp_path) -> None:
    from qrl_nav.errors import ConfigError
    from qrl_nav.learner.config import TrainConfig
    from qrl_nav.learner.stacked import StackedTrainer, seed_dirs

    config = TrainConfig(model='q_4_3', maze='3x3', steps=10)
    with pytest.raises(ConfigError, match='distinct'):
        StackedTrainer(config, [4, 4], seed_dirs(tmp_path / 'r', [4, 4]))
    trainer = StackedTrainer(config, [4, 5], seed_dirs(tmp_path / 'r', [4, 5]))
    assert [t.out_dir.name for t in trainer.trainers] == ['r_s4', 'r_s5']
    assert isinstance(trainer.trainers[0], Trainer)
