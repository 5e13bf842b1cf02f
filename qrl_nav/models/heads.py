# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Circuit actor and critic: the DDPG interfaces around a circuit's ``<Z>``.

The circuit is a :class:`~qrl_nav.models.circuit.ReuploadingCircuit` (or a
:class:`~qrl_nav.models.stacked.StackedCircuit`); the heads add the paper's trainable output
weights, the action scaling and an optional classical pre-layer (hybrids).
"""

import torch
from torch import nn

from qrl_nav.models import kernel
from qrl_nav.models.batched import linear, linear_backward
from qrl_nav.models.classical import action_gradient, critic_input, register_action_bounds

ACTOR_OUTPUTS = ('linear', 'tanh')
"""How a circuit actor maps ``y = w * <Z>`` to [-1, 1] before CleanRL's scale and bias."""


class CircuitHead(nn.Module):
    """What the circuit actor and critic share: scaling, pre-layer, circuit, output weights."""

    def __init__(self, circuit: nn.Module, bounds_size: int, *, action_low: float,
                 action_high: float, pre_layer: nn.Module | None,
                 input_scaling: nn.Module | None, output_init: float, model_name: str) -> None:
        """
        Hold the circuit and its trainable output weights, one per measured qubit.

        :param circuit: a ReuploadingCircuit or StackedCircuit
        :param bounds_size: length of the action bounds buffers (the action size)
        :param action_low: lower action bound (wheel units)
        :param action_high: upper action bound
        :param pre_layer: trainable classical layer before the circuit (hybrid), or None
        :param input_scaling: fixed scaling before everything, or None
        :param output_init: initial value of the output weights
        :param model_name: architecture name, checked when loading checkpoints
        """
        super().__init__()
        self.model_name = model_name
        self.input_scaling = input_scaling or nn.Identity()
        self.pre_layer = pre_layer or nn.Identity()
        self.circuit = circuit
        dtype = circuit.lambdas.dtype
        self.output_weights = nn.Parameter(
            torch.full((len(circuit.measured),), float(output_init), dtype=dtype))
        register_action_bounds(self, bounds_size, action_low, action_high, dtype)

    def runs_cached(self) -> bool:
        """Return whether ``forward_cached`` can run: the circuit is on the C kernel here."""
        on_kernel = getattr(self.circuit, 'on_kernel', None)  # other circuits: autograd
        return (on_kernel is not None and on_kernel()
                and kernel.available(self.circuit.lambdas.dtype))

    def _expectations_cached(self, x: torch.Tensor) -> tuple[torch.Tensor, tuple]:
        """
        ``<Z>`` of the scaled, pre-processed input without autograd, keeping the states.

        :param x: the head's input (the actor's obs, the critic's obs and normalised action)
        :return: <Z>, (..., B, m), and what :meth:`_expectations_backward` needs
        """
        modules = self._modules  # nn.Module's table: an attribute costs a lookup through it
        scaling, pre_layer = modules['input_scaling'], modules['pre_layer']
        features = x if isinstance(scaling, nn.Identity) else scaling(x)
        pre_input = None
        if not isinstance(pre_layer, nn.Identity):
            pre_input = features
            features = linear(features, pre_layer.weight, pre_layer.bias)
        z, states = kernel.forward_states(self.circuit, features.contiguous())
        return z, (pre_input, z, states)

    def _expectations_backward(self, cache: tuple, grad_y: torch.Tensor, *, weights: bool,
                               input_grad: bool) -> torch.Tensor | None:
        """
        Backpropagate ``sum(grad_y * y)`` for ``y = <Z> * output_weights``, as autograd does.

        :param cache: from :meth:`_expectations_cached`
        :param grad_y: gradient with respect to y
        :param weights: write every weight's gradient into its ``grad``
        :param input_grad: return the gradient with respect to the scaled input
        :return: that gradient, or None
        """
        pre_input, z, states = cache
        output_weights = self.output_weights
        # MulBackward0: grad * other for <Z>, sum_to(grad * self) for the broadcast weights
        grad_z = grad_y * output_weights
        if weights:
            _grad(output_weights).copy_((grad_y * z).sum_to_size(output_weights.shape))
        circuit = self.circuit
        grads = ([_grad(p).zero_() for p in (circuit.lambdas, circuit.weights,
                                             circuit.initial_weights)] if weights else None)
        trained_input = weights and pre_input is not None
        grad_features = kernel.backward_states(circuit, states, grad_z,
                                               input_grad=input_grad or trained_input,
                                               grads=grads)
        if pre_input is None:
            return grad_features
        layer = self.pre_layer
        return linear_backward(pre_input, layer.weight, layer.bias, grad_features,
                               weights=weights, input_grad=input_grad)


def _grad(param: nn.Parameter) -> torch.Tensor:
    """Return the parameter's ``grad`` (the learner's flat buffer view), made if missing."""
    if param.grad is None:
        param.grad = torch.zeros_like(param)
    return param.grad


class QuantumActor(CircuitHead):
    """
    Actor ``obs -> action_bias + action_scale * y``, ``y = w * <Z_0, Z_1>`` (wheel units).

    With ``output='tanh'`` y is ``tanh(w * <Z>)``: CleanRL's bounded actor, the same weights.

    :ivar output_weights: (action_dim,) trainable scaling of the expectation values
    """

    def __init__(self, circuit: nn.Module, *, action_low: float, action_high: float,
                 pre_layer: nn.Module | None = None, input_scaling: nn.Module | None = None,
                 output_init: float = 1.0, output: str = 'linear',
                 model_name: str = '') -> None:
        """
        Wrap a circuit as an actor.

        :param circuit: measures one qubit per action dimension
        :param action_low: lower action bound (wheel units)
        :param action_high: upper action bound
        :param pre_layer: trainable classical layer before the circuit (hybrid), or None
        :param input_scaling: fixed feature scaling before everything, or None
        :param output_init: initial value of the output weights
        :param output: 'linear' (the paper's ``w * <Z>``, leaves [-1, 1] once |w| > 1) or
            'tanh' (``tanh(w * <Z>)``, always within the action bounds)
        :param model_name: architecture name, checked when loading checkpoints
        """
        if output not in ACTOR_OUTPUTS:
            raise ValueError(f'output {output!r} is not one of {ACTOR_OUTPUTS}')
        super().__init__(circuit, len(circuit.measured), action_low=action_low,
                         action_high=action_high, pre_layer=pre_layer,
                         input_scaling=input_scaling, output_init=output_init,
                         model_name=model_name)
        self.output = output

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """
        Actions for a batch of observations.

        :param obs: (B, obs_dim)
        :return: (B, action_dim) in wheel units
        """
        features = self.pre_layer(self.input_scaling(obs))
        y = self.circuit(features) * self.output_weights
        if self.output == 'tanh':
            y = torch.tanh(y)
        return self.action_bias + self.action_scale * y

    @property
    def bounded(self) -> bool:
        """Return whether every action lies within the bounds: tanh's, not ``w * <Z>``."""
        return self.output == 'tanh'

    def forward_cached(self, obs: torch.Tensor) -> tuple[torch.Tensor, tuple]:
        """:meth:`forward` without autograd, as ``ClassicalActor.forward_cached``."""
        z, cache = self._expectations_cached(obs)
        y = z * self.output_weights
        if self.output == 'tanh':
            y = torch.tanh(y)
        return self.action_bias + self.action_scale * y, (cache, y)

    def backward_cached(self, cache: tuple, grad_action: torch.Tensor) -> None:
        """Write the weights' gradients, as ``ClassicalActor.backward_cached``."""
        expectations, y = cache
        grad_y = grad_action * self.action_scale  # MulBackward0
        if self.output == 'tanh':
            grad_y = torch.ops.aten.tanh_backward(grad_y, y)
        self._expectations_backward(expectations, grad_y, weights=True, input_grad=False)

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """Output scaling weights (higher learning rate) and the rest."""
        return {'output': [self.output_weights],
                'body': [p for n, p in self.named_parameters() if n != 'output_weights']}


class QuantumCritic(CircuitHead):
    """
    Critic ``(obs, action) -> w * <Z_0>`` with the action rescaled to [-1, 1] first.

    :ivar output_weights: (1,) trainable scaling of the expectation value
    """

    def __init__(self, circuit: nn.Module, *, action_low: float, action_high: float,
                 action_dim: int, pre_layer: nn.Module | None = None,
                 input_scaling: nn.Module | None = None, output_init: float = 1.0,
                 model_name: str = '') -> None:
        """
        Wrap a circuit as a critic.

        :param circuit: f = obs_dim + action_dim features, one measured qubit
        :param action_low: lower action bound (wheel units)
        :param action_high: upper action bound
        :param action_dim: number of action components
        :param pre_layer: trainable classical layer before the circuit (hybrid), or None
        :param input_scaling: fixed scaling of (obs, normalised action), or None
        :param output_init: initial value of the output weight
        :param model_name: architecture name, checked when loading checkpoints
        """
        super().__init__(circuit, action_dim, action_low=action_low, action_high=action_high,
                         pre_layer=pre_layer, input_scaling=input_scaling,
                         output_init=output_init, model_name=model_name)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """
        Q-values of a batch of (observation, action) pairs.

        :param obs: (B, obs_dim)
        :param action: (B, action_dim) in wheel units
        :return: (B, 1)
        """
        features = self.pre_layer(self.input_scaling(critic_input(self, obs, action)))
        return self.circuit(features) * self.output_weights

    def forward_cached(self, obs: torch.Tensor,
                       action: torch.Tensor) -> tuple[torch.Tensor, tuple]:
        """:meth:`forward` without autograd, as ``ClassicalCritic.forward_cached``."""
        raw = critic_input(self, obs, action)
        z, cache = self._expectations_cached(raw)
        return z * self.output_weights, (cache, raw)

    def backward_cached(self, cache: tuple, grad_q: torch.Tensor, *, weights: bool,
                        action_grad: bool) -> torch.Tensor | None:
        """Backpropagate ``sum(grad_q * q)``, as ``ClassicalCritic.backward_cached``."""
        expectations, raw = cache
        grad_features = self._expectations_backward(expectations, grad_q, weights=weights,
                                                    input_grad=action_grad)
        return action_gradient(self, raw, grad_features) if action_grad else None

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """Output scaling weight (higher learning rate) and the rest."""
        return {'output': [self.output_weights],
                'body': [p for n, p in self.named_parameters() if n != 'output_weights']}
