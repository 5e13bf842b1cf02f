# SPDX-License-Identifier: Apache-2.0
"""
The paper's re-uploading circuit (section 4.1, Fig. 2): its parameters, options and layout.

On q qubits with L layers and f input features:

1. initial variational block: RX, RY, RZ on every qubit;
2. L times: encoding (qubit j embeds every feature, position k = 0..f-1 holding feature
   ``x[(j + k) mod f]`` as the angle ``lambda[l, j, k] * x[...]`` about the axis
   ``ENCODING_AXES[k % 3]``, i.e. X, Y, Z, X, ... so that neighbouring rotations never
   share an axis and collapse), variational block (RX, RY, RZ on every qubit), CZ ring on
   the pairs (j, j + 1 mod q);
3. Pauli-Z expectation values of the measured qubits.

Wire 0 is the most significant amplitude bit (PennyLane's order).

Light cone
----------
The CZ ring of the last layer is diagonal and commutes with Z, and a gate on a qubit that
the measured observable cannot reach cancels with its adjoint: in layer l (of L, counted
from 0) only qubits within ``L - 1 - l`` ring steps of a measured qubit matter, and the
simulators apply only those gates.

Simulation
----------
:class:`ReuploadingCircuit` holds the parameters and runs one of
:data:`SIMULATION_METHODS`: the fused C kernel (:mod:`qrl_nav.models.kernel`, the default)
or the PyTorch simulator (:mod:`qrl_nav.models.torch_sim`), which is also the fallback
where the kernel cannot be built.
"""

import warnings

import torch
from torch import nn

from qrl_nav.models.kernel import MAX_QUBITS, KernelUnavailable, simulate_kernel
from qrl_nav.models.torch_sim import (
    MAX_HALF_QUBITS,
    block_schedule,
    default_block_size,
    simulate_torch,
)

ENCODING_AXES = ('X', 'Y', 'Z')
"""Rotation axis of encoding position k is ``ENCODING_AXES[k % 3]``."""

VARIATIONAL_AXES = ('X', 'Y', 'Z')
"""A variational block is RX, then RY, then RZ on each qubit."""


def cz_ring_signs(n_qubits: int, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """
    Diagonal of the CZ ring on the pairs (j, j + 1 mod q), in any cyclic qubit order.

    :param n_qubits: q >= 2 (for q = 2 the two CZ on the same pair cancel)
    :param dtype: result dtype
    :return: (2**q,) entries +1 or -1
    """
    if n_qubits < 2:
        raise ValueError(f'a CZ ring needs at least 2 qubits, got {n_qubits}')
    index = torch.arange(2 ** n_qubits)
    bits = [(index >> (n_qubits - 1 - position)) & 1 for position in range(n_qubits)]
    parity = torch.zeros_like(index)
    for position in range(n_qubits):
        parity = parity + bits[position] * bits[(position + 1) % n_qubits]
    return (1 - 2 * (parity % 2)).to(dtype)


def z_signs(n_qubits: int, positions: tuple[int, ...],
            dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """
    Eigenvalues of Pauli Z on the qubits at the given axis positions.

    :param n_qubits: q
    :param positions: axis positions (0 = most significant bit)
    :param dtype: result dtype
    :return: (2**q, len(positions)) entries +1 or -1
    """
    index = torch.arange(2 ** n_qubits)
    columns = [1 - 2 * ((index >> (n_qubits - 1 - position)) & 1) for position in positions]
    return torch.stack(columns, dim=1).to(dtype)


def light_cone(n_qubits: int, n_layers: int, measured: tuple[int, ...]) -> list[set[int]]:
    """
    Qubits whose gates in each layer can change the measured expectation values.

    :param n_qubits: q
    :param n_layers: L
    :param measured: measured qubits
    :return: per layer l = 0..L-1 the set of qubits within ``L - 1 - l`` ring steps
    """
    cones = []
    for layer in range(n_layers):
        radius = min(n_layers - 1 - layer, n_qubits)
        cones.append({(qubit + step) % n_qubits for qubit in measured
                      for step in range(-radius, radius + 1)})
    return cones


SIMULATION_METHODS = ('kernel', 'halves', 'blocks')
"""'kernel': the fused C kernel of :mod:`qrl_nav.models.kernel` (forward and adjoint
backward in one call each, samples in SIMD lanes; float32 and float64 on the CPU);
'halves': the state as a matrix between two qubit halves, gates as one batched matrix
product per half and layer, no transposes (q <= MAX_HALF_QUBITS * 2); 'blocks': dense
blocks of ``block_size`` qubits rolled through the axes (any q), torch operations only."""

DEFAULT_METHOD = 'kernel'
"""The fastest by far (``qrl-nav bench``); where it cannot be built (no C compiler), the
circuit warns once and runs 'blocks', which was measured faster than 'halves' for q_4_3
and q_8_5, eager and compiled (building the 2**(q/2) x 2**(q/2) half gates costs more than
the transposes it saves)."""

FALLBACK_METHOD = 'blocks'


class ReuploadingCircuit(nn.Module):
    """
    The horizontally shifting re-uploading ansatz; ``forward(x) -> <Z>`` of measured qubits.

    Parameters (all N(0, 1) at initialisation, as the paper's weight initialisation):
    ``initial_weights`` (q, 3), ``weights`` (L, q, 3) for RX, RY, RZ, ``lambdas`` (L, q, f)
    for the encoding position k of qubit j in layer l.
    """

    def __init__(self, n_qubits: int, n_layers: int, n_features: int,
                 measured: tuple[int, ...], *, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None, method: str | None = None,
                 block_size: int | None = None, use_light_cone: bool = True,
                 compile: bool = False) -> None:
        """
        Create the circuit parameters.

        :param n_qubits: q >= 2
        :param n_layers: L >= 1
        :param n_features: f >= 1, the input size
        :param measured: qubits whose <Z> are returned, in this order
        :param dtype: parameter dtype (float64 for tests against PennyLane)
        :param generator: random source of the N(0, 1) initialisation
        :param method: one of :data:`SIMULATION_METHODS` (default :data:`DEFAULT_METHOD`)
        :param block_size: qubits per dense block of 'blocks' (default
            :func:`~qrl_nav.models.torch_sim.default_block_size`)
        :param use_light_cone: skip gates that cannot reach the measured qubits
        :param compile: run the simulation through ``torch.compile`` (seconds to minutes of
            warm-up per input shape and grad mode, then several times faster)
        """
        super().__init__()
        if n_qubits < 2:
            raise ValueError(f'the circuit needs at least 2 qubits, got {n_qubits}')
        if n_layers < 1:
            raise ValueError(f'the circuit needs at least 1 layer, got {n_layers}')
        if n_features < 1:
            raise ValueError(f'the circuit needs at least 1 feature, got {n_features}')
        bad = [qubit for qubit in measured if not 0 <= qubit < n_qubits]
        if bad or not measured:
            raise ValueError(f'measured qubits {measured} must be in 0..{n_qubits - 1}')
        self.n_qubits, self.n_layers, self.n_features = n_qubits, n_layers, n_features
        self.measured = tuple(measured)
        if method is None:
            method = DEFAULT_METHOD
        if method not in SIMULATION_METHODS:
            raise ValueError(f'method must be one of {SIMULATION_METHODS}, got {method!r}')
        if method == 'halves' and n_qubits > 2 * MAX_HALF_QUBITS:
            raise ValueError(f"method 'halves' handles up to {2 * MAX_HALF_QUBITS} qubits, "
                             f'got {n_qubits}')
        self.method = method
        self.block_size = block_size or default_block_size(n_qubits)
        if n_qubits % self.block_size:
            raise ValueError(f'block_size {self.block_size} does not divide {n_qubits} qubits')
        self.use_light_cone = use_light_cone
        self.compile = compile

        def normal(*shape: int) -> nn.Parameter:
            values = torch.empty(*shape, dtype=dtype)
            nn.init.normal_(values, 0.0, 1.0, generator=generator)
            return nn.Parameter(values)

        self.initial_weights = normal(n_qubits, len(VARIATIONAL_AXES))
        self.weights = normal(n_layers, n_qubits, len(VARIATIONAL_AXES))
        self.lambdas = normal(n_layers, n_qubits, n_features)

        self.register_buffer('cz_signs', cz_ring_signs(n_qubits, dtype),
                             persistent=False)  # (2**q,)
        self._cones = (light_cone(n_qubits, n_layers, self.measured) if use_light_cone
                       else [set(range(n_qubits))] * n_layers)
        self._schedule = block_schedule(n_qubits, self.block_size, self._cones)
        rows = n_qubits // 2
        self._halves = (rows, n_qubits - rows)
        # 'kernel' falls back to 'blocks' where it cannot be built: measure for 'blocks' then
        self._final_offset = self._schedule[1] if method != 'halves' else 0
        # int32 bit masks; past MAX_QUBITS the kernel refuses the circuit and 'blocks' runs
        cone_masks = ([sum(1 << qubit for qubit in cone) for cone in self._cones]
                      if n_qubits <= MAX_QUBITS else [0] * n_layers)
        self.register_buffer('kernel_cones', torch.tensor(cone_masks, dtype=torch.int32),
                             persistent=False)  # (L,) bit j: qubit j's gate is applied
        self.register_buffer('kernel_measured', torch.tensor(self.measured, dtype=torch.int32),
                             persistent=False)
        positions = tuple((qubit - self._final_offset) % n_qubits for qubit in self.measured)
        self.register_buffer('measure_signs', z_signs(n_qubits, positions, dtype),
                             persistent=False)  # (2**q, m)

    def extra_repr(self) -> str:
        """Summarise the circuit's shape."""
        return (f'qubits={self.n_qubits}, layers={self.n_layers}, '
                f'features={self.n_features}, measured={self.measured}, method={self.method}')

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """
        Return the expectation values <Z> of the measured qubits.

        :param x: (B, f) input features
        :return: (B, len(measured))
        """
        if x.dim() != 2 or x.shape[1] != self.n_features:
            raise ValueError(f'expected input of shape (batch, {self.n_features}), '
                             f'got {tuple(x.shape)}')
        method = self.method
        if method == 'kernel':
            try:
                return simulate_kernel(self, x)
            except KernelUnavailable as error:
                _warn_kernel_unavailable(error)
                method = FALLBACK_METHOD  # compiled too where `compile` asks for it
        return simulate_torch(self, x, method)


_KERNEL_WARNED: list[str] = []
"""Set once a circuit fell back from the kernel in this process (warn once)."""


def _warn_kernel_unavailable(error: Exception) -> None:
    """Warn once per process that circuits run the torch simulator instead of the kernel."""
    if not _KERNEL_WARNED:
        _KERNEL_WARNED.append(str(error))
        warnings.warn(f'circuit kernel unavailable, simulating with {FALLBACK_METHOD!r} '
                      f'(several times slower): {error}', RuntimeWarning, stacklevel=3)


def circuit_weight_count(n_qubits: int, n_layers: int, n_features: int,
                         n_outputs: int) -> int:
    """
    Count weights by the paper's formula ``3q + 3Lq + fLq + outputs`` (a cross-check).

    :param n_qubits: q
    :param n_layers: L
    :param n_features: f
    :param n_outputs: output scaling weights
    :return: number of trainable weights
    """
    return 3 * n_qubits + 3 * n_layers * n_qubits + n_features * n_layers * n_qubits + n_outputs
