# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Hybrid actor and critic ``h_<qubits>_<layers>``: a trainable linear layer, then the circuit.

The paper's "6x6 NN" (actor, 42 weights) and 8x8 (critic: state and normalised action,
72 weights) is one ``nn.Linear(f, f)`` with bias and no activation, so the circuit still
sees f features; its weights train at the circuit's learning rate (the 'body' group).
"""

import torch
from torch import nn

from qrl_nav.models.circuit import ReuploadingCircuit
from qrl_nav.models.classical import init_linear
from qrl_nav.models.heads import QuantumActor, QuantumCritic


def pre_layer(n_features: int, *, dtype: torch.dtype,
              generator: torch.Generator | None) -> nn.Linear:
    """
    Build the hybrid's classical pre-processing layer, ``nn.Linear(f, f)``.

    :param n_features: f
    :param dtype: parameter dtype
    :param generator: random source of the default ``nn.Linear`` initialisation
    :return: the layer
    """
    return init_linear(nn.Linear(n_features, n_features, dtype=dtype), generator)


def hybrid_actor(n_qubits: int, n_layers: int, *, obs_dim: int, action_dim: int,
                 action_low: float, action_high: float, dtype: torch.dtype,
                 generator: torch.Generator | None, input_scaling: nn.Module | None = None,
                 output_init: float = 1.0, output: str = 'linear', model_name: str = '',
                 **circuit_options: object) -> QuantumActor:
    """
    Build a hybrid actor: ``Linear(obs_dim, obs_dim)`` then the circuit.

    :param n_qubits: q (>= action_dim: qubits 0..action_dim-1 are measured)
    :param n_layers: L
    :param obs_dim: observation size
    :param action_dim: action size
    :param action_low: lower action bound
    :param action_high: upper action bound
    :param dtype: parameter dtype
    :param generator: random source (pre-layer first, then the circuit)
    :param input_scaling: fixed feature scaling before the pre-layer, or None
    :param output_init: initial output weights
    :param output: 'linear' or 'tanh' (:class:`QuantumActor`)
    :param model_name: architecture name
    :param circuit_options: passed to :class:`ReuploadingCircuit`
    :return: the actor
    """
    linear = pre_layer(obs_dim, dtype=dtype, generator=generator)
    circuit = ReuploadingCircuit(n_qubits, n_layers, obs_dim, tuple(range(action_dim)),
                                 dtype=dtype, generator=generator, **circuit_options)
    return QuantumActor(circuit, action_low=action_low, action_high=action_high,
                        pre_layer=linear, input_scaling=input_scaling,
                        output_init=output_init, output=output, model_name=model_name)


def hybrid_critic(n_qubits: int, n_layers: int, *, obs_dim: int, action_dim: int,
                  action_low: float, action_high: float, dtype: torch.dtype,
                  generator: torch.Generator | None, input_scaling: nn.Module | None = None,
                  output_init: float = 1.0, model_name: str = '',
                  **circuit_options: object) -> QuantumCritic:
    """
    Build a hybrid critic: ``Linear(f, f)`` on (obs, normalised action), then the circuit.

    :param n_qubits: q
    :param n_layers: L
    :param obs_dim: observation size
    :param action_dim: action size
    :param action_low: lower action bound
    :param action_high: upper action bound
    :param dtype: parameter dtype
    :param generator: random source (pre-layer first, then the circuit)
    :param input_scaling: fixed scaling of (obs, normalised action), or None
    :param output_init: initial output weight
    :param model_name: architecture name
    :param circuit_options: passed to :class:`ReuploadingCircuit`
    :return: the critic
    """
    n_features = obs_dim + action_dim
    linear = pre_layer(n_features, dtype=dtype, generator=generator)
    circuit = ReuploadingCircuit(n_qubits, n_layers, n_features, (0,), dtype=dtype,
                                 generator=generator, **circuit_options)
    return QuantumCritic(circuit, action_low=action_low, action_high=action_high,
                         action_dim=action_dim, pre_layer=linear, input_scaling=input_scaling,
                         output_init=output_init, model_name=model_name)
