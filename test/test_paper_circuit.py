# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's circuit written out gate by gate in PennyLane, against every simulator.

The reference follows the paper's text (section 4.1, Fig. 2) and the named options, and
takes nothing from qrl_nav but the modules under test and their weights: layer 0 is RX,
RY, RZ on every qubit and, with ``circuit_layer0='entangled'``, the CZ ring ("L layers,
each with an angular data embedding block, a variational block ... and a CZ circular
entanglement block. The first layer has no data encoding part."); each of the L layers
embeds feature ``x[(j + k) mod f]`` at position k of qubit j as the angle ``lambda * x``,
then RX, RY, RZ, then the CZ ring; the actor reads <Z> of qubits 0 and 1, the critic of
qubit 0, each times a trainable output weight. Outputs and gradients (inputs, lambdas,
weights, output weights) must agree to 1e-10 in float64 for the C kernel and both torch
methods.
"""

import functools
import math

import pytest
import torch

from qrl_nav.models import kernel
from qrl_nav.models.zoo import build_actor_critic

F64 = torch.float64
TOLERANCE = 1e-10
ACTION_LOW, ACTION_HIGH = 0.0, 10.0
"""The wheel speed range (rad/s) the zoo's default actions span."""
METHODS = ('kernel', 'blocks', 'halves')

ENCODING_GATES = {'xyz': ('RX', 'RY', 'RZ'), 'x': ('RX',), 'y': ('RY',), 'z': ('RZ',)}
"""Per ``circuit_encoding`` the rotations that encoding positions k = 0, 1, ... cycle through."""

CASES = ([(name, layer0, encoding) for name in ('q_4_3', 'q_8_5', 'q_5_3', 'h_4_3')
          for layer0 in ('entangled', 'rotations') for encoding in ('xyz', 'x')]
         + [('q_5_3', layer0, encoding) for layer0 in ('entangled', 'rotations')
            for encoding in ('y', 'z')])
"""(model, circuit_layer0, circuit_encoding): sizes q_4_3, q_8_5, an odd q_5_3 and a hybrid."""


@pytest.fixture(scope='module')
def qml():
    """PennyLane (skipped where it is not installed)."""
    return pytest.importorskip('pennylane')


def paper_expectations(qml, features: torch.Tensor, initial: torch.Tensor,
                       weights: torch.Tensor, lambdas: torch.Tensor, measured: tuple[int, ...],
                       layer0: str, encoding: str) -> torch.Tensor:
    """
    <Z> of the measured wires of the paper's circuit, gate by gate (default.qubit, backprop).

    :param features: (B, f) circuit inputs
    :param initial: (q, 3) angles of layer 0's RX, RY, RZ
    :param weights: (L, q, 3) angles of each layer's RX, RY, RZ
    :param lambdas: (L, q, f) encoding scales
    :param measured: wires whose <Z> are returned
    :param layer0: 'entangled' (layer 0 ends in the CZ ring) or 'rotations' (it does not)
    :param encoding: key of :data:`ENCODING_GATES`
    :return: (B, len(measured))
    """
    n_layers, n_qubits, n_features = lambdas.shape
    encoding_gates = [getattr(qml, name) for name in ENCODING_GATES[encoding]]

    def cz_ring() -> None:
        for wire in range(n_qubits):
            qml.CZ(wires=[wire, (wire + 1) % n_qubits])

    @qml.qnode(qml.device('default.qubit', wires=n_qubits), interface='torch',
               diff_method='backprop')
    def run(features, initial, weights, lambdas):
        for wire in range(n_qubits):  # layer 0: no encoding
            qml.RX(initial[wire, 0], wires=wire)
            qml.RY(initial[wire, 1], wires=wire)
            qml.RZ(initial[wire, 2], wires=wire)
        if layer0 == 'entangled':
            cz_ring()
        for layer in range(n_layers):
            for wire in range(n_qubits):  # horizontally shifted features, scaled by lambda
                for k in range(n_features):
                    gate = encoding_gates[k % len(encoding_gates)]
                    gate(lambdas[layer, wire, k] * features[:, (wire + k) % n_features],
                         wires=wire)
            for wire in range(n_qubits):
                qml.RX(weights[layer, wire, 0], wires=wire)
                qml.RY(weights[layer, wire, 1], wires=wire)
                qml.RZ(weights[layer, wire, 2], wires=wire)
            cz_ring()
        return [qml.expval(qml.PauliZ(wire)) for wire in measured]

    values = run(features, initial, weights, lambdas)
    return torch.stack([torch.as_tensor(value).reshape(features.shape[0]) for value in values],
                       dim=1)


def circuit_input(module: torch.nn.Module, features: torch.Tensor) -> torch.Tensor:
    """Return the circuit's input: the features, or a hybrid's ``W x + b`` (its weights)."""
    if isinstance(module.pre_layer, torch.nn.Linear):
        return features @ module.pre_layer.weight.T + module.pre_layer.bias
    return features


def paper_module(qml, module: torch.nn.Module, layer0: str, encoding: str, measured):
    """Return the module's forward as the paper writes it, with the module's weights."""
    circuit = module.circuit
    middle, half_range = (ACTION_HIGH + ACTION_LOW) / 2, (ACTION_HIGH - ACTION_LOW) / 2

    def expectations(features: torch.Tensor) -> torch.Tensor:
        return paper_expectations(qml, circuit_input(module, features),
                                  circuit.initial_weights, circuit.weights, circuit.lambdas,
                                  measured, layer0, encoding) * module.output_weights

    if measured == (0, 1):  # actor: wheel speeds middle + half_range * w <Z>
        return lambda obs: middle + half_range * expectations(obs)
    # critic: the action rescaled to [-1, 1] joins the observation
    return lambda obs, action: expectations(torch.cat([obs, (action - middle) / half_range],
                                                      dim=1))


def outputs_and_gradients(module: torch.nn.Module, inputs: list[torch.Tensor], forward,
                          weights: torch.Tensor) -> list[torch.Tensor]:
    """Output, then gradients of a weighted sum w.r.t. inputs and every parameter."""
    leaves = [tensor.clone().requires_grad_(True) for tensor in inputs]
    module.zero_grad()
    output = forward(*leaves)
    (output * weights).sum().backward()
    return [output.detach(), *[leaf.grad for leaf in leaves],
            *[parameter.grad.clone() for parameter in module.parameters()]]


def random_batch(batch: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Observations within the feature ranges and actions in [0, 10]."""
    generator = torch.Generator().manual_seed(seed)
    obs = torch.rand(batch, 6, dtype=F64, generator=generator)
    obs[:, 3] = (obs[:, 3] * 2 - 1) * math.pi
    return obs, ACTION_HIGH * torch.rand(batch, 2, dtype=F64, generator=generator)


def build(name: str, role: str, method: str, layer0: str, encoding: str) -> torch.nn.Module:
    """Build the actor or critic under test, seeded, with non-trivial output weights."""
    actor, critic = build_actor_critic(name, dtype=F64, method=method, circuit_layer0=layer0,
                                       circuit_encoding=encoding,
                                       generator=torch.Generator().manual_seed(5))
    module = actor if role == 'actor' else critic
    with torch.no_grad():  # so that the output weights' gradient is tested too
        module.output_weights.copy_(torch.linspace(0.7, 1.3, module.output_weights.numel()))
    return module


def role_inputs(role: str) -> tuple[list[torch.Tensor], torch.Tensor, tuple[int, ...]]:
    """Return inputs, output cotangent weights and measured wires of an actor or critic."""
    obs, action = random_batch(4, 6)
    if role == 'actor':
        return [obs], torch.tensor([[0.3, -0.8]], dtype=F64), (0, 1)
    return [obs, action], torch.tensor([[1.0]], dtype=F64), (0,)


@functools.cache
def reference(qml, name: str, role: str, layer0: str, encoding: str) -> tuple:
    """Return the reference's outputs and gradients, and the weights it used."""
    module = build(name, role, 'blocks', layer0, encoding)
    inputs, weights, measured = role_inputs(role)
    forward = paper_module(qml, module, layer0, encoding, measured)
    return outputs_and_gradients(module, inputs, forward, weights), module.state_dict()


@pytest.mark.parametrize('name,layer0,encoding', CASES)
@pytest.mark.parametrize('role', ['actor', 'critic'])
def test_every_simulator_matches_the_paper_circuit(qml, name: str, role: str, layer0: str,
                                                   encoding: str) -> None:
    want, state = reference(qml, name, role, layer0, encoding)
    inputs, weights, _ = role_inputs(role)
    if kernel.compiler() is not None:
        assert kernel.available(F64), kernel._FAILURES.get(F64)
    for method in METHODS:
        module = build(name, role, method, layer0, encoding)
        assert module.circuit.method == method
        assert all(torch.equal(value, state[key]) for key, value in module.state_dict().items())
        ran = []
        hook = module.circuit.register_forward_hook(
            lambda _module, _inputs, output, ran=ran: ran.append(type(output.grad_fn).__name__))
        got = outputs_and_gradients(module, inputs, module, weights)
        hook.remove()
        if method == 'kernel' and kernel.compiler() is not None:
            assert ran == ['KernelCircuitFunctionBackward'], ran  # the C kernel ran
        assert len(got) == len(want)
        for index, (ours, theirs) in enumerate(zip(got, want)):
            assert ours.shape == theirs.shape, (method, index)
            assert torch.allclose(ours, theirs, atol=TOLERANCE, rtol=0.0), (
                method, index, (ours - theirs).abs().max().item())


def test_the_defaults_are_the_papers_circuit(qml) -> None:
    """A model built without circuit options is the 'entangled', 'xyz' circuit."""
    actor, _ = build_actor_critic('q_4_3', dtype=F64, generator=torch.Generator().manual_seed(5))
    inputs, _, measured = role_inputs('actor')
    forward = paper_module(qml, actor, 'entangled', 'xyz', measured)
    with torch.no_grad():
        assert torch.allclose(actor(*inputs), forward(*inputs), atol=TOLERANCE, rtol=0.0)


@pytest.mark.parametrize('device_name', ['default.qubit', 'lightning.qubit'])
@pytest.mark.parametrize('own,method', [('qrl_nav', 'kernel'), ('qrl_nav_torch', 'blocks')])
def test_bench_pennylane_circuit_matches_ours(qml, device_name: str, own: str,
                                              method: str) -> None:
    from qrl_nav.bench.circuits import build_backend

    ours, _ = build_backend('q_4_3', own, compile=False)
    assert ours.circuit.method == method and not ours.circuit.compile
    theirs, _ = build_backend('q_4_3', device_name, compile=False)
    obs, _ = random_batch(3, 4)
    obs = obs.float()
    assert torch.allclose(ours(obs), theirs(obs), atol=1e-4)
