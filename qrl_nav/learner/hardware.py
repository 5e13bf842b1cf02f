# SPDX-License-Identifier: Apache-2.0
"""
A trained actor as quantum hardware would run it: shots, noise, a device, exported circuits.

``qrl-nav evaluate --shots N | --noise CHANNELS | --backend NAME`` reads the actor's
circuit out through :func:`hardware_actor`; ``qrl-nav export`` writes it as OpenQASM 3 and
as a Qiskit circuit. Everything that needs Qiskit imports it here, lazily, so the rest of
the project runs without the ``hardware`` extra.
"""

from torch import nn

from qrl_nav.errors import ConfigError
from qrl_nav.models.noisy import parse_noise
from qrl_nav.models.sampled import check_shots, circuit_of, sampled_actor

DEFAULT_BACKEND_SHOTS = 1024
"""Shots per control step on a backend without ``--shots``: a device has no exact values."""


def hardware_actor(actor: nn.Module, *, seed: int, shots: int | None = None,
                   noise: str | None = None, backend: str | None = None) -> nn.Module:
    """
    Copy a circuit actor, read out with shots, a noise model or a device's simulator.

    :param actor: a quantum or hybrid actor
    :param seed: seed of the shot sampling (and of the backend's simulator)
    :param shots: shots per estimate (None: exact; with a backend
        :data:`DEFAULT_BACKEND_SHOTS`)
    :param noise: ``--noise`` text (:func:`~qrl_nav.models.noisy.parse_noise`), or None
    :param backend: fake backend name (:mod:`qrl_nav.models.qiskit_circuit`), or None
    :return: the actor to evaluate
    :raises ConfigError: for a classical actor, shots < 1, bad noise or backend names
    """
    check_shots(shots)
    flags = ' and '.join(flag for flag, value in
                         (('--shots', shots), ('--noise', noise), ('--backend', backend))
                         if value is not None)
    circuit_of(actor, flags)
    if backend is None:
        return sampled_actor(actor, shots=shots, seed=seed,
                             noise=parse_noise(noise) if noise is not None else None)
    if noise is not None:
        raise ConfigError('--noise and --backend exclude each other: a backend brings its '
                          "device's noise model")
    from qrl_nav.models.qiskit_circuit import backend_actor
    return backend_actor(actor, backend, shots=shots or DEFAULT_BACKEND_SHOTS, seed=seed)
