# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""ddpg.actor_loss_clip: gradients against hand-computed values; the out-of-bounds metric."""

import pytest
import torch
from torch import nn

from qrl_nav.cli import main
from qrl_nav.errors import ConfigError
from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import (
    ACTOR_LOSS_CLIPS,
    DDPG,
    DDPGConfig,
    actor_loss_action,
    out_of_bounds,
)

# Bounds [0, 10]; the critic Q(a) = -(a' - t)^2 of the action a' it is shown, so the
# actor loss L = (a' - t)^2 has dL/da' = 2 (a' - t). Worked by hand for a raw action a:
#   t = 8,  a = -2: a' = 0,  dL/da' = -16; invert x (10 - -2) / 10 = 1.2; none: a' = -2
#   t = 8,  a = 0:  a' = 0,  dL/da' = -16 (at the bound clamp passes the gradient)
#   t = 8,  a = 5:  a' = 5,  dL/da' = -6;  invert x (10 - 5) / 10 = 0.5
#   t = 8,  a = 10: a' = 10, dL/da' = 4;   invert x (10 - 0) / 10 = 1
#   t = 8,  a = 13: a' = 10, dL/da' = 4;   invert x (13 - 0) / 10 = 1.3; none: a' = 13
#   t = 12, a = 10: a' = 10, dL/da' = -4;  invert x (10 - 10) / 10 = 0
#   t = 12, a = 13: a' = 10, dL/da' = -4;  invert x (10 - 13) / 10 = -0.3; none: a' = 13
CASES = [  # (t, a, {mode: dL/da})
    (8.0, -2.0, {'clip': 0.0, 'straight_through': -16.0, 'invert': -19.2, 'none': -20.0}),
    (8.0, 0.0, {'clip': -16.0, 'straight_through': -16.0, 'invert': -16.0, 'none': -16.0}),
    (8.0, 5.0, {'clip': -6.0, 'straight_through': -6.0, 'invert': -3.0, 'none': -6.0}),
    (8.0, 10.0, {'clip': 4.0, 'straight_through': 4.0, 'invert': 4.0, 'none': 4.0}),
    (8.0, 13.0, {'clip': 0.0, 'straight_through': 4.0, 'invert': 5.2, 'none': 10.0}),
    (12.0, 10.0, {'clip': -4.0, 'straight_through': -4.0, 'invert': 0.0, 'none': -4.0}),
    (12.0, 13.0, {'clip': 0.0, 'straight_through': -4.0, 'invert': 1.2, 'none': 2.0}),
]
LOW, HIGH = torch.tensor([0.0, 0.0]), torch.tensor([10.0, 10.0])


@pytest.mark.parametrize('mode', ACTOR_LOSS_CLIPS)
@pytest.mark.parametrize(('target', 'raw', 'expected'), CASES)
def test_actor_loss_action_gradient_is_the_hand_computed_one(mode, target, raw, expected):
    action = torch.tensor([[raw, 5.0]], requires_grad=True)
    seen = actor_loss_action(action, LOW, HIGH, mode)
    loss = ((seen[:, 0] - target) ** 2).sum()
    loss.backward()
    assert action.grad[0, 0].item() == pytest.approx(expected[mode])
    shown = raw if mode == 'none' else min(max(raw, 0.0), 10.0)
    assert seen[0, 0].item() == shown


def test_invert_scales_by_the_room_left_within_any_bounds():
    """Bounds [-2, 6], a = 4, a small gradient asking for a smaller action.

    L = (a' - 3.75)^2: dL/da' = 0.5 > 0, so the room is (a - low) / (high - low) = 6 / 8 and
    dL/da = 0.375 (with high - a it would be 0.125).
    """
    action = torch.tensor([[4.0, 0.0]], requires_grad=True)
    low, high = torch.tensor([-2.0, -2.0]), torch.tensor([6.0, 6.0])
    seen = actor_loss_action(action, low, high, 'invert')
    ((seen[:, 0] - 3.75) ** 2).sum().backward()
    assert action.grad[0, 0].item() == 0.375
    with pytest.raises(ConfigError, match=r"^actor_loss_clip: 'bogus' is not one of \['clip', "
                                          r"'straight_through', 'invert', 'none'\]$"):
        actor_loss_action(action, low, high, 'bogus')


class ConstantActor(nn.Module):
    """Actor whose action is its weight vector, for every observation."""

    def __init__(self, action: list[float]) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.tensor(action))
        self.register_buffer('action_bias', torch.full((2,), 5.0))
        self.register_buffer('action_scale', torch.full((2,), 5.0))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.weight.expand(*obs.shape[:-1], 2)

    def parameter_groups(self) -> dict:
        return {'body': [self.weight]}


class QuadraticCritic(nn.Module):
    """Q(s, a) = -sum_j (a_j - t_j)^2; its one weight does not change Q."""

    def __init__(self, target: list[float]) -> None:
        super().__init__()
        self.register_buffer('target', torch.tensor(target))
        self.unused = nn.Parameter(torch.zeros(()))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return -((action - self.target) ** 2).sum(-1, keepdim=True) + 0.0 * self.unused

    def parameter_groups(self) -> dict:
        return {'body': [self.unused]}


def one_state_batch() -> dict[str, torch.Tensor]:
    return {'obs': torch.zeros(1, 6), 'actions': torch.full((1, 2), 5.0),
            'rewards': torch.zeros(1), 'next_obs': torch.zeros(1, 6), 'dones': torch.ones(1)}


@pytest.mark.parametrize('mode', ACTOR_LOSS_CLIPS)
def test_update_gives_the_actor_the_hand_computed_gradient(mode):
    """Through DDPG.update: components outside (13, t 12) and inside (5, t 8) the bounds."""
    ddpg = DDPG(ConstantActor([13.0, 5.0]), QuadraticCritic([12.0, 8.0]),
                DDPGConfig(policy_frequency=1, actor_loss_clip=mode))
    metrics = ddpg.update(one_state_batch())
    expected = [CASES[6][2][mode], CASES[2][2][mode]]
    torch.testing.assert_close(ddpg.actor.weight.grad, torch.tensor(expected))
    assert metrics['charts/actor_out_of_bounds'] == 0.5
    assert metrics['charts/actor_overshoot'] == pytest.approx(1.5)  # (3 + 0) / 2


def test_out_of_bounds_matches_a_direct_count():
    generator = torch.Generator().manual_seed(0)
    actions = torch.randn(3, 64, 2, generator=generator) * 8 + 5  # stacked: 3 networks
    metrics = out_of_bounds(actions, torch.tensor(0.0), torch.tensor(10.0))
    for network in range(3):
        values = actions[network].flatten().tolist()
        outside = [v for v in values if v < 0.0 or v > 10.0]
        overshoot = sum(-v if v < 0.0 else v - 10.0 for v in outside) / len(values)
        assert 0 < len(outside) < len(values)
        assert metrics['charts/actor_out_of_bounds'][network] == pytest.approx(
            len(outside) / len(values))
        assert metrics['charts/actor_overshoot'][network] == pytest.approx(overshoot)
    single = out_of_bounds(actions[0], torch.tensor(0.0), torch.tensor(10.0))
    assert single['charts/actor_out_of_bounds'] == metrics['charts/actor_out_of_bounds'][0]


def test_actor_loss_clip_follows_clip_actions_unless_set():
    assert DDPGConfig().actor_loss_clip == 'clip'
    assert DDPGConfig(clip_actions=False).actor_loss_clip == 'none'
    assert DDPGConfig(clip_actions=False, actor_loss_clip='invert').actor_loss_clip == 'invert'
    # a config.yaml from before the key keeps its meaning, and writes the resolved value
    old = TrainConfig.from_dict({'ddpg': {'clip_actions': False}})
    assert old.ddpg.actor_loss_clip == 'none'
    assert old.to_dict()['ddpg']['actor_loss_clip'] == 'none'
    with pytest.raises(ConfigError, match=r"'sigmoid' is not one of \['clip', "):
        DDPGConfig(actor_loss_clip='sigmoid')


TINY = ['--model', 'c_7_7', '--maze', '3x3', '--seed', '3', '--learning-starts', '100',
        '--checkpoint-every', '200', '--quiet', '--no-eval']


def test_train_logs_the_metric_and_resume_refuses_another_actor_loss_clip(tmp_path, capsys):
    out = tmp_path / 'run'
    assert main(['train', *TINY, '--steps', '300', '--actor-loss-clip', 'straight_through',
                 '--out', str(out)]) == 0
    assert TrainConfig.from_yaml(out / 'config.yaml').ddpg.actor_loss_clip == 'straight_through'
    header, *rows = (out / 'episodes.csv').read_text().splitlines()
    assert header.endswith(',wall_s,actor_out_of_bounds')
    logged = [row.rsplit(',', 1)[1] for row in rows]
    assert '0' in logged and set(logged) <= {'', '0'}  # tanh actors never leave the bounds
    capsys.readouterr()
    assert main(['train', '--resume', str(out), '--steps', '400',
                 '--actor-loss-clip', 'clip', '--quiet']) == 2
    assert "run has ddpg.actor_loss_clip='straight_through'" in capsys.readouterr().err
    # a log from before the column goes on with its own columns
    old = [line.rsplit(',', 1)[0] for line in (out / 'episodes.csv').read_text().splitlines()]
    (out / 'episodes.csv').write_text('\n'.join(old) + '\n')
    assert main(['train', '--resume', str(out), '--steps', '400', '--quiet', '--no-eval']) == 0
    header, *rows = (out / 'episodes.csv').read_text().splitlines()
    assert header.endswith(',wall_s') and len(rows) > len(old) - 1
    assert all(row.count(',') == header.count(',') for row in rows)
