# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Classical actor and critic ``c_<hidden1>_<hidden2>``: two hidden ReLU layers (paper sec. 5).

The actor ends in tanh and CleanRL's ``action_bias + action_scale * y``; the critic is
linear at the output and, like every critic in this package, sees the action rescaled to
[-1, 1]. Weights use PyTorch's default ``nn.Linear`` initialisation (CleanRL's), drawn
from ``generator`` when one is given so that a seed fixes the network.

Both networks also run without autograd: ``forward_cached`` keeps what the backward pass
needs and ``backward_cached`` writes the weight gradients into each weight's ``grad`` (the
learner's flat gradient buffer), with exactly the operations autograd runs for
``nn.Linear``, ReLU, tanh and the action rescaling (``addmm``, ``mm`` of the transposed
gradient, ``sum`` over the batch, ``threshold_backward``, ``tanh_backward``), so the
gradients are autograd's to the bit (test/test_ddpg.py) at a fraction of its per-operation
cost. Stacked networks (:mod:`qrl_nav.models.stacked`) use :class:`StackedLinear` layers
with a leading network axis and run the same code.
"""

import math

import torch
from torch import nn

from qrl_nav.models.batched import linear, linear_backward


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


def register_action_bounds(module: nn.Module, size: int, action_low: float,
                           action_high: float, dtype: torch.dtype) -> None:
    """
    Give ``module`` CleanRL's ``action_scale`` and ``action_bias`` buffers.

    ``action_scale = (high - low) / 2`` and ``action_bias = (high + low) / 2`` map [-1, 1]
    onto the wheel bounds.

    :param module: the actor or critic
    :param size: the buffers' length (the action size)
    :param action_low: lower action bound (wheel units)
    :param action_high: upper action bound
    :param dtype: buffer dtype
    """
    module.register_buffer('action_scale', torch.full(
        (size,), (action_high - action_low) / 2.0, dtype=dtype))
    module.register_buffer('action_bias', torch.full(
        (size,), (action_high + action_low) / 2.0, dtype=dtype))


class MLPHead(nn.Module):
    """What the classical actor and critic share: input scaling, the MLP, the action bounds."""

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
        :param input_scaling: fixed scaling of the network's input (the actor's features,
            the critic's features and normalised action), or None
        :param model_name: architecture name, checked when loading checkpoints
        """
        super().__init__()
        self.model_name = model_name
        self.input_scaling = input_scaling or nn.Identity()
        self.net = mlp(self.layer_sizes(obs_dim, action_dim, hidden), dtype=dtype,
                       generator=generator)
        register_action_bounds(self, action_dim, action_low, action_high, dtype)

    @staticmethod
    def layer_sizes(obs_dim: int, action_dim: int, hidden: tuple[int, int]) -> tuple[int, ...]:
        """Return the MLP's layer sizes, input first."""
        raise NotImplementedError

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """All weights share one learning rate: no output scaling weights."""
        return {'output': [], 'body': list(self.parameters())}


class ClassicalActor(MLPHead):
    """Actor ``obs -> action_bias + action_scale * tanh(MLP(obs))`` (wheel units)."""

    bounded = True
    """tanh: every action lies within [bias - scale, bias + scale] (the learner's clip is
    an identity)."""

    @staticmethod
    def layer_sizes(obs_dim: int, action_dim: int, hidden: tuple[int, int]) -> tuple[int, ...]:
        """Return ``(obs_dim, *hidden, action_dim)``."""
        return (obs_dim, *hidden, action_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """
        Actions for a batch of observations.

        :param obs: (B, obs_dim)
        :return: (B, action_dim) in wheel units
        """
        return self.action_bias + self.action_scale * torch.tanh(
            self.net(self.input_scaling(obs)))

    def forward_cached(self, obs: torch.Tensor) -> tuple[torch.Tensor, tuple]:
        """
        :meth:`forward` without autograd (call under ``torch.no_grad``), keeping its inputs.

        :param obs: (B, obs_dim), or (N, B, obs_dim) for stacked networks
        :return: the actions and what :meth:`backward_cached` needs
        """
        z, inputs = mlp_forward(self.net, self.input_scaling(obs))
        squashed = torch.tanh(z)
        return self.action_bias + self.action_scale * squashed, (inputs, squashed)

    def backward_cached(self, cache: tuple, grad_action: torch.Tensor) -> None:
        """
        Write the weights' gradients of ``sum(grad_action * actions)`` into their ``grad``.

        :param cache: from :meth:`forward_cached`
        :param grad_action: gradient of the loss with respect to the actions
        """
        inputs, squashed = cache
        # autograd's MulBackward0 (grad * scale) and TanhBackward0
        grad_z = torch.ops.aten.tanh_backward(grad_action * self.action_scale, squashed)
        mlp_backward(self.net, inputs, grad_z, weights=True, input_grad=False)


class ClassicalCritic(MLPHead):
    """Critic ``(obs, action) -> MLP(obs, (action - bias) / scale)``, linear output."""

    @staticmethod
    def layer_sizes(obs_dim: int, action_dim: int, hidden: tuple[int, int]) -> tuple[int, ...]:
        """Return ``(obs_dim + action_dim, *hidden, 1)``."""
        return (obs_dim + action_dim, *hidden, 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """
        Q-values of a batch of (observation, action) pairs.

        :param obs: (B, obs_dim)
        :param action: (B, action_dim) in wheel units
        :return: (B, 1)
        """
        return self.net(self.input_scaling(critic_input(self, obs, action)))

    def forward_cached(self, obs: torch.Tensor,
                       action: torch.Tensor) -> tuple[torch.Tensor, tuple]:
        """
        :meth:`forward` without autograd (call under ``torch.no_grad``), keeping its inputs.

        :param obs: (B, obs_dim), or (N, B, obs_dim) for stacked networks
        :param action: (B, action_dim) or (N, B, action_dim), wheel units
        :return: the Q-values and what :meth:`backward_cached` needs
        """
        raw = critic_input(self, obs, action)
        q, inputs = mlp_forward(self.net, self.input_scaling(raw))
        return q, (inputs, raw)

    def backward_cached(self, cache: tuple, grad_q: torch.Tensor, *, weights: bool,
                        action_grad: bool) -> torch.Tensor | None:
        """
        Backpropagate ``sum(grad_q * q)``: weight gradients into ``grad``, and/or to the action.

        :param cache: from :meth:`forward_cached`
        :param grad_q: gradient of the loss with respect to the Q-values
        :param weights: write the weights' gradients
        :param action_grad: return the gradient with respect to the action
        :return: (..., B, action_dim) gradient of the action, or None
        """
        inputs, raw = cache
        grad_features = mlp_backward(self.net, inputs, grad_q, weights=weights,
                                     input_grad=action_grad)
        if not action_grad:
            return None
        return action_gradient(self, raw, grad_features)


def critic_input(critic: nn.Module, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """Return ``cat([obs, (action - bias) / scale])``, every critic's input before scaling."""
    normalised = (action - critic.action_bias) / critic.action_scale
    return torch.cat([obs, normalised], dim=-1)


def action_gradient(critic: nn.Module, raw: torch.Tensor,
                    grad_features: torch.Tensor) -> torch.Tensor:
    """
    Return a critic's gradient of the action from that of its scaled features.

    :param critic: has ``input_scaling``, ``action_scale`` and ``action_bias``
    :param raw: ``cat([obs, (action - bias) / scale])``, before the input scaling
    :param grad_features: gradient with respect to ``input_scaling(raw)``
    :return: (..., B, action_dim), autograd's to the bit
    """
    if not isinstance(critic.input_scaling, nn.Identity):
        with torch.enable_grad():  # a fixed map: autograd's own backward of it
            raw = raw.detach().requires_grad_()
            (grad_features,) = torch.autograd.grad(critic.input_scaling(raw), raw,
                                                   grad_features)
    obs_dim = raw.shape[-1] - critic.action_bias.numel()
    # CatBackward0 (narrow), SubBackward0 (identity), DivBackward0 (grad / scale)
    return grad_features[..., obs_dim:] / critic.action_scale


def mlp_forward(net: nn.Sequential, x: torch.Tensor) -> tuple[torch.Tensor, list]:
    """
    Run linear layers and ReLUs without autograd; keep every linear layer's input.

    :param net: from :func:`mlp`, or its stacked form
    :param x: (B, in) or (N, B, in)
    :return: the output and the inputs of the linear layers, in order
    """
    inputs = []
    for layer in net:
        if isinstance(layer, nn.ReLU):
            x = x.relu_()  # in place: the linear layer's output is not kept
        else:
            inputs.append(x)
            x = linear(x, layer.weight, layer.bias)
    return x, inputs


def mlp_backward(net: nn.Sequential, inputs: list, grad: torch.Tensor, *, weights: bool,
                 input_grad: bool) -> torch.Tensor | None:
    """
    Backpropagate through :func:`mlp_forward` (ReLU between every two linear layers).

    :param net: the network
    :param inputs: from :func:`mlp_forward`
    :param grad: gradient with respect to the output
    :param weights: write the weight and bias gradients into their ``grad``
    :param input_grad: return the gradient with respect to the network's input
    :return: that gradient, or None
    """
    layers = [layer for layer in net if not isinstance(layer, nn.ReLU)]
    for index in reversed(range(len(layers))):
        layer = layers[index]
        grad = linear_backward(inputs[index], layer.weight, layer.bias, grad,
                               weights=weights, input_grad=index > 0 or input_grad)
        if index > 0:
            # ReluBackward0: the ReLU's output is the next layer's input
            grad = torch.ops.aten.threshold_backward(grad, inputs[index], 0)
    return grad
