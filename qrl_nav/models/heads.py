# SPDX-License-Identifier: Apache-2.0
"""
Circuit actor and critic: the DDPG interfaces around a circuit's ``<Z>``.

The circuit is a :class:`~qrl_nav.models.circuit.ReuploadingCircuit` (or a
:class:`~qrl_nav.models.stacked.StackedCircuit`); the heads add the paper's trainable output
weights, the action scaling and an optional classical pre-layer (hybrids).
"""

import torch
from torch import nn

from qrl_nav.models.classical import register_action_bounds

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
        normalised = (action - self.action_bias) / self.action_scale
        features = self.pre_layer(self.input_scaling(torch.cat([obs, normalised], dim=-1)))
        return self.circuit(features) * self.output_weights

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """Output scaling weight (higher learning rate) and the rest."""
        return {'output': [self.output_weights],
                'body': [p for n, p in self.named_parameters() if n != 'output_weights']}
