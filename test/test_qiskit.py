# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Exported circuits and fake-backend runs (``qrl_nav.models.qiskit_circuit``, the hardware extra).

- ``qrl-nav export``'s files (OpenQASM 3 read back by Qiskit, QPY), simulated by Qiskit's
  ``Statevector``, give the C kernel's ``<Z>`` to 1e-10 in float64: a shipped q_8_5 policy
  with its inputs as parameters, and a hybrid bound to one observation.
- Counts are read by classical bit (Qiskit's little-endian keys).
- A fake backend: the circuit is routed onto a connected path of the device, keeps at least
  its logical CZ count, and Aer's noisy estimates keep the exact values' signs.
"""

import json

import numpy as np
import pytest
import torch

from qrl_nav.cli import main
from qrl_nav.errors import ConfigError
from qrl_nav.learner.checkpoint import load_policy, save_policy
from qrl_nav.models.zoo import build_actor_critic

qiskit = pytest.importorskip('qiskit')
pytest.importorskip('qiskit_aer')
pytest.importorskip('qiskit_ibm_runtime')

from qiskit.quantum_info import SparsePauliOp, Statevector  # noqa: E402

from qrl_nav.models.qiskit_circuit import (  # noqa: E402
    BackendCircuit,
    bind,
    counts_to_array,
    fake_backend,
)

F64 = torch.float64
TOLERANCE = 1e-10


def qiskit_expectations(circuit, n_qubits: int, wires) -> np.ndarray:
    """<Z_w> of a bound circuit, by Qiskit's state vector (measurements removed)."""
    state = Statevector(circuit.remove_final_measurements(inplace=False))
    return np.array([state.expectation_value(
        SparsePauliOp.from_sparse_list([('Z', [wire], 1.0)], n_qubits)).real
        for wire in wires])


def observations(count: int, seed: int = 2) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    obs = torch.rand(count, 6, dtype=F64, generator=generator)
    obs[:, 3] = (obs[:, 3] * 2 - 1) * np.pi
    return obs


@pytest.mark.parametrize('export_format', ['qasm3', 'qiskit'])
def test_exported_policy_circuit_matches_the_kernel(tmp_path, capsys,
                                                    export_format: str) -> None:
    if export_format == 'qasm3':
        pytest.importorskip('qiskit_qasm3_import')
    assert main(['export', '--policy', 'q_8_5_3x3', '--format', export_format,
                 '--out', str(tmp_path)]) == 0
    circuit_file, readout_file = [tmp_path / line.split('/')[-1]
                                  for line in capsys.readouterr().out.split()]
    if export_format == 'qasm3':
        exported = qiskit.qasm3.loads(circuit_file.read_text())
    else:
        with open(circuit_file, 'rb') as handle:
            (exported,) = qiskit.qpy.load(handle)
    readout = json.loads(readout_file.read_text())
    actor, _ = load_policy('q_8_5_3x3')
    actor = actor.double()
    obs = observations(3)
    expected = actor.circuit(obs).detach().numpy()  # the kernel, float64
    parameters = sorted(exported.parameters, key=lambda parameter: parameter.name)
    assert len(parameters) == 6
    for row, values in zip(expected, obs.numpy()):
        bound = exported.assign_parameters(dict(zip(parameters, values)))
        mine = qiskit_expectations(bound, 8, readout['measured_qubits'])
        np.testing.assert_allclose(mine, row, atol=TOLERANCE, rtol=0)
    action = (np.array(readout['action_bias']) + np.array(readout['action_scale'])
              * np.array(readout['output_weights']) * expected[0])
    np.testing.assert_allclose(action, actor(obs[:1]).detach().numpy()[0], atol=1e-9)


def test_hybrid_bound_to_one_observation_matches_the_kernel(tmp_path, capsys) -> None:
    actor, _ = build_actor_critic('h_4_3', dtype=F64, generator=torch.Generator().manual_seed(7))
    save_policy(tmp_path / 'h.pt', actor)
    obs = observations(1, seed=5)
    text = ','.join(repr(float(value)) for value in obs[0])
    assert main(['export', '--policy', str(tmp_path / 'h.pt'), '--format', 'qiskit',
                 '--out', str(tmp_path), '--observation', text]) == 0
    with open(tmp_path / 'h_actor.qpy', 'rb') as handle:
        (exported,) = qiskit.qpy.load(handle)
    assert not exported.parameters
    loaded, _ = load_policy(str(tmp_path / 'h.pt'))
    loaded = loaded.double()
    with torch.no_grad():
        expected = loaded.circuit(loaded.pre_layer(obs)).numpy()[0]
    np.testing.assert_allclose(qiskit_expectations(exported, 4, (0, 1)), expected,
                               atol=TOLERANCE, rtol=0)


def test_counts_are_read_by_classical_bit() -> None:
    from qiskit_aer import AerSimulator

    circuit = qiskit.QuantumCircuit(3, 2)
    circuit.x(2)  # measured second -> classical bit 1
    circuit.measure([0, 2], [0, 1])
    counts = AerSimulator().run(circuit, shots=10).result().get_counts()
    array = counts_to_array(counts, 2)
    np.testing.assert_array_equal(array, [0, 10, 0, 0])  # first qubit 0, second 1


def test_fake_backend_routes_onto_a_path_and_keeps_the_signs() -> None:
    actor, _ = build_actor_critic('q_4_3', dtype=F64, generator=torch.Generator().manual_seed(8))
    obs = observations(32, seed=3)
    exact = actor.circuit(obs).detach().numpy()
    pick = np.argsort(-np.abs(exact).min(axis=1))[:2]  # inputs with both |<Z>| large
    backend_circuit = BackendCircuit(actor.circuit, 'fake_torino', shots=4000, seed=1)
    stats = backend_circuit.stats
    path = stats['physical_qubits']
    edges = {tuple(sorted(edge)) for edge in fake_backend('FakeTorino').coupling_map.get_edges()}
    assert len(path) == 4 and all(tuple(sorted(pair)) in edges for pair in zip(path, path[1:]))
    assert stats['two_qubit_gates'] >= stats['logical_two_qubit_gates'] == 16  # 4 rings of 4
    estimates = backend_circuit(obs[pick]).numpy()
    assert np.abs(exact[pick]).min() > 0.2  # 12 standard errors of 4000 shots
    np.testing.assert_array_equal(np.sign(estimates), np.sign(exact[pick]))
    assert np.abs(estimates - exact[pick]).max() < 0.3
    again = BackendCircuit(actor.circuit, 'fake_torino', shots=4000, seed=1)(obs[pick])
    assert np.array_equal(again.numpy(), estimates)  # seeded


def test_unknown_backend_and_format_are_named(tmp_path, capsys) -> None:
    with pytest.raises(ConfigError, match="unknown backend 'fake_nowhere'.*fake_torino"):
        fake_backend('fake_nowhere')
    assert main(['export', '--policy', 'q_8_5_3x3', '--format', 'qasm2',
                 '--out', str(tmp_path)]) == 2
    assert "unknown format 'qasm2'" in capsys.readouterr().err
    assert main(['evaluate', '--policy', 'c_256_256_3x3', '--backend', 'fake_torino']) == 2
    assert '--backend applies to circuit actors' in capsys.readouterr().err


def test_bind_sets_every_input() -> None:
    from qrl_nav.models.qiskit_circuit import qiskit_circuit

    actor, _ = build_actor_critic('q_2_1', dtype=F64, generator=torch.Generator().manual_seed(1))
    bound = bind(qiskit_circuit(actor.circuit), np.arange(6, dtype=float))
    assert not bound.parameters


@pytest.mark.slow
def test_evaluate_on_a_fake_backend_reports_the_transpiled_circuit(capsys) -> None:
    assert main(['evaluate', '--policy', 'q_8_5_3x3', '--episodes', '1', '--backend',
                 'fake_torino', '--shots', '256', '--json']) == 0
    result = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert result['backend'] == 'fake_torino' and result['shots'] == 256
    assert result['transpiled']['two_qubit_gates'] >= 40
