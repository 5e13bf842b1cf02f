# SPDX-License-Identifier: Apache-2.0
"""
Classical actor and critic ``c_<hidden1>_<hidden2>``: two hidden ReLU layers (paper sec. 5).

The actor ends in tanh and CleanRL's ``action_bias + action_scale * y``; the critic is
linear at the output and, like every critic in this package, sees the action rescaled to
[-1, 1]. Weights use PyTorch's default ``nn.Linear`` initialisation (CleanRL's), drawn
from ``generator`` when one is given so that a seed fixes the network.
"""

import math

import torch
from torch import nn


def init_linear(layer: nn.Linear, generator: torch.Generator | None = None) -> nn.Linear:
    """
    Re-draw a linear layer's weights as ``nn.Linear.reset_parameters`` does, from a generator.

    :param layer: the layer to initialise in place
    :param generator: random source (None: torch's global one)
    :return: the same layer
    """
    with torch.no_grad():
        nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
        if layer.bias is not None:
            bound = 1.0 / math.sqrt(layer.in_features) if layer.in_features > 0 else 0.0
            nn.init.uniform_(layer.bias, -bound, bound, generator=generator)
    return layer


def mlp(sizes: tuple[int, ...], *, dtype: torch.dtype,
        generator: torch.Generator | None) -> nn.Sequential:
    """
    Linear layers with ReLU between them (none after the last).

    :param sizes: (input, hidden..., output)
    :param dtype: parameter dtype
    :param generator: random source of the initialisation
    :return: the network
    """
    layers: list[nn.Module] = []
    for index, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(init_linear(nn.Linear(fan_in, fan_out, dtype=dtype), generator))
        if index < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class ClassicalActor(nn.Module):
    """Actor ``obs -> action_bias + action_scale * tanh(MLP(obs))`` (wheel units)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: tuple[int, int], *,
                 action_low: float, action_high: float, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None,
                 input_scaling: nn.Module | None = None, model_name: str = '') -> None:
        """
        Build the network.

        :param obs_dim: observation size
        :param action_dim: action size
        :param hidden: the two hidden layer widths
        :param action_low: lower action bound (wheel units)
        :param action_high: upper action bound
        :param dtype: parameter dtype
        :param generator: random source of the initialisation
        :param input_scaling: fixed feature scaling before the network, or None
        :param model_name: architecture name, checked when loading checkpoints
        """
        super().__init__()
        self.model_name = model_name
        self.input_scaling = input_scaling or nn.Identity()
        self.net = mlp((obs_dim, *hidden, action_dim), dtype=dtype, generator=generator)
        self.register_buffer('action_scale', torch.full(
            (action_dim,), (action_high - action_low) / 2.0, dtype=dtype))
        self.register_buffer('action_bias', torch.full(
            (action_dim,), (action_high + action_low) / 2.0, dtype=dtype))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """
        Actions for a batch of observations.

        :param obs: (B, obs_dim)
        :return: (B, action_dim) in wheel units
        """
        return self.action_bias + self.action_scale * torch.tanh(
            self.net(self.input_scaling(obs)))

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """All weights share one learning rate: no output scaling weights."""
        return {'output': [], 'body': list(self.parameters())}


class ClassicalCritic(nn.Module):
    """Critic ``(obs, action) -> MLP(obs, (action - bias) / scale)``, linear output."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: tuple[int, int], *,
                 action_low: float, action_high: float, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None,
                 input_scaling: nn.Module | None = None, model_name: str = '') -> None:
        """
        Build the network.

        :param obs_dim: observation size
        :param action_dim: action size
        :param hidden: the two hidden layer widths
        :param action_low: lower action bound (wheel units)
        :param action_high: upper action bound
        :param dtype: parameter dtype
        :param generator: random source of the initialisation
        :param input_scaling: fixed scaling of (obs, normalised action), or None
        :param model_name: architecture name, checked when loading checkpoints
        """
        super().__init__()
        self.model_name = model_name
        self.input_scaling = input_scaling or nn.Identity()
        self.net = mlp((obs_dim + action_dim, *hidden, 1), dtype=dtype, generator=generator)
        self.register_buffer('action_scale', torch.full(
            (action_dim,), (action_high - action_low) / 2.0, dtype=dtype))
        self.register_buffer('action_bias', torch.full(
            (action_dim,), (action_high + action_low) / 2.0, dtype=dtype))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """
        Q-values of a batch of (observation, action) pairs.

        :param obs: (B, obs_dim)
        :param action: (B, action_dim) in wheel units
        :return: (B, 1)
        """
        normalised = (action - self.action_bias) / self.action_scale
        return self.net(self.input_scaling(torch.cat([obs, normalised], dim=1)))

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """All weights share one learning rate: no output scaling weights."""
        return {'output': [], 'body': list(self.parameters())}
