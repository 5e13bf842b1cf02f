# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The circuit gate by gate under noise: an exact density-matrix simulation in complex128.

Why a density matrix: every channel here is a fixed completely positive map, so the state
after the circuit is one density matrix rho and the outcome distribution of the measured
qubits is exact (no trajectories, no sampling error to tell apart from shot noise). On 8
qubits rho has 2**16 entries (1 MiB), and one gate is one small matrix product on it.

State layout: ``rho`` of shape ``(2,) * 2q``, axes (row bit of wire 0, ..., row bit of
wire q-1, column bit of wire 0, ..., column bit of wire q-1); wire 0 is the most
significant bit (PennyLane's order). A channel ``rho -> sum_K K rho K^dagger`` on wires w
acts as its superoperator ``S = sum_K K (x) conj(K)`` on the axes (rows of w, columns of w)
(:func:`superoperator`, :func:`apply_superoperator`).

The gates (:func:`circuit_operations`) are the paper's circuit as
:mod:`qrl_nav.models.circuit` describes it, all of them (no light cone), in order: layer 0's
RX, RY, RZ per wire, its CZ ring where ``layer0='entangled'``, then per layer the f
encoding rotations of every wire, RX, RY, RZ, and the ring CZ(j, j + 1 mod q), j = 0..q-1.

Noise (:class:`NoiseModel`, ``--noise`` on the command line), where it acts:

- ``depolarizing:P`` after every CZ on its two wires, ``rho -> (1 - P) rho + P/15 sum
  P_a rho P_a`` over the 15 non-identity two-qubit Paulis, and with P/10 (or P1 of
  ``depolarizing:P/P1``) after every one-qubit rotation, ``(1 - p) rho + p/3 (X rho X +
  Y rho Y + Z rho Z)``: P is the probability of a Pauli error (PennyLane's
  ``DepolarizingChannel``; Qiskit's ``depolarizing_error`` takes ``P * 4**n / (4**n - 1)``);
- ``amplitude_damping:G`` and ``phase_damping:G`` after every gate on each wire it touches
  (Nielsen and Chuang's Kraus operators, PennyLane's ``AmplitudeDamping``, ``PhaseDamping``):
  the decay during one gate;
- ``readout:P`` flips each measured bit with probability P, independently (applied to
  the outcome distribution).

After one gate the channels act in the order depolarizing, amplitude damping, phase
damping. A wire's one-qubit gates and channels between two CZs compose into one 4x4
superoperator before they touch rho (exact: maps compose by matrix products).
"""

from dataclasses import dataclass
import itertools
import math
from typing import NamedTuple

import numpy as np
import torch

from qrl_nav.errors import ConfigError

NOISE_CHANNELS = ('depolarizing', 'amplitude_damping', 'phase_damping', 'readout')
"""The channel names ``--noise`` takes, each as ``name:strength``."""

ONE_QUBIT_DEPOLARIZING_FRACTION = 0.1
"""``depolarizing:P`` alone sets the one-qubit rate to P/10 (a one-qubit gate on a device is
about ten times better than a two-qubit one)."""

IDENTITY = np.eye(2, dtype=np.complex128)
PAULIS = (IDENTITY,
          np.array([[0, 1], [1, 0]], dtype=np.complex128),
          np.array([[0, -1j], [1j, 0]], dtype=np.complex128),
          np.array([[1, 0], [0, -1]], dtype=np.complex128))


class Operation(NamedTuple):
    """
    One gate: 'RX', 'RY', 'RZ' or 'CZ' (angle unused).

    An encoding rotation of a template (:func:`circuit_template`) has ``feature`` set: its
    angle is ``angle * x[feature]``, the trained lambda times an input feature.
    """

    gate: str
    wires: tuple[int, ...]
    angle: float = 0.0  # radians, or lambda where feature is set
    feature: int | None = None


@dataclass(frozen=True)
class NoiseModel:
    """Strengths of the channels of the module docstring, each in [0, 1] (0: absent)."""

    depolarizing_2q: float = 0.0  # Pauli error probability after every CZ
    depolarizing_1q: float = 0.0  # ... after every one-qubit rotation
    amplitude_damping: float = 0.0  # gamma after every gate, per wire it touches
    phase_damping: float = 0.0  # gamma after every gate, per wire it touches
    readout: float = 0.0  # bit-flip probability of each measured bit

    def describe(self) -> str:
        """Return the model in ``--noise`` syntax ('none' for no noise)."""
        parts = []
        if self.depolarizing_2q or self.depolarizing_1q:
            parts.append(f'depolarizing:{self.depolarizing_2q:g}/{self.depolarizing_1q:g}')
        parts += [f'{name}:{getattr(self, name):g}'
                  for name in ('amplitude_damping', 'phase_damping', 'readout')
                  if getattr(self, name)]
        return ','.join(parts) or 'none'


def _strength(channel: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f'--noise {channel}: strength {text!r} is not a number') from None
    if not 0.0 <= value <= 1.0:  # also refuses NaN
        raise ConfigError(f'--noise {channel}: strength {text} is outside [0, 1]')
    return value


def parse_noise(text: str) -> NoiseModel:
    """
    Parse ``--noise``, e.g. ``depolarizing:0.001,readout:0.02`` or ``depolarizing:1e-3/1e-5``.

    :param text: comma-separated ``name:strength`` items, names from :data:`NOISE_CHANNELS`
    :return: the noise model
    :raises ConfigError: for an unknown or repeated channel, a missing or bad strength, or
        a strength outside [0, 1]
    """
    values: dict[str, float] = {}
    for item in text.split(','):
        name, colon, strength = item.strip().partition(':')
        if name not in NOISE_CHANNELS:
            raise ConfigError(f'--noise: unknown channel {name!r} in {text!r}; channels: '
                              f'{", ".join(NOISE_CHANNELS)} (each as name:strength)')
        if not colon or not strength:
            raise ConfigError(f'--noise {name}: needs a strength, e.g. {name}:0.01')
        if name in values or (name == 'depolarizing' and 'depolarizing_2q' in values):
            raise ConfigError(f'--noise: channel {name!r} given twice in {text!r}')
        if name == 'depolarizing':
            two, slash, one = strength.partition('/')
            values['depolarizing_2q'] = _strength(name, two)
            values['depolarizing_1q'] = (_strength(name, one) if slash else
                                         values['depolarizing_2q']
                                         * ONE_QUBIT_DEPOLARIZING_FRACTION)
        else:
            values[name] = _strength(name, strength)
    return NoiseModel(**values)


def circuit_template(circuit) -> list[Operation]:
    """
    Every gate of a circuit in order (module docstring), the inputs left open.

    :param circuit: a :class:`~qrl_nav.models.circuit.ReuploadingCircuit`
    :return: the operations; encoding rotations carry their feature index
    """
    q, n_features = circuit.n_qubits, circuit.n_features
    initial = circuit.initial_weights.detach().double().numpy()  # (q, 3)
    weights = circuit.weights.detach().double().numpy()  # (L, q, 3)
    lambdas = circuit.lambdas.detach().double().numpy()  # (L, q, f)
    ring = [Operation('CZ', (wire, (wire + 1) % q)) for wire in range(q)]

    def rotations(angles: np.ndarray) -> list[Operation]:  # (q, 3) -> RX RY RZ per wire
        return [Operation('R' + axis, (wire,), float(angles[wire, index]))
                for wire in range(q) for index, axis in enumerate('XYZ')]

    operations = rotations(initial)
    if circuit.layer0 == 'entangled':
        operations += ring
    for layer in range(circuit.n_layers):
        operations += [Operation('R' + circuit.encoding_axes[k], (wire,),
                                 float(lambdas[layer, wire, k]), (wire + k) % n_features)
                       for wire in range(q) for k in range(n_features)]
        operations += rotations(weights[layer]) + ring
    return operations


def bind_features(template: list[Operation], features: np.ndarray) -> list[Operation]:
    """
    Set the inputs of a template: ``angle * x[feature]`` for every encoding rotation.

    :param template: from :func:`circuit_template`
    :param features: (f,) the circuit's input
    :return: operations with plain angles
    """
    features = np.asarray(features, dtype=np.float64)
    return [operation if operation.feature is None else
            Operation(operation.gate, operation.wires,
                      operation.angle * float(features[operation.feature]))
            for operation in template]


def circuit_operations(circuit, features: np.ndarray) -> list[Operation]:
    """
    Every gate of a circuit for one input, in order (module docstring).

    :param circuit: a :class:`~qrl_nav.models.circuit.ReuploadingCircuit`
    :param features: (f,) the circuit's input
    :return: the operations
    """
    return bind_features(circuit_template(circuit), features)


def rotation_matrix(gate: str, angle: float) -> np.ndarray:
    """
    Return the matrix of RX, RY or RZ, ``exp(-i angle P / 2)``.

    :param gate: 'RX', 'RY' or 'RZ'
    :param angle: radians
    :return: (2, 2) complex128
    """
    pauli = PAULIS['XYZ'.index(gate[1]) + 1]
    return math.cos(angle / 2) * IDENTITY - 1j * math.sin(angle / 2) * pauli


def superoperator(kraus: list[np.ndarray]) -> np.ndarray:
    """
    ``sum_K K (x) conj(K)``: the channel on vec(rho) with index (row bits, column bits).

    :param kraus: Kraus operators, each (d, d)
    :return: (d**2, d**2)
    """
    return sum(np.kron(operator, operator.conj()) for operator in kraus)


def depolarizing_kraus(probability: float, n_wires: int) -> list[np.ndarray]:
    """Kraus operators of the n-qubit depolarizing channel with Pauli error probability p."""
    paulis = [kron_all(combo) for combo in itertools.product(PAULIS, repeat=n_wires)]
    errors = len(paulis) - 1
    return ([math.sqrt(1 - probability) * paulis[0]]
            + [math.sqrt(probability / errors) * pauli for pauli in paulis[1:]])


def kron_all(operators: tuple[np.ndarray, ...]) -> np.ndarray:
    """Kronecker product of operators, the first most significant."""
    result = np.ones((1, 1), dtype=np.complex128)
    for operator in operators:
        result = np.kron(result, operator)
    return result


def amplitude_damping_kraus(gamma: float) -> list[np.ndarray]:
    """K0 = diag(1, sqrt(1 - g)), K1 = sqrt(g) |0><1| (Nielsen and Chuang 8.3.5)."""
    return [np.array([[1, 0], [0, math.sqrt(1 - gamma)]], dtype=np.complex128),
            np.array([[0, math.sqrt(gamma)], [0, 0]], dtype=np.complex128)]


def phase_damping_kraus(gamma: float) -> list[np.ndarray]:
    """K0 = diag(1, sqrt(1 - g)), K1 = sqrt(g) |1><1| (Nielsen and Chuang 8.3.6)."""
    return [np.array([[1, 0], [0, math.sqrt(1 - gamma)]], dtype=np.complex128),
            np.array([[0, 0], [0, math.sqrt(gamma)]], dtype=np.complex128)]


def damping_superoperator(noise: NoiseModel) -> np.ndarray:
    """Return the per-wire decay after a gate, amplitude then phase damping, (4, 4)."""
    return (superoperator(phase_damping_kraus(noise.phase_damping))
            @ superoperator(amplitude_damping_kraus(noise.amplitude_damping)))


def apply_superoperator(rho: torch.Tensor, operator: torch.Tensor,
                        wires: tuple[int, ...]) -> torch.Tensor:
    """
    Apply a superoperator to the given wires of a density matrix.

    Torch rather than numpy: torch's matrix product keeps to ``torch.set_num_threads``
    (evaluation's one thread), where numpy's BLAS threads fight a busy machine (10x slower).

    :param rho: ``(2,) * 2q`` complex128 (module docstring)
    :param operator: (4**n, 4**n) complex128 for n wires, index (row bits of wires, column
        bits)
    :param wires: the n wires, in the operator's order
    :return: ``(2,) * 2q``
    """
    q = rho.dim() // 2
    axes = [*wires, *(q + wire for wire in wires)]
    front = torch.movedim(rho, axes, list(range(len(axes))))  # (2,) * 2n + rest
    # (4**n, 2**(2q - 2n)) -> S @ -> back to (2,) * 2q
    updated = (operator @ front.reshape(4 ** len(wires), -1)).reshape(front.shape)
    return torch.movedim(updated, list(range(len(axes))), axes)


class ChannelSet(NamedTuple):
    """The superoperators a noise model puts after each kind of gate."""

    after_one_qubit: torch.Tensor  # (4, 4): depolarizing, then damping
    after_cz: torch.Tensor  # (16, 16): CZ, then two-qubit depolarizing
    damping: torch.Tensor  # (4, 4): per wire after a CZ


def channel_set(noise: NoiseModel | None) -> ChannelSet:
    """Build the superoperators of a noise model (None: no noise)."""
    noise = noise or NoiseModel()
    damping = damping_superoperator(noise)
    one = damping @ superoperator(depolarizing_kraus(noise.depolarizing_1q, 1))
    cz = np.diag([1, 1, 1, -1]).astype(np.complex128)
    two = superoperator(depolarizing_kraus(noise.depolarizing_2q, 2)) @ superoperator([cz])
    return ChannelSet(*(torch.from_numpy(operator) for operator in (one, two, damping)))


def final_density_matrix(operations: list[Operation], n_qubits: int,
                         noise: NoiseModel | None = None,
                         keep: tuple[int, ...] | None = None) -> np.ndarray:
    """
    Run operations from |0...0> under a noise model, exactly.

    :param operations: from :func:`circuit_operations`
    :param n_qubits: q
    :param noise: the noise model (None: noiseless)
    :param keep: wires whose pending one-qubit maps must be applied at the end (default
        all); the others' only change rho off the diagonal of what is measured
    :return: rho, ``(2,) * 2q`` complex128
    """
    channels = channel_set(noise)
    rho = torch.zeros((2,) * (2 * n_qubits), dtype=torch.complex128)
    rho[(0,) * (2 * n_qubits)] = 1.0
    pending = [torch.eye(4, dtype=torch.complex128) for _ in range(n_qubits)]
    for operation in operations:
        if operation.gate == 'CZ':
            for wire in operation.wires:
                rho = apply_superoperator(rho, pending[wire], (wire,))
                pending[wire] = channels.damping
            rho = apply_superoperator(rho, channels.after_cz, operation.wires)
        else:
            (wire,) = operation.wires
            gate = torch.from_numpy(
                superoperator([rotation_matrix(operation.gate, operation.angle)]))
            pending[wire] = channels.after_one_qubit @ gate @ pending[wire]
    for wire in range(n_qubits) if keep is None else keep:
        rho = apply_superoperator(rho, pending[wire], (wire,))
    return rho


def final_state(operations: list[Operation], n_qubits: int) -> torch.Tensor:
    """
    Run operations from |0...0> without noise: the state vector (the noiseless fast path).

    A wire's rotations between two CZs multiply into one 2x2 unitary first, as
    :func:`final_density_matrix` composes their superoperators.

    :param operations: from :func:`circuit_operations`
    :param n_qubits: q
    :return: psi, ``(2,) * q`` complex128, wire 0 the first axis
    """
    psi = torch.zeros((2,) * n_qubits, dtype=torch.complex128)
    psi[(0,) * n_qubits] = 1.0
    pending = [IDENTITY for _ in range(n_qubits)]
    cz = torch.tensor([[1.0, 1.0], [1.0, -1.0]], dtype=torch.complex128)  # (2, 2) signs

    def apply_pending(psi: torch.Tensor, wire: int) -> torch.Tensor:
        # (2,) * q -> (2, 2**(q-1)) with the wire in front -> U @ -> back
        front = torch.movedim(psi, wire, 0)
        updated = (torch.from_numpy(pending[wire]) @ front.reshape(2, -1)).reshape(front.shape)
        return torch.movedim(updated, 0, wire)

    for operation in operations:
        if operation.gate == 'CZ':
            first, second = operation.wires
            for wire in operation.wires:
                psi = apply_pending(psi, wire)
                pending[wire] = IDENTITY
            # (2,) * q -> wires first, second in front -> times the CZ signs -> back
            front = torch.movedim(psi, (first, second), (0, 1))
            psi = torch.movedim(front * cz.reshape((2, 2) + (1,) * (n_qubits - 2)),
                                (0, 1), (first, second))
        else:
            (wire,) = operation.wires
            pending[wire] = rotation_matrix(operation.gate, operation.angle) @ pending[wire]
    for wire in range(n_qubits):
        psi = apply_pending(psi, wire)
    return psi


def readout_matrix(probability: float, n_bits: int) -> np.ndarray:
    """
    Stochastic matrix of independent symmetric bit flips on n measured bits.

    :param probability: flip probability of each bit
    :param n_bits: number of measured bits
    :return: (2**n, 2**n), ``observed = M @ true`` on distributions (first bit most
        significant)
    """
    flip = np.array([[1 - probability, probability], [probability, 1 - probability]])
    return kron_all(tuple(flip for _ in range(n_bits))).real


def acts_during_circuit(noise: NoiseModel) -> bool:
    """Return whether a model has a channel that acts during the circuit (not readout only)."""
    return bool(noise.depolarizing_2q or noise.depolarizing_1q or noise.amplitude_damping
                or noise.phase_damping)


def outcome_distribution(circuit, features: np.ndarray,
                         noise: NoiseModel | None = None) -> np.ndarray:
    """
    Exact distribution of the measured qubits' bits, readout error included.

    :param circuit: a :class:`~qrl_nav.models.circuit.ReuploadingCircuit`
    :param features: (f,) the circuit's input
    :param noise: the noise model (None: noiseless)
    :return: (2**m,) probabilities of the bit strings of ``circuit.measured``, the first
        measured qubit most significant
    """
    q, measured = circuit.n_qubits, tuple(circuit.measured)
    operations = circuit_operations(circuit, features)
    if noise is None or not acts_during_circuit(noise):
        # |psi|**2 of (2,) * q: the noiseless state vector, exact and 2**q times smaller
        diagonal = final_state(operations, q).abs().square().numpy()
    else:
        rho = final_density_matrix(operations, q, noise, keep=measured)
        # diagonal of (2**q, 2**q) -> (2,) * q
        diagonal = rho.reshape(2 ** q, 2 ** q).diagonal().real.numpy().reshape((2,) * q)
    # summed over the wires not measured
    others = tuple(wire for wire in range(q) if wire not in measured)
    marginal = diagonal.sum(axis=others)  # axes: measured wires in increasing order
    order = np.argsort(np.argsort(measured))  # the measured order among increasing wires
    probabilities = np.transpose(marginal, order).reshape(-1)
    if noise is not None and noise.readout:
        probabilities = readout_matrix(noise.readout, len(measured)) @ probabilities
    return np.clip(probabilities, 0.0, None) / probabilities.sum()


def z_eigenvalues(n_bits: int) -> np.ndarray:
    """
    Pauli-Z eigenvalue of each bit of each outcome.

    :param n_bits: m
    :return: (2**m, m) entries +1 (bit 0) or -1 (bit 1), the first bit most significant
    """
    outcomes = np.arange(2 ** n_bits)
    return np.stack([1 - 2 * ((outcomes >> (n_bits - 1 - bit)) & 1)
                     for bit in range(n_bits)], axis=1).astype(np.float64)
