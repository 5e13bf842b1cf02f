# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's re-uploading circuit (section 4.1, Fig. 2): its parameters, options and layout.

On q qubits with L layers and f input features:

1. layer 0, which "has no data encoding part": RX, RY, RZ on every qubit (the initial
   block, the 3q of the weight count), then the CZ ring on the pairs (j, j + 1 mod q);
2. L re-uploading layers: encoding (qubit j embeds every feature, position k = 0..f-1
   holding feature ``x[(j + k) mod f]`` as the angle ``lambda[l, j, k] * x[...]``),
   variational block (RX, RY, RZ on every qubit), CZ ring;
3. Pauli-Z expectation values of the measured qubits.

Wire 0 is the most significant amplitude bit (PennyLane's order).

Options the paper's text leaves open or that changed, one name each (the zoo, configs and
policy files call them ``circuit_layer0`` and ``circuit_encoding``):

- ``layer0``: 'entangled' (default) is the reading above: "L layers, each with an angular
  data embedding block, a variational block ... and a CZ circular entanglement block. The
  first layer has no data encoding part", so layer 0 keeps its CZ ring. 'rotations' omits
  that ring: the initial block acts right before layer 1's encoding, the circuit this
  project ran before the Table 1 sweep (files without the option load as 'rotations').
- ``encoding``: the axis of encoding position k is ``encoding[k % len(encoding)]``. 'xyz'
  (default; the paper names no axis) rotates about X, Y, Z, X, ... so that neighbouring
  rotations never share an axis and collapse into one; 'x' is all RX, the "angular
  embedding" of PennyLane's AngleEmbedding and of the re-uploading circuits the paper
  builds on; 'y' and 'z' are all RY, all RZ.

Fused layers
------------
Between two CZ rings every qubit's rotations fuse into one single-qubit unitary: a fused
layer. There are ``n_fused`` = G = L + 1 of them with ``layer0='entangled'`` (the
initial block alone, then one per re-uploading layer) and G = L with 'rotations' (the
initial block joins layer 1's rotations). Before the first CZ ring the state is a product
state.

Light cone
----------
The CZ ring of the last layer is diagonal and commutes with Z, and a gate on a qubit that
the measured observable cannot reach cancels with its adjoint: in fused layer g (of G,
counted from 0) only qubits within ``G - 1 - g`` ring steps of a measured qubit matter, and
the simulators apply only those gates.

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

LAYER0_CHOICES = ('entangled', 'rotations')
DEFAULT_LAYER0 = 'entangled'
"""Layer 0 is RX, RY, RZ and the CZ ring, as every layer (module docstring)."""

ENCODING_CHOICES = ('xyz', 'x', 'y', 'z')
DEFAULT_ENCODING = 'xyz'
"""Encoding position k rotates about X, Y, Z, X, ... (k mod 3)."""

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
    Qubits whose gates in each fused layer can change the measured expectation values.

    :param n_qubits: q
    :param n_layers: G, the number of fused layers (gates between two CZ rings)
    :param measured: measured qubits
    :return: per fused layer g = 0..G-1 the set of qubits within ``G - 1 - g`` ring steps
    """
    cones = []
    for layer in range(n_layers):
        radius = min(n_layers - 1 - layer, n_qubits)
        cones.append({(qubit + step) % n_qubits for qubit in measured
                      for step in range(-radius, radius + 1)})
    return cones


def encoding_axes(encoding: str, n_features: int) -> tuple[str, ...]:
    """
    Rotation axis of each encoding position k: ``encoding[k % len(encoding)]``.

    :param encoding: one of :data:`ENCODING_CHOICES`
    :param n_features: f
    :return: f axes, each 'X', 'Y' or 'Z'
    """
    check_choice('encoding', encoding, ENCODING_CHOICES)
    return tuple(encoding[k % len(encoding)].upper() for k in range(n_features))


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    """
    Refuse a value that is not among the choices, naming both.

    :param name: the option's name
    :param value: its value
    :param choices: the allowed values
    :raises ValueError: for any other value
    """
    if value not in choices:
        raise ValueError(f'{name} must be one of {choices}, got {value!r}')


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
    ``initial_weights`` (q, 3) of layer 0, ``weights`` (L, q, 3) for RX, RY, RZ,
    ``lambdas`` (L, q, f) for the encoding position k of qubit j in layer l. The options
    ``layer0`` and ``encoding`` change the gates, never the parameters.
    """

    def __init__(self, n_qubits: int, n_layers: int, n_features: int,
                 measured: tuple[int, ...], *, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None, method: str | None = None,
                 block_size: int | None = None, use_light_cone: bool = True,
                 compile: bool = False, layer0: str = DEFAULT_LAYER0,
                 encoding: str = DEFAULT_ENCODING) -> None:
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
        :param layer0: one of :data:`LAYER0_CHOICES` (module docstring)
        :param encoding: one of :data:`ENCODING_CHOICES` (module docstring)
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
        check_choice('method', method, SIMULATION_METHODS)
        check_choice('layer0', layer0, LAYER0_CHOICES)
        self.layer0, self.encoding = layer0, encoding
        self.encoding_axes = encoding_axes(encoding, n_features)  # (f,) 'X', 'Y' or 'Z'
        self.n_fused = n_layers + (layer0 == 'entangled')  # fused layers (module docstring)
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
        self._cones = (light_cone(n_qubits, self.n_fused, self.measured) if use_light_cone
                       else [set(range(n_qubits))] * self.n_fused)
        self._schedule = block_schedule(n_qubits, self.block_size, self._cones)
        rows = n_qubits // 2
        self._halves = (rows, n_qubits - rows)
        # 'kernel' falls back to 'blocks' where it cannot be built: measure for 'blocks' then
        self._final_offset = self._schedule[1] if method != 'halves' else 0
        # int32 bit masks; past MAX_QUBITS the kernel refuses the circuit and 'blocks' runs
        cone_masks = ([sum(1 << qubit for qubit in cone) for cone in self._cones]
                      if n_qubits <= MAX_QUBITS else [0] * self.n_fused)
        self.register_buffer('kernel_cones', torch.tensor(cone_masks, dtype=torch.int32),
                             persistent=False)  # (G,) bit j: qubit j's gate is applied
        axes = ['XYZ'.index(axis) for axis in self.encoding_axes]  # the kernel's AXIS_X, ...
        self.register_buffer('kernel_axes', torch.tensor(axes, dtype=torch.int32),
                             persistent=False)  # (f,)
        self.register_buffer('kernel_measured', torch.tensor(self.measured, dtype=torch.int32),
                             persistent=False)
        positions = tuple((qubit - self._final_offset) % n_qubits for qubit in self.measured)
        self.register_buffer('measure_signs', z_signs(n_qubits, positions, dtype),
                             persistent=False)  # (2**q, m)

    def extra_repr(self) -> str:
        """Summarise the circuit's shape."""
        return (f'qubits={self.n_qubits}, layers={self.n_layers}, '
                f'features={self.n_features}, measured={self.measured}, method={self.method}, '
                f'layer0={self.layer0}, encoding={self.encoding}')

    def on_kernel(self) -> bool:
        """Return whether this circuit asks for the C kernel and fits its qubit limit."""
        return self.method == 'kernel' and self.n_qubits <= MAX_QUBITS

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
