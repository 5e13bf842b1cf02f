# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
A circuit read out as a device reads it: finite shots, noise, or a device's simulator.

:class:`SampledCircuit` stands in for an actor's
:class:`~qrl_nav.models.circuit.ReuploadingCircuit` and returns, per input, estimates of
the measured qubits' ``<Z>``:

- ``shots=None, noise=None``: the exact values (the circuit itself, its kernel);
- ``noise``: the exact noisy outcome distribution of the measured bits
  (:func:`~qrl_nav.models.noisy.outcome_distribution`, a density matrix), read as exact
  ``<Z>`` without shots;
- ``shots=N``: N bit strings of the measured qubits drawn jointly from that distribution
  (one multinomial draw, as a device returns them) by a seeded numpy generator, and
  ``<Z_i> = (1/N) sum_shots (1 - 2 b_i)``.

An estimate from N shots has mean ``<Z_i>`` and variance ``(1 - <Z_i>**2) / N``; the two
estimates of one draw have covariance ``(<Z_0 Z_1> - <Z_0><Z_1>) / N``.
"""

import copy

import numpy as np
import torch
from torch import nn

from qrl_nav.errors import ConfigError
from qrl_nav.models.noisy import NoiseModel, outcome_distribution, z_eigenvalues


def check_shots(shots: int | None) -> None:
    """Refuse a shot count below 1 (None: exact values)."""
    if shots is not None and (isinstance(shots, bool) or not isinstance(shots, int)
                              or shots < 1):
        raise ConfigError(f'--shots must be an integer >= 1, got {shots!r}')


def sample_counts(generator: np.random.Generator, probabilities: np.ndarray,
                  shots: int) -> np.ndarray:
    """
    Draw ``shots`` outcomes at once and count each.

    :param generator: the seeded random source
    :param probabilities: (2**m,) outcome distribution
    :param shots: N >= 1
    :return: (2**m,) integer counts summing to N
    """
    return generator.multinomial(shots, probabilities)


def expectations_from_counts(counts: np.ndarray) -> np.ndarray:
    """
    ``<Z_i>`` of each measured bit from outcome counts (or from probabilities).

    :param counts: (2**m,) counts or probabilities, the first bit most significant
    :return: (m,)
    """
    n_bits = int(np.log2(counts.shape[0]))
    return (counts @ z_eigenvalues(n_bits)) / counts.sum()


class SampledCircuit(nn.Module):
    """A circuit whose ``<Z>`` are estimated from shots and/or under a noise model."""

    def __init__(self, circuit: nn.Module, *, shots: int | None = None,
                 noise: NoiseModel | None = None, seed: int = 0) -> None:
        """
        Wrap a circuit.

        :param circuit: a :class:`~qrl_nav.models.circuit.ReuploadingCircuit`
        :param shots: shots per estimate (None: exact values)
        :param noise: the noise model (None: noiseless)
        :param seed: seed of the shot sampling
        """
        super().__init__()
        check_shots(shots)
        self.circuit = circuit
        self.measured = circuit.measured
        self.shots, self.noise = shots, noise
        self.generator = np.random.default_rng(seed)

    @property
    def lambdas(self) -> torch.Tensor:
        """The circuit's encoding scales (the heads read their dtype)."""
        return self.circuit.lambdas

    def distribution(self, features: np.ndarray) -> np.ndarray:
        """Exact outcome distribution of the measured bits for one input, (2**m,)."""
        return outcome_distribution(self.circuit, features, self.noise)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """
        Estimates of ``<Z>`` of the measured qubits.

        :param x: (B, f) circuit inputs
        :return: (B, m) in x's dtype
        """
        if self.shots is None and self.noise is None:
            return self.circuit(x)
        inputs = x.detach().double().numpy()
        # the exact distribution once per distinct input (a batch of one state repeats it)
        unique, index = np.unique(inputs, axis=0, return_inverse=True)
        distributions = [self.distribution(features) for features in unique]
        rows = []
        for row in np.ravel(index):
            probabilities = distributions[row]
            if self.shots is not None:
                probabilities = sample_counts(self.generator, probabilities, self.shots)
            rows.append(expectations_from_counts(probabilities))
        return torch.as_tensor(np.stack(rows), dtype=x.dtype)


def circuit_of(actor: nn.Module, what: str) -> nn.Module:
    """
    Return the circuit of a circuit actor, or refuse naming what needs one.

    :param actor: a loaded actor
    :param what: the options that asked, for the message (e.g. '--shots')
    :raises ConfigError: for a classical actor
    """
    circuit = getattr(actor, 'circuit', None)
    if circuit is None:
        raise ConfigError(f'{what} applies to circuit actors (q_*, h_*); '
                          f'{actor.model_name or type(actor).__name__} is classical')
    return circuit


def sampled_actor(actor: nn.Module, *, shots: int | None = None,
                  noise: NoiseModel | None = None, seed: int = 0) -> nn.Module:
    """
    Copy a circuit actor, its circuit read out with shots and/or noise.

    :param actor: a quantum or hybrid actor (:class:`~qrl_nav.models.heads.QuantumActor`)
    :param shots: shots per estimate (None: exact)
    :param noise: noise model (None: noiseless)
    :param seed: seed of the shot sampling
    :return: the new actor (the given one is unchanged)
    :raises ConfigError: for a classical actor or shots < 1
    """
    check_shots(shots)
    flags = ' and '.join(flag for flag, value in (('--shots', shots), ('--noise', noise))
                         if value is not None)
    circuit_of(actor, flags or 'sampling')
    wrapped = copy.deepcopy(actor)
    wrapped.circuit = SampledCircuit(wrapped.circuit, shots=shots, noise=noise, seed=seed)
    return wrapped
