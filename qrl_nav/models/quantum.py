# SPDX-License-Identifier: Apache-2.0
"""
Batched state-vector simulator of the paper's re-uploading circuit, in real arithmetic.

The circuit (paper section 4.1, Fig. 2) on q qubits with L layers and f input features:

1. initial variational block: RX, RY, RZ on every qubit;
2. L times: encoding (qubit j embeds every feature, position k = 0..f-1 holding feature
   ``x[(j + k) mod f]`` as the angle ``lambda[l, j, k] * x[...]`` about the axis
   ``ENCODING_AXES[k % 3]``, i.e. X, Y, Z, X, ... so that neighbouring rotations never
   share an axis and collapse), variational block (RX, RY, RZ on every qubit), CZ ring on
   the pairs (j, j + 1 mod q);
3. Pauli-Z expectation values of the measured qubits.

Single-qubit unitaries
----------------------
Every rotation is in SU(2) and so is every product of them, so one qubit's gates of one
layer fuse into a single unit quaternion ``a = (a0, a1, a2, a3)`` on the last axis:
``U = a0 I - i (a1 X + a2 Y + a3 Z)``. ``RX(t)`` is ``(cos t/2, sin t/2, 0, 0)``. Products
are bilinear in the components, so all of them run on real tensors, batched over
(sample, layer, qubit).

State layout
------------
A state of q qubits for a batch of B inputs is one real tensor of shape ``(B, 2, 2**q)``:
axis 1 is the real (0) and imaginary (1) part, axis 2 the amplitudes, whose index bits are
the qubits in the current axis order, most significant first. Gates act on dense blocks
of ``block_size`` neighbouring qubits: the block is brought to the most significant bits,
multiplied with one batched real matrix product, and rolled to the least significant bits
(so the next block is in front). The simulator tracks that cyclic rotation as an
``offset``: the axis order is (offset, offset + 1, ..., q - 1, 0, ..., offset - 1), and
``offset = 0`` is PennyLane's wire order (wire 0 most significant). The CZ ring is
invariant under cyclic relabelling of the qubits, so its sign vector needs no offset.

Light cone
----------
The CZ ring of the last layer is diagonal and commutes with Z, and a gate on a qubit that
the measured observable cannot reach cancels with its adjoint: in layer l (of L, counted
from 0) only qubits within ``L - 1 - l`` ring steps of a measured qubit matter, and the
simulator applies only the blocks that contain one. Before the first CZ ring the state is
a product state, built directly from the per-qubit columns ``U |0>``.
"""

import torch
from torch import nn

ENCODING_AXES = ('X', 'Y', 'Z')
"""Rotation axis of encoding position k is ``ENCODING_AXES[k % 3]``."""

VARIATIONAL_AXES = ('X', 'Y', 'Z')
"""A variational block is RX, then RY, then RZ on each qubit."""

QUATERNION_SIZE = 4
REAL, IMAG = 0, 1
AXIS_INDEX = {'X': 1, 'Y': 2, 'Z': 3}
"""Position of each Pauli axis in a quaternion (component 0 is the identity)."""


def _quaternion_structure() -> torch.Tensor:
    """
    Table ``T`` of the quaternion product, ``(p q)_i = sum_jk T[j, k, i] p_j q_k``.

    ``U_p U_q = (p0 q0 - p.q) I - i (p0 q + q0 p + p x q).sigma`` for the convention above.

    :return: float64 tensor of shape (4, 4, 4)
    """
    table = torch.zeros(QUATERNION_SIZE, QUATERNION_SIZE, QUATERNION_SIZE,
                        dtype=torch.float64)
    table[0, 0, 0] = 1.0
    for axis in (1, 2, 3):
        table[axis, axis, 0] = -1.0  # - p . q
        table[0, axis, axis] = 1.0  # p0 q
        table[axis, 0, axis] = 1.0  # q0 p
    for first, second, third in ((1, 2, 3), (2, 3, 1), (3, 1, 2)):
        table[first, second, third] = 1.0  # p x q
        table[second, first, third] = -1.0
    return table


def _matrix_map() -> torch.Tensor:
    """
    Linear map from a quaternion to its 2x2 matrix, split into real and imaginary parts.

    ``U = [[a0 - i a3, -a2 - i a1], [a2 - i a1, a0 + i a3]]``.

    :return: float64 tensor of shape (4, 2, 2, 2) indexed (component, part, row, column)
    """
    table = torch.zeros(QUATERNION_SIZE, 2, 2, 2, dtype=torch.float64)
    table[0, REAL, 0, 0] = table[0, REAL, 1, 1] = 1.0
    table[2, REAL, 0, 1] = -1.0
    table[2, REAL, 1, 0] = 1.0
    table[3, IMAG, 0, 0] = -1.0
    table[3, IMAG, 1, 1] = 1.0
    table[1, IMAG, 0, 1] = table[1, IMAG, 1, 0] = -1.0
    return table


def _complex_product_table() -> torch.Tensor:
    """
    Parts of a product of two complex numbers: ``(x y)_z = sum S[x, y, z] x_parts y_parts``.

    :return: float64 tensor of shape (2, 2, 2) indexed (part of x, part of y, part of x y)
    """
    table = torch.zeros(2, 2, 2, dtype=torch.float64)
    table[REAL, REAL, REAL] = 1.0
    table[IMAG, IMAG, REAL] = -1.0
    table[REAL, IMAG, IMAG] = table[IMAG, REAL, IMAG] = 1.0
    return table


def _real_representation_table() -> torch.Tensor:
    """
    Embedding of a complex matrix ``A + iB`` as the real matrix ``[[A, -B], [B, A]]``.

    :return: float64 tensor of shape (2, 2, 2) indexed (part of the input, output row part,
        output column part)
    """
    table = torch.zeros(2, 2, 2, dtype=torch.float64)
    table[REAL, REAL, REAL] = table[REAL, IMAG, IMAG] = 1.0
    table[IMAG, REAL, IMAG] = -1.0
    table[IMAG, IMAG, REAL] = 1.0
    return table


def axes_one_hot(axes: tuple[str, ...]) -> torch.Tensor:
    """
    Quaternion directions of a sequence of rotation axes.

    :param axes: one of 'X', 'Y', 'Z' per rotation
    :return: float64 tensor of shape (len(axes), 4) with a one at each axis' component
    """
    table = torch.zeros(len(axes), QUATERNION_SIZE, dtype=torch.float64)
    for position, axis in enumerate(axes):
        if axis not in AXIS_INDEX:
            raise ValueError(f'rotation axis must be one of {sorted(AXIS_INDEX)}, got {axis!r}')
        table[position, AXIS_INDEX[axis]] = 1.0
    return table


def rotation_quaternions(angles: torch.Tensor, directions: torch.Tensor) -> torch.Tensor:
    """
    Quaternions of rotations ``exp(-i angle/2 sigma_axis)``.

    :param angles: (..., n) rotation angles (rad)
    :param directions: (n, 4) from :func:`axes_one_hot`
    :return: (..., n, 4) unit quaternions
    """
    half = 0.5 * angles
    identity = torch.zeros_like(directions)
    identity[:, 0] = 1.0
    # (..., n, 1) * (n, 4) -> (..., n, 4)
    return torch.cos(half).unsqueeze(-1) * identity + torch.sin(half).unsqueeze(-1) * directions


def quaternion_multiply(left: torch.Tensor, right: torch.Tensor,
                        structure: torch.Tensor) -> torch.Tensor:
    """
    Quaternion of the matrix product ``U_left U_right`` (``right`` acts first).

    :param left: (..., 4)
    :param right: (..., 4), broadcastable against ``left``
    :param structure: (4, 4, 4) from :func:`_quaternion_structure`, in the dtype of the inputs
    :return: (..., 4)
    """
    # (..., 4, 1) * (..., 1, 4) -> (..., 4, 4) -> (..., 16)
    outer = (left.unsqueeze(-1) * right.unsqueeze(-2)).flatten(-2)
    # (..., 16) @ (16, 4) -> (..., 4)
    return outer @ structure.reshape(QUATERNION_SIZE * QUATERNION_SIZE, QUATERNION_SIZE)


def chain_product(quaternions: torch.Tensor, structure: torch.Tensor) -> torch.Tensor:
    """
    Product ``R_{n-1} ... R_1 R_0`` of a sequence of quaternions (``R_0`` acts first).

    Pairs are multiplied level by level, so n rotations cost ceil(log2 n) batched products.

    :param quaternions: (..., n, 4)
    :param structure: (4, 4, 4) quaternion product table
    :return: (..., 4)
    """
    while quaternions.shape[-2] > 1:
        count = quaternions.shape[-2]
        pairs = count // 2
        # (..., n, 4) -> (..., n // 2, 4): R_{2i+1} R_{2i}
        merged = quaternion_multiply(quaternions[..., 1:2 * pairs:2, :],
                                     quaternions[..., 0:2 * pairs:2, :], structure)
        if count % 2:
            # the unpaired last rotation acts last: keep it at the end of the sequence
            merged = torch.cat([merged, quaternions[..., -1:, :]], dim=-2)
        quaternions = merged
    return quaternions.squeeze(-2)


def quaternion_to_matrix(quaternions: torch.Tensor, matrix_map: torch.Tensor) -> torch.Tensor:
    """
    2x2 unitaries of quaternions, as real and imaginary parts.

    :param quaternions: (..., 4)
    :param matrix_map: (4, 2, 2, 2) from :func:`_matrix_map`
    :return: (..., 2, 2, 2) indexed (part, row, column)
    """
    # (..., 4) @ (4, 8) -> (..., 8) -> (..., 2, 2, 2)
    flat = quaternions @ matrix_map.reshape(QUATERNION_SIZE, 8)
    return flat.unflatten(-1, (2, 2, 2))


def complex_kron(first: torch.Tensor, second: torch.Tensor,
                 product_table: torch.Tensor) -> torch.Tensor:
    """
    Kronecker product of complex matrices held as (part, row, column) real tensors.

    :param first: (..., 2, m, m), the more significant factor
    :param second: (..., 2, n, n)
    :param product_table: (2, 2, 2) from :func:`_complex_product_table`
    :return: (..., 2, m n, m n)
    """
    rows, cols = first.shape[-2] * second.shape[-2], first.shape[-1] * second.shape[-1]
    # (..., 2, m, m) x (..., 2, n, n) -> (..., 2, m, n, m, n) -> (..., 2, m n, m n)
    kron = torch.einsum('xyz,...xac,...ybd->...zabcd', product_table, first, second)
    return kron.reshape(*kron.shape[:-4], rows, cols)


def real_representation(matrix: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """
    Real matrix ``[[A, -B], [B, A]]`` acting on stacked (real, imaginary) vectors.

    :param matrix: (..., 2, d, d) complex matrix ``A + iB`` as (part, row, column)
    :param table: (2, 2, 2) from :func:`_real_representation_table`
    :return: (..., 2 d, 2 d), rows and columns indexed (part, amplitude)
    """
    size = 2 * matrix.shape[-1]
    # (..., 2, d, d) -> (..., 2 [row part], d, 2 [column part], d) -> (..., 2d, 2d)
    embedded = torch.einsum('zpq,...zrc->...prqc', table, matrix)
    return embedded.reshape(*embedded.shape[:-4], size, size)


def product_state(columns: torch.Tensor, product_table: torch.Tensor) -> torch.Tensor:
    """
    State of independent qubits from their single-qubit vectors.

    :param columns: (B, q, 2, 2) per qubit the vector ``U |0>`` as (part, amplitude)
    :param product_table: (2, 2, 2) from :func:`_complex_product_table`
    :return: (B, 2, 2**q) with qubit 0 most significant
    """
    state = columns[:, 0]  # (B, 2, 2)
    for qubit in range(1, columns.shape[1]):
        # (B, 2, n) x (B, 2, 2) -> (B, 2, n, 2) -> (B, 2, 2 n)
        state = torch.einsum('xyz,bxi,byj->bzij', product_table, state,
                             columns[:, qubit]).flatten(2)
    return state


def roll_qubits(state: torch.Tensor, shift: int, n_qubits: int) -> torch.Tensor:
    """
    Rotate the qubit axes so that the qubit at position ``shift`` becomes the first.

    :param state: (B, 2, 2**q)
    :param shift: number of leading qubit axes moved to the end, 0 <= shift < q
    :param n_qubits: q
    :return: (B, 2, 2**q)
    """
    if shift == 0:
        return state
    batch = state.shape[0]
    # (B, 2, 2**s, 2**(q-s)) -> (B, 2, 2**(q-s), 2**s) -> (B, 2, 2**q)
    blocks = state.reshape(batch, 2, 2 ** shift, 2 ** (n_qubits - shift))
    return blocks.transpose(2, 3).reshape(batch, 2, 2 ** n_qubits)


def apply_block(state: torch.Tensor, matrix: torch.Tensor, block_size: int) -> torch.Tensor:
    """
    Apply a per-sample gate to the leading ``block_size`` qubits and roll them to the end.

    :param state: (B, 2, 2**q)
    :param matrix: (B, 2 d, 2 d) real representation of the gate, d = 2**block_size
    :param block_size: number of qubits the gate acts on
    :return: (B, 2, 2**q) with the block's qubits now least significant
    """
    batch, _, size = state.shape
    dim = 2 ** block_size
    rest = size // dim
    # (B, 2, d, rest) -> (B, 2 d, rest): rows (part, block amplitude)
    stacked = state.reshape(batch, 2 * dim, rest)
    # (B, 2d, 2d) @ (B, 2d, rest) -> (B, 2d, rest) -> (B, 2, d, rest)
    updated = torch.bmm(matrix, stacked).reshape(batch, 2, dim, rest)
    # (B, 2, d, rest) -> (B, 2, rest, d) -> (B, 2, 2**q)
    return updated.transpose(2, 3).reshape(batch, 2, size)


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


def default_block_size(n_qubits: int) -> int:
    """
    Qubits per dense block: 4 from 12 qubits, 2 below, 1 where they do not divide q.

    :param n_qubits: q
    :return: a divisor of q
    """
    for size in ((4, 2) if n_qubits >= 12 else (2,)):
        if n_qubits % size == 0:
            return size
    return 1


class ReuploadingCircuit(nn.Module):
    """
    The horizontally shifting re-uploading ansatz; ``forward(x) -> <Z>`` of measured qubits.

    Parameters (all N(0, 1) at initialisation, as the paper's weight initialisation):
    ``initial_weights`` (q, 3), ``weights`` (L, q, 3) for RX, RY, RZ, ``lambdas`` (L, q, f)
    for the encoding position k of qubit j in layer l.
    """

    def __init__(self, n_qubits: int, n_layers: int, n_features: int,
                 measured: tuple[int, ...], *, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None, block_size: int | None = None,
                 use_light_cone: bool = True) -> None:
        """
        Create the circuit parameters.

        :param n_qubits: q >= 2
        :param n_layers: L >= 1
        :param n_features: f >= 1, the input size
        :param measured: qubits whose <Z> are returned, in this order
        :param dtype: parameter dtype (float64 for tests against PennyLane)
        :param generator: random source of the N(0, 1) initialisation
        :param block_size: qubits per dense block (default :func:`default_block_size`)
        :param use_light_cone: skip gates that cannot reach the measured qubits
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
        self.block_size = block_size or default_block_size(n_qubits)
        if n_qubits % self.block_size:
            raise ValueError(f'block_size {self.block_size} does not divide {n_qubits} qubits')
        self.use_light_cone = use_light_cone

        def normal(*shape: int) -> nn.Parameter:
            values = torch.empty(*shape, dtype=dtype)
            nn.init.normal_(values, 0.0, 1.0, generator=generator)
            return nn.Parameter(values)

        self.initial_weights = normal(n_qubits, len(VARIATIONAL_AXES))
        self.weights = normal(n_layers, n_qubits, len(VARIATIONAL_AXES))
        self.lambdas = normal(n_layers, n_qubits, n_features)

        encoding_axes = tuple(ENCODING_AXES[k % len(ENCODING_AXES)] for k in range(n_features))
        shifts = [[(qubit + k) % n_features for k in range(n_features)]
                  for qubit in range(n_qubits)]
        constants = {
            'feature_index': torch.tensor(shifts, dtype=torch.long),  # (q, f)
            'encoding_directions': axes_one_hot(encoding_axes).to(dtype),  # (f, 4)
            'variational_directions': axes_one_hot(VARIATIONAL_AXES).to(dtype),  # (3, 4)
            'quaternion_table': _quaternion_structure().to(dtype),
            'matrix_map': _matrix_map().to(dtype),
            'complex_table': _complex_product_table().to(dtype),
            'real_table': _real_representation_table().to(dtype),
            'cz_signs': cz_ring_signs(n_qubits, dtype),
        }
        for name, value in constants.items():
            self.register_buffer(name, value, persistent=False)
        self._schedule = self._build_schedule()

    def extra_repr(self) -> str:
        """Summarise the circuit's shape."""
        return (f'qubits={self.n_qubits}, layers={self.n_layers}, '
                f'features={self.n_features}, measured={self.measured}')

    def _build_schedule(self) -> tuple[list[list[int]], int]:
        """
        Blocks to apply per layer 1..L-1 (in cyclic order) and the final axis offset.

        :return: (blocks per layer, offset of the axis order after the last layer)
        """
        block, count = self.block_size, self.n_qubits // self.block_size
        cones = (light_cone(self.n_qubits, self.n_layers, self.measured)
                 if self.use_light_cone else [set(range(self.n_qubits))] * self.n_layers)
        offset, schedule = 0, []
        for layer in range(1, self.n_layers):
            active = {qubit // block for qubit in cones[layer]}
            start = offset // block
            order = [(start + step) % count for step in range(count)
                     if (start + step) % count in active]
            schedule.append(order)
            if order:
                offset = (order[-1] + 1) * block % self.n_qubits
        return schedule, offset

    def layer_quaternions(self, x: torch.Tensor) -> torch.Tensor:
        """
        One fused unitary per sample, layer and qubit (initial block folded into layer 0).

        :param x: (B, f) input features
        :return: (B, L, q, 4)
        """
        table = self.quaternion_table
        # (B, f)[:, (q, f)] -> (B, q, f) -> (B, 1, q, f) * (L, q, f) -> (B, L, q, f)
        angles = x[:, self.feature_index].unsqueeze(1) * self.lambdas
        encoding = chain_product(rotation_quaternions(angles, self.encoding_directions), table)
        variational = chain_product(
            rotation_quaternions(self.weights, self.variational_directions), table)  # (L, q, 4)
        initial = chain_product(
            rotation_quaternions(self.initial_weights, self.variational_directions),
            table)  # (q, 4)
        layers = quaternion_multiply(variational, encoding, table)  # (B, L, q, 4)
        first = quaternion_multiply(layers[:, 0], initial, table)  # (B, q, 4)
        return torch.cat([first.unsqueeze(1), layers[:, 1:]], dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """
        Return the expectation values <Z> of the measured qubits.

        :param x: (B, f) input features
        :return: (B, len(measured))
        """
        if x.dim() != 2 or x.shape[1] != self.n_features:
            raise ValueError(f'expected input of shape (batch, {self.n_features}), '
                             f'got {tuple(x.shape)}')
        return simulate(self, x)


def simulate(circuit: ReuploadingCircuit, x: torch.Tensor) -> torch.Tensor:
    """
    Run the circuit on a batch: fused layer unitaries, product state, blocks, CZ ring, <Z>.

    :param circuit: the circuit and its parameters
    :param x: (B, f) input features
    :return: (B, len(measured)) expectation values
    """
    q, block = circuit.n_qubits, circuit.block_size
    quaternions = circuit.layer_quaternions(x)  # (B, L, q, 4)
    matrices = quaternion_to_matrix(quaternions, circuit.matrix_map)  # (B, L, q, 2, 2, 2)
    # first column U|0> of each layer-0 unitary: (B, q, 2 [part], 2 [amplitude])
    state = product_state(matrices[:, 0, :, :, :, 0], circuit.complex_table)
    schedule, final_offset = circuit._schedule
    if circuit.n_layers > 1:
        state = state * circuit.cz_signs
        blocks = matrices[:, 1:]  # (B, L-1, q, 2, 2, 2)
        if block > 1:
            # (B, L-1, q, ...) -> (B, L-1, q / k, k, ...): group neighbouring qubits
            grouped = blocks.unflatten(2, (q // block, block))
            kron = grouped[:, :, :, 0]
            for member in range(1, block):
                kron = complex_kron(kron, grouped[:, :, :, member], circuit.complex_table)
            blocks = kron  # (B, L-1, q / k, 2, 2**k, 2**k)
        real_blocks = real_representation(blocks, circuit.real_table)  # (B, L-1, q/k, 2d, 2d)
        offset = 0
        for layer, order in enumerate(schedule):
            for index in order:
                state = roll_qubits(state, (index * block - offset) % q, q)
                state = apply_block(state, real_blocks[:, layer, index], block)
                offset = (index + 1) * block % q
            if layer < len(schedule) - 1:
                state = state * circuit.cz_signs
        assert offset == final_offset
    positions = tuple((qubit - final_offset) % q for qubit in circuit.measured)
    signs = z_signs(q, positions, x.dtype).to(x.device)  # (2**q, m)
    probabilities = (state * state).sum(dim=1)  # (B, 2, 2**q) -> (B, 2**q)
    return probabilities @ signs


class QuantumActor(nn.Module):
    """
    Actor ``obs -> action_bias + action_scale * w * <Z_0, Z_1>`` (wheel units).

    :ivar output_weights: (action_dim,) trainable scaling of the expectation values
    """

    def __init__(self, circuit: ReuploadingCircuit, *, action_low: float, action_high: float,
                 pre_layer: nn.Module | None = None, input_scaling: nn.Module | None = None,
                 output_init: float = 1.0, model_name: str = '') -> None:
        """
        Wrap a circuit as an actor.

        :param circuit: measures one qubit per action dimension
        :param action_low: lower action bound (wheel units)
        :param action_high: upper action bound
        :param pre_layer: trainable classical layer before the circuit (hybrid), or None
        :param input_scaling: fixed feature scaling before everything, or None
        :param output_init: initial value of the output weights
        :param model_name: architecture name, checked when loading checkpoints
        """
        super().__init__()
        self.model_name = model_name
        self.input_scaling = input_scaling or nn.Identity()
        self.pre_layer = pre_layer or nn.Identity()
        self.circuit = circuit
        dtype = circuit.lambdas.dtype
        self.output_weights = nn.Parameter(
            torch.full((len(circuit.measured),), float(output_init), dtype=dtype))
        scale = (action_high - action_low) / 2.0
        bias = (action_high + action_low) / 2.0
        self.register_buffer('action_scale', torch.full((len(circuit.measured),), scale,
                                                        dtype=dtype))
        self.register_buffer('action_bias', torch.full((len(circuit.measured),), bias,
                                                       dtype=dtype))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """
        Actions for a batch of observations.

        :param obs: (B, obs_dim)
        :return: (B, action_dim) in wheel units
        """
        features = self.pre_layer(self.input_scaling(obs))
        return self.action_bias + self.action_scale * (self.circuit(features)
                                                       * self.output_weights)

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """Output scaling weights (higher learning rate) and the rest."""
        return {'output': [self.output_weights],
                'body': [p for n, p in self.named_parameters() if n != 'output_weights']}


class QuantumCritic(nn.Module):
    """
    Critic ``(obs, action) -> w * <Z_0>`` with the action rescaled to [-1, 1] first.

    :ivar output_weights: (1,) trainable scaling of the expectation value
    """

    def __init__(self, circuit: ReuploadingCircuit, *, action_low: float, action_high: float,
                 action_dim: int, pre_layer: nn.Module | None = None,
                 input_scaling: nn.Module | None = None, output_init: float = 1.0,
                 model_name: str = '') -> None:
        """
        Wrap a circuit as a critic.

        :param circuit: f = obs_dim + action_dim features, one measured qubit
        :param action_low: lower action bound (wheel units)
        :param action_high: upper action bound
        :param action_dim: number of action components
        :param pre_layer: trainable classical layer before the circuit (hybrid), or None
        :param input_scaling: fixed scaling of (obs, normalised action), or None
        :param output_init: initial value of the output weight
        :param model_name: architecture name, checked when loading checkpoints
        """
        super().__init__()
        self.model_name = model_name
        self.input_scaling = input_scaling or nn.Identity()
        self.pre_layer = pre_layer or nn.Identity()
        self.circuit = circuit
        dtype = circuit.lambdas.dtype
        self.output_weights = nn.Parameter(
            torch.full((len(circuit.measured),), float(output_init), dtype=dtype))
        scale = (action_high - action_low) / 2.0
        bias = (action_high + action_low) / 2.0
        self.register_buffer('action_scale', torch.full((action_dim,), scale, dtype=dtype))
        self.register_buffer('action_bias', torch.full((action_dim,), bias, dtype=dtype))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """
        Q-values of a batch of (observation, action) pairs.

        :param obs: (B, obs_dim)
        :param action: (B, action_dim) in wheel units
        :return: (B, 1)
        """
        normalised = (action - self.action_bias) / self.action_scale
        features = self.pre_layer(self.input_scaling(torch.cat([obs, normalised], dim=1)))
        return self.circuit(features) * self.output_weights

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """Output scaling weight (higher learning rate) and the rest."""
        return {'output': [self.output_weights],
                'body': [p for n, p in self.named_parameters() if n != 'output_weights']}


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


__all__ = ['ENCODING_AXES', 'QuantumActor', 'QuantumCritic', 'ReuploadingCircuit',
           'circuit_weight_count', 'simulate']
