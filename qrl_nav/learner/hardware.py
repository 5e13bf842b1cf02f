# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
A trained actor as quantum hardware would run it: shots, noise, a device, exported circuits.

``qrl-nav evaluate --shots N | --noise CHANNELS | --backend NAME`` reads the actor's
circuit out through :func:`hardware_actor`; ``qrl-nav export`` writes it as OpenQASM 3 and
as a Qiskit circuit. Everything that needs Qiskit imports it here, lazily, so the rest of
the project runs without the ``hardware`` extra.
"""

import argparse
import json
from pathlib import Path

from torch import nn

from qrl_nav.errors import ConfigError
from qrl_nav.learner.checkpoint import load_policy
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


def readout_description(actor: nn.Module, policy: str) -> dict:
    """
    Describe what feeds the exported circuit and what turns its ``<Z>`` into actions.

    :param actor: the circuit actor
    :param policy: the policy's name or file
    :return: a JSON-ready dict
    """
    description = {
        'policy': policy, 'model': actor.model_name, 'qubits': actor.circuit.n_qubits,
        'measured_qubits': list(actor.circuit.measured),
        'inputs': f'x[0..{actor.circuit.n_features - 1}]: the circuit input, the six '
                  'features (qrl_nav.mdp.features) after input_scaling and pre_layer',
        'output': f'y = {"tanh(w * <Z>)" if actor.output == "tanh" else "w * <Z>"}, '
                  'action = action_bias + action_scale * y (wheel speeds, rad/s)',
        'output_weights': actor.output_weights.detach().double().tolist(),
        'action_scale': actor.action_scale.double().tolist(),
        'action_bias': actor.action_bias.double().tolist(),
        'input_scaling': type(actor.input_scaling).__name__,
    }
    if isinstance(actor.pre_layer, nn.Linear):  # hybrid: x = W obs + b
        description['pre_layer'] = {'weight': actor.pre_layer.weight.detach().double().tolist(),
                                    'bias': actor.pre_layer.bias.detach().double().tolist()}
    return description


def export_actor(policy: str, export_format: str, out_dir: str | Path,
                 observation: list[float] | None = None) -> list[Path]:
    """
    Write a policy's actor circuit in an export format, and how to read its output.

    :param policy: shipped policy name or policy file
    :param export_format: 'qasm3' or 'qiskit'
        (:data:`~qrl_nav.models.qiskit_circuit.EXPORT_FORMATS`)
    :param out_dir: directory to write to (created)
    :param observation: the six features to bind (default: the inputs stay parameters)
    :return: the files written: the circuit and ``<name>_readout.json``
    :raises ConfigError: for a classical policy, a bad format or observation
    """
    import torch

    from qrl_nav.models.qiskit_circuit import EXPORT_FORMATS, bind, export_text, qiskit_circuit

    if export_format not in EXPORT_FORMATS:
        raise ConfigError(f'--format: unknown format {export_format!r}; formats: '
                          f'{", ".join(EXPORT_FORMATS)}')
    actor, _ = load_policy(policy)
    circuit = circuit_of(actor, 'export')
    exported = qiskit_circuit(circuit.double(), name=actor.model_name)
    description = readout_description(actor, policy)
    if observation is not None:
        if len(observation) != circuit.n_features:
            raise ConfigError(f'--observation: expected {circuit.n_features} features, '
                              f'got {len(observation)}')
        obs = torch.tensor([observation], dtype=torch.float64)
        with torch.no_grad():
            features = actor.double().pre_layer(actor.input_scaling(obs))[0].numpy()
        exported = bind(exported, features)
        description.update(observation=observation, bound_inputs=features.tolist())
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(policy).stem
    suffix, content = export_text(exported, export_format)
    circuit_path = out / f'{stem}_actor{suffix}'
    circuit_path.write_bytes(content)
    readout_path = out / f'{stem}_readout.json'
    readout_path.write_text(json.dumps(description, indent=2) + '\n')
    return [circuit_path, readout_path]


def run_export(args: argparse.Namespace) -> int:
    observation = ([float(value) for value in args.observation.split(',')]
                   if args.observation else None)
    for path in export_actor(args.policy, args.format, args.out, observation):
        print(path)
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """
    Register ``qrl-nav export``.

    :param subparsers: the ``qrl-nav`` subparsers
    """
    export = subparsers.add_parser(
        'export', help='write a circuit actor as OpenQASM 3 or a Qiskit circuit (QPY)',
        description='The actor circuit with its trained weights bound and its six inputs as '
                    'named parameters x[0..5] (or bound to one --observation), plus a JSON '
                    'of how its <Z> become wheel speeds. Needs the hardware extra.')
    export.add_argument('--policy', required=True, help='shipped policy name or policy file')
    export.add_argument('--format', required=True, help='qasm3 or qiskit')
    export.add_argument('--out', required=True, help='directory to write to')
    export.add_argument('--observation', metavar='F1,...,F6',
                        help='bind the inputs for this observation (six comma-separated '
                             'features)')
    export.set_defaults(func=run_export)
