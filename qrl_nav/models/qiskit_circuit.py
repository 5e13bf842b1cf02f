# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The circuit in Qiskit: export (OpenQASM 3, QPY) and a fake backend's noisy simulator.

Needs the ``hardware`` extra (``pip install -e '.[hardware]'``: qiskit, qiskit-aer,
qiskit-ibm-runtime); nothing else in the project imports this module at start-up.

:func:`qiskit_circuit` writes :func:`~qrl_nav.models.noisy.circuit_template`'s gates one to
one: wire j is Qiskit qubit j, the trained weights are numbers and the circuit's inputs a
``ParameterVector('x', f)``, encoding angles ``lambda * x[k]``; the measured qubits go to
classical bits 0, 1, ... in the order of ``circuit.measured``. Qiskit orders bits little
endian (qubit 0 least significant), so counts are read by classical bit, never by
position in a string alone (:func:`counts_to_array`).

:class:`BackendCircuit` runs it as a device would: transpiled once for a
``qiskit_ibm_runtime.fake_provider`` backend (its native gates, its coupling map, the CZ
ring routed onto it with SWAPs), then at every control step the features are bound and
Qiskit Aer samples ``shots`` bit strings under the backend's calibrated noise model
(gate errors, T1/T2 relaxation over each gate's duration, readout errors).
"""

import re

import numpy as np
import torch
from torch import nn

from qrl_nav.errors import ConfigError
from qrl_nav.models.noisy import circuit_template
from qrl_nav.models.sampled import expectations_from_counts

TRANSPILE_OPTIMIZATION_LEVEL = 3
"""Qiskit's heaviest preset: best layout and routing of the ring, done once per run."""

EXPORT_FORMATS = ('qasm3', 'qiskit')


def _qiskit():
    try:
        import qiskit
    except ImportError as error:
        raise ConfigError("this needs Qiskit: pip install -e '.[hardware]' (qiskit, "
                          f'qiskit-aer, qiskit-ibm-runtime); {error}') from None
    return qiskit


def qiskit_circuit(circuit, *, measure: bool = True, name: str = 'actor'):
    """
    Write the circuit as a Qiskit ``QuantumCircuit``, its inputs as parameters.

    :param circuit: a :class:`~qrl_nav.models.circuit.ReuploadingCircuit`
    :param measure: measure ``circuit.measured`` into classical bits 0, 1, ...
    :param name: the circuit's name
    :return: the circuit; ``circuit.parameters`` are ``x[0] .. x[f-1]``
    """
    qiskit = _qiskit()
    features = qiskit.circuit.ParameterVector('x', circuit.n_features)
    measured = tuple(circuit.measured)
    result = qiskit.QuantumCircuit(circuit.n_qubits, len(measured) if measure else 0,
                                   name=name)
    for operation in circuit_template(circuit):
        if operation.gate == 'CZ':
            result.cz(*operation.wires)
            continue
        angle = (operation.angle if operation.feature is None
                 else operation.angle * features[operation.feature])
        getattr(result, operation.gate.lower())(angle, operation.wires[0])
    if measure:
        result.measure(list(measured), list(range(len(measured))))
    return result


def bind(circuit_with_parameters, features: np.ndarray):
    """
    Bind one input to a circuit from :func:`qiskit_circuit` (transpiled or not).

    :param circuit_with_parameters: a ``QuantumCircuit`` whose parameters are ``x[k]``
    :param features: (f,) values
    :return: the bound circuit
    """
    by_index = {parameter.index: parameter for parameter in circuit_with_parameters.parameters}
    return circuit_with_parameters.assign_parameters(
        {parameter: float(features[index]) for index, parameter in by_index.items()})


def counts_to_array(counts: dict[str, int], n_bits: int) -> np.ndarray:
    """
    Qiskit counts -> counts per outcome, the first measured qubit most significant.

    :param counts: ``{'c_{m-1} ... c_1 c_0': count}`` (Qiskit's keys, bit 0 rightmost)
    :param n_bits: m, the measured qubits
    :return: (2**m,) outcome counts in :mod:`qrl_nav.models.noisy`'s order
    """
    array = np.zeros(2 ** n_bits)
    for key, count in counts.items():
        bits = key.replace(' ', '')[::-1]  # bits[i] = classical bit i = measured qubit i
        array[int(bits[:n_bits], 2)] += count
    return array


def export_text(circuit, export_format: str) -> tuple[str, bytes]:
    """
    Serialise the circuit in an export format: a file name suffix and its content.

    :param circuit: a ``QuantumCircuit`` from :func:`qiskit_circuit`
    :param export_format: one of :data:`EXPORT_FORMATS`: 'qasm3' (OpenQASM 3 text, the
        inputs as ``input float[64]``) or 'qiskit' (QPY, Qiskit's own circuit file)
    :return: (suffix, bytes)
    :raises ConfigError: for another format
    """
    qiskit = _qiskit()
    if export_format == 'qasm3':
        from qiskit import qasm3
        return '.qasm', qasm3.dumps(circuit).encode()
    if export_format == 'qiskit':
        import io

        buffer = io.BytesIO()
        qiskit.qpy.dump(circuit, buffer)
        return '.qpy', buffer.getvalue()
    raise ConfigError(f'--format: unknown format {export_format!r}; formats: '
                      f'{", ".join(EXPORT_FORMATS)}')


def fake_backend_names() -> list[str]:
    """Names of qiskit-ibm-runtime's fake backends, as ``--backend`` takes them."""
    _qiskit()
    from qiskit_ibm_runtime import fake_provider

    return sorted(_snake(name) for name in dir(fake_provider)
                  if name.startswith('Fake') and not name.startswith('FakeProvider')
                  and name != 'FakeFractionalBackend')


def _snake(class_name: str) -> str:
    """FakeTorino -> fake_torino, FakeAthensV2 -> fake_athens_v2."""
    return re.sub(r'(?<!^)(?=[A-Z])', '_', class_name).lower()


def fake_backend(name: str):
    """
    Return a qiskit-ibm-runtime fake backend (a calibrated snapshot of an IBM device).

    :param name: 'fake_torino', 'FakeTorino' or 'torino'
    :return: the backend
    :raises ConfigError: for an unknown name, listing the known ones
    """
    _qiskit()
    from qiskit_ibm_runtime import fake_provider

    wanted = name.lower().replace('_', '').removeprefix('fake')  # FakeTorino, fake_torino
    for class_name in dir(fake_provider):
        if class_name.startswith('Fake') and class_name[4:].lower() == wanted:
            return getattr(fake_provider, class_name)()
    raise ConfigError(f'--backend: unknown backend {name!r}; backends: '
                      f'{", ".join(fake_backend_names())}')


def two_qubit_gate_count(circuit) -> int:
    """Count the gates on two qubits (after routing: CZ or ECR, SWAPs decomposed)."""
    return sum(1 for instruction in circuit.data if len(instruction.qubits) == 2)


NON_GATES = ('measure', 'delay', 'reset', 'barrier', 'if_else', 'for_loop', 'while_loop',
             'switch_case', 'box')
"""Target operations that are not gates for the transpiler's basis."""


def two_qubit_gate_name(backend) -> str:
    """Return the backend's native two-qubit gate ('cz' on Heron, 'ecr' on Eagle)."""
    target = backend.target
    names = [name for name in target.operation_names if name not in NON_GATES
             and target.operation_from_name(name).num_qubits == 2]
    if not names:
        raise ConfigError(f'backend {backend.name} has no two-qubit gate')
    return 'cz' if 'cz' in names else names[0]


def best_path(backend, length: int) -> list[int]:
    """
    Find the simple path of ``length`` physical qubits with the least calibrated error.

    Score: the sum of the native two-qubit gate's error on the path's edges and of the
    readout errors of its qubits (the backend's calibration snapshot).

    :param backend: a fake backend
    :param length: qubits on the path (the circuit's q)
    :return: physical qubits in path order
    :raises ConfigError: where the device has no such path
    """
    target = backend.target
    gate = two_qubit_gate_name(backend)
    edge_error = {}
    for qubits, properties in target[gate].items():
        error = properties.error if properties is not None and properties.error else 0.0
        edge_error[frozenset(qubits)] = min(error, edge_error.get(frozenset(qubits), 1.0))
    neighbours: dict[int, set[int]] = {}
    for edge in edge_error:
        first, second = tuple(edge)
        neighbours.setdefault(first, set()).add(second)
        neighbours.setdefault(second, set()).add(first)

    def readout_error(qubit: int) -> float:
        properties = target['measure'].get((qubit,))
        return properties.error if properties is not None and properties.error else 0.0

    best, best_score = None, float('inf')

    def extend(path: list[int], score: float) -> None:
        nonlocal best, best_score
        if score >= best_score:
            return
        if len(path) == length:
            best, best_score = list(path), score
            return
        for qubit in sorted(neighbours.get(path[-1], ())):
            if qubit not in path:
                extend(path + [qubit], score + edge_error[frozenset((path[-1], qubit))]
                       + readout_error(qubit))

    for start in sorted(neighbours):
        extend([start], readout_error(start))
    if best is None:
        raise ConfigError(f'backend {backend.name} has no path of {length} connected qubits')
    return best


def path_noise_model(backend, path: list[int]):
    """
    Build the backend's noise model (Aer's ``from_backend``) on a path, renumbered.

    Built from Aer's own device-error functions, as ``NoiseModel.from_backend`` builds it
    (gate errors as depolarizing plus thermal relaxation over each gate's duration, and
    readout errors), keeping the path's qubits only: a run then carries 8 qubits' noise,
    not 133 (whose conversion took seconds per run).

    :param backend: a fake backend
    :param path: physical qubits; path[i] becomes qubit i
    :return: a ``qiskit_aer.noise.NoiseModel``
    """
    from qiskit_aer.noise import NoiseModel
    from qiskit_aer.noise.device import basic_device_gate_errors, basic_device_readout_errors

    index = {physical: virtual for virtual, physical in enumerate(path)}
    model = NoiseModel(basis_gates=[name for name in backend.target.operation_names
                                    if name not in NON_GATES])
    for name, qubits, error in basic_device_gate_errors(target=backend.target):
        if all(qubit in index for qubit in qubits):
            model.add_quantum_error(error, name, [index[qubit] for qubit in qubits])
    for qubits, error in basic_device_readout_errors(target=backend.target):
        if all(qubit in index for qubit in qubits):
            model.add_readout_error(error, [index[qubit] for qubit in qubits])
    return model


class BackendCircuit(nn.Module):
    """
    A circuit whose ``<Z>`` come from shots on a fake backend's noisy simulator.

    Placement: the circuit is routed onto the device's best-calibrated path of q physical
    qubits (:func:`best_path`, the coupling map reduced to it, the CZ ring closed through
    SWAPs) rather than anywhere on the chip: the run then touches q qubits only, so Aer
    holds its exact 2**q x 2**q density matrix (fast, no trajectories) and samples the
    shots from it, the backend's readout errors included.
    """

    def __init__(self, circuit: nn.Module, backend_name: str, *, shots: int,
                 seed: int = 0) -> None:
        """
        Transpile once for the backend and set up its simulator.

        :param circuit: a :class:`~qrl_nav.models.circuit.ReuploadingCircuit`
        :param backend_name: see :func:`fake_backend`
        :param shots: shots per control step
        :param seed: seed of the transpiler and of Aer's sampling
        """
        super().__init__()
        qiskit = _qiskit()
        from qiskit_aer import AerSimulator

        backend = fake_backend(backend_name)
        self.circuit, self.measured, self.shots = circuit, circuit.measured, shots
        self.generator = np.random.default_rng(seed)
        logical = qiskit_circuit(circuit)
        path = best_path(backend, circuit.n_qubits)
        basis = [name for name in backend.target.operation_names if name not in NON_GATES]
        routed = qiskit.transpile(logical, coupling_map=backend.coupling_map.reduce(path),
                                  basis_gates=basis, seed_transpiler=seed,
                                  optimization_level=TRANSPILE_OPTIMIZATION_LEVEL)
        # routed qubit i is physical qubit path[i]; the noise model follows that numbering
        self.transpiled = routed
        self.simulator = AerSimulator(noise_model=path_noise_model(backend, path),
                                      basis_gates=basis, method='density_matrix',
                                      max_parallel_threads=1)
        self.stats = {'backend': backend.name, 'physical_qubits': path,
                      'logical_depth': logical.depth(),
                      'logical_two_qubit_gates': two_qubit_gate_count(logical),
                      'depth': routed.depth(), 'two_qubit_gates': two_qubit_gate_count(routed)}

    @property
    def lambdas(self) -> torch.Tensor:
        """The circuit's encoding scales (the heads read their dtype)."""
        return self.circuit.lambdas

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """
        Shot estimates of ``<Z>`` of the measured qubits, one backend run per input.

        :param x: (B, f) circuit inputs
        :return: (B, m) in x's dtype
        """
        bound = [bind(self.transpiled, features) for features in x.detach().double().numpy()]
        seed = int(self.generator.integers(2 ** 31))  # a new draw per call, reproducible
        result = self.simulator.run(bound, shots=self.shots, seed_simulator=seed).result()
        rows = [expectations_from_counts(counts_to_array(result.get_counts(index),
                                                         len(self.measured)))
                for index in range(len(bound))]
        return torch.as_tensor(np.stack(rows), dtype=x.dtype)


def backend_actor(actor: nn.Module, backend_name: str, *, shots: int, seed: int = 0
                  ) -> nn.Module:
    """
    Copy a circuit actor, its circuit run on a fake backend (:class:`BackendCircuit`).

    :param actor: a quantum or hybrid actor
    :param backend_name: see :func:`fake_backend`
    :param shots: shots per control step
    :param seed: seed of the transpiler and of the sampling
    :return: the new actor; ``actor.circuit.stats`` holds depth and two-qubit gate counts
    """
    import copy

    wrapped = copy.deepcopy(actor)
    wrapped.circuit = BackendCircuit(wrapped.circuit, backend_name, shots=shots, seed=seed)
    return wrapped
