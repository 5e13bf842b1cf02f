# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The DDPG update as CleanRL's ``ddpg_continuous_action.py`` writes it: the plain-torch baseline.

This module is independent of :mod:`qrl_nav.learner.ddpg` on purpose: it is what our update is
measured against (``qrl-nav bench``, ``update_ms``) and checked against (test/test_ddpg.py).
Its lines are CleanRL's: ``F.mse_loss``, ``-qf1(obs, actor(obs)).mean()``, two
``torch.optim.Adam`` with ``zero_grad()``, the actor and targets every
``policy_frequency``-th update, and the Polyak loop
``target_param.data.copy_(tau * param.data + (1 - tau) * target_param.data)``.

Two differences from CleanRL, both this project's network definitions, not its update: the
hidden widths are parameters (CleanRL: 256, 256), and the critic sees the action rescaled
to [-1, 1], ``(a - bias) / scale``, as every critic of :mod:`qrl_nav.models` does; so a
``c_<h1>_<h2>`` model's weights load into these networks and compute the same function.
"""

import copy

import torch
from torch import nn
import torch.nn.functional as F  # noqa: N812 (CleanRL's spelling)


class QNetwork(nn.Module):
    """CleanRL's critic: ``fc1, relu, fc2, relu, fc3`` on (obs, normalised action)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: tuple[int, int], *,
                 action_low: float, action_high: float) -> None:
        """
        Build the layers with torch's default initialisation.

        :param obs_dim: observation size
        :param action_dim: action size
        :param hidden: the two hidden widths
        :param action_low: lower action bound
        :param action_high: upper action bound
        """
        super().__init__()
        self.fc1 = nn.Linear(obs_dim + action_dim, hidden[0])
        self.fc2 = nn.Linear(hidden[0], hidden[1])
        self.fc3 = nn.Linear(hidden[1], 1)
        self.register_buffer('action_scale', torch.full((action_dim,),
                                                        (action_high - action_low) / 2.0))
        self.register_buffer('action_bias', torch.full((action_dim,),
                                                       (action_high + action_low) / 2.0))

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Return Q(x, a), (B, 1)."""
        x = torch.cat([x, (a - self.action_bias) / self.action_scale], 1)
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        return self.fc3(x)


class Actor(nn.Module):
    """CleanRL's actor: ``fc1, relu, fc2, relu, fc_mu, tanh``, then scale and bias."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: tuple[int, int], *,
                 action_low: float, action_high: float) -> None:
        """
        Build the layers with torch's default initialisation.

        :param obs_dim: observation size
        :param action_dim: action size
        :param hidden: the two hidden widths
        :param action_low: lower action bound
        :param action_high: upper action bound
        """
        super().__init__()
        self.fc1 = nn.Linear(obs_dim, hidden[0])
        self.fc2 = nn.Linear(hidden[0], hidden[1])
        self.fc_mu = nn.Linear(hidden[1], action_dim)
        self.register_buffer('action_scale', torch.full((action_dim,),
                                                        (action_high - action_low) / 2.0))
        self.register_buffer('action_bias', torch.full((action_dim,),
                                                       (action_high + action_low) / 2.0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Return the action, (B, action_dim) within the bounds."""
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        x = torch.tanh(self.fc_mu(x))
        return x * self.action_scale + self.action_bias


def load_classical(network: nn.Module, module: nn.Module) -> None:
    """
    Copy the weights of a ``c_*`` actor or critic of :mod:`qrl_nav.models.classical`.

    :param network: an :class:`Actor` or :class:`QNetwork`
    :param module: a ClassicalActor or ClassicalCritic of the same sizes
    """
    layers = [child for child in network.children() if isinstance(child, nn.Linear)]
    theirs = [child for child in module.net if isinstance(child, nn.Linear)]
    if len(layers) != len(theirs):
        raise ValueError(f'{len(theirs)} linear layers to copy into {len(layers)}')
    with torch.no_grad():
        for mine, other in zip(layers, theirs, strict=True):
            mine.weight.copy_(other.weight)
            mine.bias.copy_(other.bias)


class CleanRLDDPG:
    """CleanRL's four networks, two Adams and its update, in its own words."""

    def __init__(self, actor: Actor, qf1: QNetwork, *, learning_rate: float = 1e-3,
                 gamma: float = 0.99, tau: float = 0.005, policy_frequency: int = 2) -> None:
        """
        Take the networks; the targets start as copies.

        :param actor: the actor
        :param qf1: the critic
        :param learning_rate: Adam's step size, both networks
        :param gamma: discount factor
        :param tau: target smoothing coefficient
        :param policy_frequency: actor and target updates every n-th critic update
        """
        self.actor, self.qf1 = actor, qf1
        self.target_actor, self.qf1_target = copy.deepcopy(actor), copy.deepcopy(qf1)
        self.q_optimizer = torch.optim.Adam(list(qf1.parameters()), lr=learning_rate)
        self.actor_optimizer = torch.optim.Adam(list(actor.parameters()), lr=learning_rate)
        self.gamma, self.tau, self.policy_frequency = gamma, tau, policy_frequency
        self.global_step = 0

    def update(self, data: dict[str, torch.Tensor]) -> dict[str, float]:
        """
        One update on a batch (obs, actions, rewards, next_obs, dones), CleanRL's lines.

        :return: the critic's loss and, on policy updates, the actor's
        """
        self.global_step += 1
        with torch.no_grad():
            next_state_actions = self.target_actor(data['next_obs'])
            qf1_next_target = self.qf1_target(data['next_obs'], next_state_actions)
            next_q_value = (data['rewards'].flatten() + (1 - data['dones'].flatten())
                            * self.gamma * (qf1_next_target).view(-1))

        qf1_a_values = self.qf1(data['obs'], data['actions']).view(-1)
        qf1_loss = F.mse_loss(qf1_a_values, next_q_value)

        # optimize the model
        self.q_optimizer.zero_grad()
        qf1_loss.backward()
        self.q_optimizer.step()
        metrics = {'losses/qf1_loss': qf1_loss.item()}

        if self.global_step % self.policy_frequency == 0:
            actor_loss = -self.qf1(data['obs'], self.actor(data['obs'])).mean()
            self.actor_optimizer.zero_grad()
            actor_loss.backward()
            self.actor_optimizer.step()

            # update the target network
            for param, target_param in zip(self.actor.parameters(),
                                           self.target_actor.parameters()):
                target_param.data.copy_(self.tau * param.data
                                        + (1 - self.tau) * target_param.data)
            for param, target_param in zip(self.qf1.parameters(), self.qf1_target.parameters()):
                target_param.data.copy_(self.tau * param.data
                                        + (1 - self.tau) * target_param.data)
            metrics['losses/actor_loss'] = actor_loss.item()
        return metrics
