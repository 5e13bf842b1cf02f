# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
N networks of one architecture as one module, weights stacked on a network axis.

Several seeds of a model train in one process this way (``qrl-nav train --seeds``): every
weight gets a leading axis N, inputs are (N, B, features), all N circuits run in one
kernel call, linear layers are batched products (:mod:`qrl_nav.models.batched`: per-network
``mm`` where a batched product would round differently) and every other operation of a
DDPG update is one torch operation over the stack, so the per-operation overhead that
dominates small networks is paid once, not N times. The networks never mix: each one's
loss is its own mean and the sum of the N losses has each network's own gradient.

:class:`StackedCircuit` replaces a :class:`ReuploadingCircuit` and
:class:`~qrl_nav.models.batched.StackedLinear` an ``nn.Linear``; the actor and critic stay
the ordinary classes around them (circuit output weights of shape (N, 1, m) broadcast over
the batch). :func:`network_state` cuts one network's ``state_dict`` back out, in the
single-network layout, so a stacked run's checkpoints and policies are ordinary ones.
"""

from collections.abc import Sequence
import copy

import torch
from torch import nn

from qrl_nav.models.batched import StackedLinear
from qrl_nav.models.circuit import ReuploadingCircuit
from qrl_nav.models.classical import ClassicalActor, ClassicalCritic
from qrl_nav.models.heads import QuantumActor, QuantumCritic
from qrl_nav.models.kernel import simulate_kernel

STACKABLE = (QuantumActor, QuantumCritic, ClassicalActor, ClassicalCritic)

CIRCUIT_BUFFERS = ('cz_signs', 'kernel_cones', 'kernel_measured', 'kernel_axes')


def _shape(circuit: ReuploadingCircuit) -> tuple:
    """Return what circuits must share to stack: sizes, measured, options, cone, dtype."""
    return (circuit.n_qubits, circuit.n_layers, circuit.n_features, circuit.measured,
            circuit.layer0, circuit.encoding, tuple(circuit.kernel_cones.tolist()),
            circuit.lambdas.dtype)


class StackedCircuit(nn.Module):
    """
    N re-uploading circuits of one shape; ``forward(x)`` maps (N, B, f) to (N, B, m).

    Parameters ``initial_weights`` (N, q, 3), ``weights`` (N, L, q, 3), ``lambdas``
    (N, L, q, f), in :class:`ReuploadingCircuit`'s order. Runs on the C kernel only.
    """

    def __init__(self, circuits: Sequence[ReuploadingCircuit]) -> None:
        """
        Stack copies of the circuits' weights.

        :param circuits: one or more circuits of the same shape, measured qubits and dtype
        :raises ValueError: for circuits of different shapes
        """
        super().__init__()
        if not circuits:
            raise ValueError('StackedCircuit needs at least one circuit')
        first = circuits[0]
        for other in circuits[1:]:
            if _shape(other) != _shape(first):
                raise ValueError(f'circuits to stack differ: {_shape(first)} and '
                                 f'{_shape(other)}')
        self.n_qubits, self.n_layers, self.n_features = first.n_qubits, first.n_layers, \
            first.n_features
        self.measured = first.measured
        self.layer0, self.encoding = first.layer0, first.encoding
        self.networks = len(circuits)
        for name in ('initial_weights', 'weights', 'lambdas'):
            setattr(self, name, nn.Parameter(torch.stack([getattr(c, name).detach()
                                                          for c in circuits])))
        for name in CIRCUIT_BUFFERS:
            self.register_buffer(name, getattr(first, name).clone(), persistent=False)

    def extra_repr(self) -> str:
        """Summarise the stack's shape."""
        return (f'networks={self.networks}, qubits={self.n_qubits}, layers={self.n_layers}, '
                f'features={self.n_features}, measured={self.measured}, layer0={self.layer0}, '
                f'encoding={self.encoding}')

    @staticmethod
    def on_kernel() -> bool:
        """Return True: a stack runs on the C kernel only."""
        return True

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """
        Return the expectation values <Z> of the measured qubits of every network.

        :param x: (N, B, f) input features, network n's batch in x[n]
        :return: (N, B, len(measured))
        """
        if x.dim() != 3 or x.shape[0] != self.networks or x.shape[2] != self.n_features:
            raise ValueError(f'expected input of shape ({self.networks}, batch, '
                             f'{self.n_features}), got {tuple(x.shape)}')
        return simulate_kernel(self, x.contiguous())


def _check_stackable(modules: Sequence[nn.Module]) -> None:
    kinds = {type(module) for module in modules}
    if len(kinds) != 1 or kinds.pop() not in STACKABLE:
        raise ValueError('only actors or critics of one family stack: got '
                         f'{sorted(type(m).__name__ for m in modules)}')
    for module in modules:
        pre_layer = getattr(module, 'pre_layer', nn.Identity())
        if not isinstance(pre_layer, (nn.Identity, nn.Linear)):
            raise ValueError(f'{module.model_name}: a {type(pre_layer).__name__} before the '
                             'circuit does not stack')
    first = modules[0]
    for module in modules[1:]:
        buffers = list(module.input_scaling.buffers())
        first_buffers = list(first.input_scaling.buffers())
        same_scaling = (type(module.input_scaling) is type(first.input_scaling)
                        and len(buffers) == len(first_buffers)
                        and all(torch.equal(a, b)
                                for a, b in zip(first_buffers, buffers, strict=True)))
        if module.model_name != first.model_name or not same_scaling:
            raise ValueError('networks to stack need one model and one feature scaling')


def _stack_mlp(nets: Sequence[nn.Sequential]) -> nn.Sequential:
    """Stack the linear layers of MLPs of one shape; ReLUs stay (they are elementwise)."""
    layers = [nn.ReLU() if isinstance(layer, nn.ReLU)
              else StackedLinear([net[index] for net in nets])
              for index, layer in enumerate(nets[0])]
    return nn.Sequential(*layers)


def _stack_classical(modules: Sequence[nn.Module]) -> nn.Module:
    """Stack classical actors or critics: a copy of the first with a stacked ``net``."""
    stacked = copy.deepcopy(modules[0])
    stacked.net = _stack_mlp([module.net for module in modules])
    return stacked


def _stack_pre_layers(modules: Sequence[nn.Module]) -> nn.Module | None:
    """Return the hybrids' stacked classical layer, or None for circuit models."""
    if isinstance(modules[0].pre_layer, nn.Identity):
        return None
    return StackedLinear([module.pre_layer for module in modules])


def _stack_output_weights(module: nn.Module, modules: Sequence[nn.Module]) -> None:
    # (m,) per network -> (N, 1, m): broadcasts over the batch axis of (N, B, m)
    stacked = torch.stack([m.output_weights.detach() for m in modules]).unsqueeze(1)
    module.output_weights = nn.Parameter(stacked)


def _action_bounds(module: nn.Module) -> dict[str, float]:
    """Return the bounds a single actor or critic was built with (bias -+ scale)."""
    return {'action_low': float(module.action_bias[0] - module.action_scale[0]),
            'action_high': float(module.action_bias[0] + module.action_scale[0])}


def stack_actors(actors: Sequence[nn.Module]) -> nn.Module:
    """
    Stack actors of one architecture into one ``(N, B, obs) -> (N, B, act)`` actor.

    :param actors: actors built by :func:`qrl_nav.models.zoo.build_actor_critic`
    :return: a ClassicalActor of stacked layers, or a QuantumActor around a
        :class:`StackedCircuit` (and a stacked classical layer for hybrids)
    :raises ValueError: for mixed architectures
    """
    _check_stackable(actors)
    first = actors[0]
    if isinstance(first, ClassicalActor):
        return _stack_classical(actors)
    actor = QuantumActor(StackedCircuit([a.circuit for a in actors]), **_action_bounds(first),
                         pre_layer=_stack_pre_layers(actors),
                         input_scaling=first.input_scaling, output=first.output,
                         model_name=first.model_name)
    _stack_output_weights(actor, actors)
    return actor


def stack_critics(critics: Sequence[nn.Module]) -> nn.Module:
    """
    Stack critics of one architecture into one ``(N, B, ...) -> (N, B, 1)`` critic.

    :param critics: critics built by :func:`qrl_nav.models.zoo.build_actor_critic`
    :return: a ClassicalCritic of stacked layers, or a QuantumCritic around a
        :class:`StackedCircuit` (and a stacked classical layer for hybrids)
    :raises ValueError: for mixed architectures
    """
    _check_stackable(critics)
    first = critics[0]
    if isinstance(first, ClassicalCritic):
        return _stack_classical(critics)
    critic = QuantumCritic(StackedCircuit([c.circuit for c in critics]),
                           **_action_bounds(first), action_dim=first.action_bias.numel(),
                           pre_layer=_stack_pre_layers(critics),
                           input_scaling=first.input_scaling, model_name=first.model_name)
    _stack_output_weights(critic, critics)
    return critic


def network_state(stacked: nn.Module, index: int, template: nn.Module) -> dict:
    """
    Cut network ``index`` out of a stacked module, as the single network's ``state_dict``.

    :param stacked: from :func:`stack_actors` or :func:`stack_critics`
    :param index: network, 0 <= index < N
    :param template: a single network of the same architecture (gives names and shapes)
    :return: a state_dict that ``template.load_state_dict`` takes
    """
    stacked_state = stacked.state_dict()
    parameters = {name for name, _ in stacked.named_parameters()}
    state = {}
    for name, value in template.state_dict().items():
        source = stacked_state[name]
        state[name] = (source[index].reshape(value.shape) if name in parameters
                       else source).detach().clone()
    return state


def network_optimizer_state(optimizer: torch.optim.Optimizer, index: int,
                            template: nn.Module) -> dict:
    """
    Cut network ``index``'s moments out of the optimiser of a stacked module.

    :param optimizer: Adam over the stacked module's parameter groups
    :param index: network
    :param template: a single network of the same architecture; its ``parameter_groups``
        order is the optimiser's parameter order
    :return: the state_dict of the single network's optimiser
    """
    state = optimizer.state_dict()
    groups = template.parameter_groups()
    shapes = [p.shape for key in ('body', 'output') for p in groups.get(key, [])]
    per_network = {}
    for key, values in state['state'].items():
        per_network[key] = {name: (value[index].reshape(shapes[key])
                                   if name != 'step' else value).detach().clone()
                            for name, value in values.items()}
    return {'state': per_network, 'param_groups': [dict(g) for g in state['param_groups']]}
