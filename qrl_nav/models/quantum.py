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
``U = a0 I - i (a1 X + a2 Y + a3 Z)``; ``RX(t)`` is ``(cos t/2, sin t/2, 0, 0)``. An X, Y, Z
triple has a closed form (:func:`rotation_xyz`), the encoding is padded with zero angles to
whole triples, and triples multiply as quaternions (:func:`hamilton_product`), all on real
tensors batched over (sample, layer, qubit). Complex numbers never appear: every complex
tensor is a real one with a part axis (0 real, 1 imaginary).

State layouts (two methods, the same results)
---------------------------------------------
``'halves'`` (up to 10 qubits): qubits 0..h-1 (h = q // 2) index the rows
(R = 2**h) and the rest the columns (C) of a state matrix held as ``(B, R, 2, C)``, axes
(sample, row, part, column). A layer's gates are ``G_rows (x) G_columns``, and
``S -> G_rows S G_columns^T`` is two batched real matrix products on plain views: the rows
with their part, ``(B, 2R, C)``, then the columns with their part, ``(B, R, 2C)``. No
transposes, two products per layer, at the price of building the 2**h x 2**h gates.

``'blocks'`` (any q, the default): ``(B, 2, 2**q)``, axes (sample, part, amplitude), the
amplitude bits being the qubits in the current axis order, most significant first. Gates
act on dense blocks of ``block_size`` neighbouring qubits: the block is brought to the
most significant bits, multiplied with one batched real matrix product, and rolled to the
least significant bits (so the next block is in front). The simulator tracks that cyclic
rotation as an ``offset``: the axis order is (offset, offset + 1, ..., q - 1, 0, ...,
offset - 1), and ``offset = 0`` is PennyLane's wire order (wire 0 most significant). The
CZ ring is invariant under cyclic relabelling of the qubits, so its sign vector needs no
offset.

Light cone
----------
The CZ ring of the last layer is diagonal and commutes with Z, and a gate on a qubit that
the measured observable cannot reach cancels with its adjoint: in layer l (of L, counted
from 0) only qubits within ``L - 1 - l`` ring steps of a measured qubit matter, and the
simulator applies only the blocks that contain one. Before the first CZ ring the state is
a product state, built directly from the per-qubit columns ``U |0>``.
"""

import warnings

import torch
from torch import nn

from qrl_nav.models.kernel import MAX_QUBITS, KernelUnavailable, simulate_kernel

ENCODING_AXES = ('X', 'Y', 'Z')
"""Rotation axis of encoding position k is ``ENCODING_AXES[k % 3]``."""

VARIATIONAL_AXES = ('X', 'Y', 'Z')
"""A variational block is RX, then RY, then RZ on each qubit."""

QUATERNION_SIZE = 4
REAL, IMAG = 0, 1
GROUP_AXES = ('X', 'Y', 'Z')
"""Rotations fuse in groups of three about X, then Y, then Z (:func:`rotation_xyz`)."""


Quaternion = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]
"""A quaternion as its four components, each a tensor of the same (broadcastable) shape.

The hot path keeps components apart: stacking and unbinding them between products makes
a compiled kernel select among all four through masks and recompute every branch."""


def rotation_parts_trig(cos_half: tuple[torch.Tensor, ...],
                        sin_half: tuple[torch.Tensor, ...]) -> Quaternion:
    """
    Components of ``RZ(t3) RY(t2) RX(t1)`` from the half-angle cosines and sines.

    One, two or three rotations: a missing RY or RZ is the identity.

    :param cos_half: cos(t/2) of RX (first), RY, RZ
    :param sin_half: sin(t/2), the same order
    :return: four tensors of the angles' shape
    """
    cos_x, sin_x = cos_half[0], sin_half[0]
    if len(cos_half) == 1:
        zero = torch.zeros_like(cos_x)
        return cos_x, sin_x, zero, zero
    cos_y, sin_y = cos_half[1], sin_half[1]
    if len(cos_half) == 2:
        return cos_y * cos_x, cos_y * sin_x, sin_y * cos_x, -(sin_y * sin_x)
    cos_z, sin_z = cos_half[2], sin_half[2]
    return (cos_z * cos_y * cos_x + sin_z * sin_y * sin_x,
            cos_z * cos_y * sin_x - sin_z * sin_y * cos_x,
            cos_z * sin_y * cos_x + sin_z * cos_y * sin_x,
            sin_z * cos_y * cos_x - cos_z * sin_y * sin_x)


def rotation_parts(*angles: torch.Tensor) -> Quaternion:
    """
    Components of ``RZ(t3) RY(t2) RX(t1)`` in closed form, shorter where angles are missing.

    :param angles: t1 (rad, acts first), optionally t2 and t3
    :return: four tensors of the angles' shape
    """
    return rotation_parts_trig(tuple(torch.cos(0.5 * angle) for angle in angles),
                               tuple(torch.sin(0.5 * angle) for angle in angles))


def rotation_xyz_parts(angles: torch.Tensor) -> Quaternion:
    """
    Components of ``RZ(t3) RY(t2) RX(t1)`` in closed form (RX acts first).

    :param angles: (..., 3) angles (t1, t2, t3) in rad
    :return: four (...) tensors
    """
    half = 0.5 * angles
    cos_x, cos_y, cos_z = torch.cos(half).unbind(-1)
    sin_x, sin_y, sin_z = torch.sin(half).unbind(-1)
    return (cos_z * cos_y * cos_x + sin_z * sin_y * sin_x,
            cos_z * cos_y * sin_x - sin_z * sin_y * cos_x,
            cos_z * sin_y * cos_x + sin_z * cos_y * sin_x,
            sin_z * cos_y * cos_x - cos_z * sin_y * sin_x)


def rotation_xyz(angles: torch.Tensor) -> torch.Tensor:
    """
    Quaternion of ``RZ(t3) RY(t2) RX(t1)`` in closed form (RX acts first).

    :param angles: (..., 3) angles (t1, t2, t3) in rad
    :return: (..., 4)
    """
    return torch.stack(rotation_xyz_parts(angles), dim=-1)


def hamilton_parts(left: Quaternion, right: Quaternion) -> Quaternion:
    """
    Components of the quaternion of ``U_left U_right`` (``right`` acts first).

    ``U_p U_q = (p0 q0 - p.q) I - i (p0 q + q0 p + p x q).sigma`` for the convention above.

    :param left: components of p
    :param right: components of q, broadcastable against p
    :return: components of the product
    """
    p0, p1, p2, p3 = left
    q0, q1, q2, q3 = right
    return (p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + q0 * p1 + p2 * q3 - p3 * q2,
            p0 * q2 + q0 * p2 + p3 * q1 - p1 * q3,
            p0 * q3 + q0 * p3 + p1 * q2 - p2 * q1)


def hamilton_product(left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
    """
    Quaternion of the matrix product ``U_left U_right`` (``right`` acts first).

    :param left: (..., 4)
    :param right: (..., 4), broadcastable against ``left``
    :return: (..., 4)
    """
    return torch.stack(hamilton_parts(left.unbind(-1), right.unbind(-1)), dim=-1)


def chain_product(quaternions: torch.Tensor) -> torch.Tensor:
    """
    Product ``R_{n-1} ... R_1 R_0`` of a sequence of quaternions (``R_0`` acts first).

    Pairs are multiplied level by level, so n factors cost ceil(log2 n) batched products.

    :param quaternions: (..., n, 4)
    :return: (..., 4)
    """
    while quaternions.shape[-2] > 1:
        count = quaternions.shape[-2]
        pairs = count // 2
        # (..., n, 4) -> (..., n // 2, 4): R_{2i+1} R_{2i}
        merged = hamilton_product(quaternions[..., 1:2 * pairs:2, :],
                                  quaternions[..., 0:2 * pairs:2, :])
        if count % 2:
            # the unpaired last factor acts last: keep it at the end of the sequence
            merged = torch.cat([merged, quaternions[..., -1:, :]], dim=-2)
        quaternions = merged
    return quaternions.squeeze(-2)


def parts_to_matrix(parts: Quaternion) -> torch.Tensor:
    """
    2x2 unitaries of quaternions, ``[[a0 - i a3, -a2 - i a1], [a2 - i a1, a0 + i a3]]``.

    :param parts: four (...) component tensors
    :return: (..., 2, 2, 2) indexed (part, row, column)
    """
    a0, a1, a2, a3 = parts
    real = torch.stack([torch.stack([a0, -a2], dim=-1), torch.stack([a2, a0], dim=-1)], dim=-2)
    imag = torch.stack([torch.stack([-a3, -a1], dim=-1), torch.stack([-a1, a3], dim=-1)],
                       dim=-2)
    return torch.stack([real, imag], dim=-3)


def quaternion_to_matrix(quaternions: torch.Tensor) -> torch.Tensor:
    """
    2x2 unitaries of stacked quaternions (see :func:`parts_to_matrix`).

    :param quaternions: (..., 4)
    :return: (..., 2, 2, 2) indexed (part, row, column)
    """
    return parts_to_matrix(quaternions.unbind(-1))


def complex_kron(first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
    """
    Kronecker product of complex matrices held as (part, row, column) real tensors.

    :param first: (..., 2, m, m), the more significant factor
    :param second: (..., 2, n, n)
    :return: (..., 2, m n, m n)
    """
    size = first.shape[-1] * second.shape[-1]
    # (..., m, 1, m, 1) x (..., 1, n, 1, n) -> (..., m, n, m, n)
    first_re, first_im = first[..., 0, :, None, :, None], first[..., 1, :, None, :, None]
    second_re, second_im = second[..., 0, None, :, None, :], second[..., 1, None, :, None, :]
    real = first_re * second_re - first_im * second_im
    imag = first_re * second_im + first_im * second_re
    # (..., 2, m, n, m, n) -> (..., 2, m n, m n)
    return torch.stack([real, imag], dim=-5).reshape(*real.shape[:-4], 2, size, size)


def kron_matrices(factors: torch.Tensor) -> torch.Tensor:
    """
    Kronecker product of per-qubit 2x2 matrices along an axis, the first most significant.

    :param factors: (..., n, 2, 2, 2) matrices as (part, row, column)
    :return: (..., 2, 2**n, 2**n)
    """
    result = factors[..., 0, :, :, :]
    for member in range(1, factors.shape[-4]):
        result = complex_kron(result, factors[..., member, :, :, :])
    return result


def kron_vectors(factors: torch.Tensor) -> torch.Tensor:
    """
    Kronecker product of per-qubit vectors along an axis, the first most significant.

    :param factors: (B, n, 2, 2) vectors as (part, amplitude)
    :return: (B, 2, 2**n)
    """
    result = factors[:, 0]  # (B, 2, 2)
    for member in range(1, factors.shape[1]):
        # (B, m, 1) x (B, 1, 2) -> (B, m, 2) per part, then (B, 2, 2 m)
        first_re, first_im = result[:, 0, :, None], result[:, 1, :, None]
        second_re, second_im = factors[:, member, 0, None, :], factors[:, member, 1, None, :]
        result = torch.stack([first_re * second_re - first_im * second_im,
                              first_re * second_im + first_im * second_re], dim=1).flatten(2)
    return result


def product_state(columns: torch.Tensor) -> torch.Tensor:
    """
    State of independent qubits from their single-qubit vectors.

    :param columns: (B, q, 2, 2) per qubit the vector ``U |0>`` as (part, amplitude)
    :return: (B, 2, 2**q) with qubit 0 most significant
    """
    return kron_vectors(columns)


def real_representation(matrix: torch.Tensor) -> torch.Tensor:
    """
    Real matrix ``[[A, -B], [B, A]]`` acting on stacked (real, imaginary) vectors.

    :param matrix: (..., 2, d, d) complex matrix ``A + iB`` as (part, row, column)
    :return: (..., 2 d, 2 d), rows and columns indexed (part, amplitude)
    """
    real, imag = matrix[..., 0, :, :], matrix[..., 1, :, :]
    return torch.cat([torch.cat([real, -imag], dim=-1), torch.cat([imag, real], dim=-1)],
                     dim=-2)


def cyclic_windows(x: torch.Tensor, n_qubits: int) -> torch.Tensor:
    """
    Horizontally shifted features: row j is ``x[(j + k) mod f]`` for k = 0..f-1.

    Built as a strided view of x repeated, so that compiled kernels index it affinely
    (a gather with an index tensor defeats vectorisation).

    :param x: (B, f)
    :param n_qubits: number of rows q
    :return: (B, q, f)
    """
    features = x.shape[1]
    copies = -(-(n_qubits + features - 1) // features)  # ceil((q + f - 1) / f)
    # (B, f) -> (B, copies f) -> (B, copies f - f + 1, f) windows -> (B, q, f)
    return x.repeat(1, copies).unfold(1, features, 1)[:, :n_qubits]


def cyclic_windows_batch_last(x: torch.Tensor, n_qubits: int) -> torch.Tensor:
    """
    :func:`cyclic_windows` with the batch axis last, ``windows[j, k, b] = x[b, (j + k) % f]``.

    :param x: (B, f)
    :param n_qubits: number of rows q
    :return: (q, f, B), a strided view whose index is affine in the batch (vectorisable)
    """
    features = x.shape[1]
    copies = -(-(n_qubits + features - 1) // features)  # ceil((q + f - 1) / f)
    # (B, f) -> (f, B) -> (copies f, B) -> (copies f - f + 1, B, f) -> (q, f, B)
    return x.t().repeat(copies, 1).unfold(0, features, 1)[:n_qubits].transpose(1, 2)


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

MAX_HALF_QUBITS = 5
"""Largest half for 'halves' (a 2**5 x 2**5 complex gate per sample and layer)."""


def left_real_matrix(gate: torch.Tensor) -> torch.Tensor:
    """
    Real matrix of ``G`` acting on the rows of a (row, part, column) state matrix.

    :param gate: (..., 2, R, R) complex gate ``A + iB`` as (part, row, column)
    :return: (..., 2R, 2R), rows and columns indexed (row, part)
    """
    real, imag = gate[..., 0, :, :], gate[..., 1, :, :]
    size = 2 * real.shape[-1]
    # (..., R, R, 2 [in part]) per out part -> (..., R, 2 [out part], R, 2 [in part])
    embedded = torch.stack([torch.stack([real, -imag], dim=-1),
                            torch.stack([imag, real], dim=-1)], dim=-3)
    return embedded.reshape(*real.shape[:-2], size, size)


def right_real_matrix(gate: torch.Tensor) -> torch.Tensor:
    """
    Real matrix ``N`` with ``S N`` = ``G`` on the columns of a (row, part, column) state.

    :param gate: (..., 2, C, C) complex gate ``A + iB`` as (part, row, column)
    :return: (..., 2C, 2C), rows indexed (in part, in column), columns (out part, out column)
    """
    real_t, imag_t = gate[..., 0, :, :].transpose(-1, -2), gate[..., 1, :, :].transpose(-1, -2)
    size = 2 * real_t.shape[-1]
    # (..., C [in], 2 [out part], C [out]) per in part -> (..., 2, C, 2, C)
    embedded = torch.stack([torch.stack([real_t, imag_t], dim=-2),
                            torch.stack([-imag_t, real_t], dim=-2)], dim=-4)
    return embedded.reshape(*real_t.shape[:-2], size, size)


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
            :func:`default_block_size`)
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

        shifts = [[(qubit + k) % n_features for k in range(n_features)]
                  for qubit in range(n_qubits)]
        constants = {
            'feature_index': torch.tensor(shifts, dtype=torch.long),  # (q, f), for reference
            'cz_signs': cz_ring_signs(n_qubits, dtype),  # (2**q,)
        }
        for name, value in constants.items():
            self.register_buffer(name, value, persistent=False)
        self._cones = (light_cone(n_qubits, n_layers, self.measured) if use_light_cone
                       else [set(range(n_qubits))] * n_layers)
        self._schedule = self._build_schedule()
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

    def _build_schedule(self) -> tuple[list[list[int]], int]:
        """
        Blocks to apply per layer 1..L-1 (in cyclic order) and the final axis offset.

        :return: (blocks per layer, offset of the axis order after the last layer)
        """
        block, count = self.block_size, self.n_qubits // self.block_size
        offset, schedule = 0, []
        for layer in range(1, self.n_layers):
            active = {qubit // block for qubit in self._cones[layer]}
            start = offset // block
            order = [(start + step) % count for step in range(count)
                     if (start + step) % count in active]
            schedule.append(order)
            if order:
                offset = (order[-1] + 1) * block % self.n_qubits
        return schedule, offset

    def encoding_trig(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """
        Half-angle cosines and sines of every encoding rotation, batch axis last.

        Computed outside any compiled region: ATen's vectorised cos and sin are faster than
        what the compiler generates for this layout.

        :param x: (B, f) input features
        :return: cos and sin of ``lambda * x / 2``, each (L, q, f, B)
        """
        windows = cyclic_windows_batch_last(x, self.n_qubits)  # (q, f, B)
        # (L, q, f, 1) * (q, f, B) -> (L, q, f, B)
        half = (0.5 * self.lambdas).unsqueeze(-1) * windows
        return torch.cos(half), torch.sin(half)

    def layer_quaternions(self, encoding: tuple[torch.Tensor, torch.Tensor]
                          ) -> tuple[Quaternion, Quaternion]:
        """
        One fused unitary per sample, layer and qubit, with the batch axis last.

        The f encoding rotations fuse in X, Y, Z triples (the last one shorter where 3 does
        not divide f); the variational and initial blocks are one triple each and do not
        depend on the sample.

        :param encoding: from :meth:`encoding_trig`
        :return: layer 0 with the initial block folded in, components (q, B); layers
            1..L-1, components (L-1, q, B)
        """
        cos_half, sin_half = encoding  # (L, q, f, B)
        group = len(GROUP_AXES)
        layer = None
        for start in range(0, self.n_features, group):
            triple = rotation_parts_trig(cos_half[:, :, start:start + group].unbind(2),
                                         sin_half[:, :, start:start + group].unbind(2))
            layer = triple if layer is None else hamilton_parts(triple, layer)
        # variational block: (L, q, 3) -> three (L, q, 1) angles, broadcast over the batch
        layer = hamilton_parts(rotation_parts(*self.weights.unsqueeze(-1).unbind(-2)), layer)
        initial = rotation_parts(*self.initial_weights.unsqueeze(-1).unbind(-2))  # (q, 1)
        first = hamilton_parts(tuple(part[0] for part in layer), initial)  # (q, B)
        return first, tuple(part[1:] for part in layer)

    def layer_matrices(self, encoding: tuple[torch.Tensor, torch.Tensor]
                       ) -> tuple[torch.Tensor, torch.Tensor]:
        """
        Return the fused unitaries as 2x2 complex matrices, batch first.

        :param encoding: from :meth:`encoding_trig`
        :return: layer 0 (B, q, 2, 2, 2) and layers 1..L-1 (B, L-1, q, 2, 2, 2)
        """
        first, later = self.layer_quaternions(encoding)
        # (q, B, 2, 2, 2) -> (B, q, 2, 2, 2); (L-1, q, B, ...) -> (B, L-1, q, ...)
        return (parts_to_matrix(first).movedim(1, 0),
                parts_to_matrix(later).movedim(2, 0))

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
        encoding = self.encoding_trig(x)
        if self.compile and not _COMPILE_FAILED:
            try:
                return _compiled(SIMULATORS[method])(self, encoding)
            except Exception as error:  # noqa: BLE001 (any compiler failure: run eagerly)
                if not _is_compiler_failure(error):
                    raise
                _COMPILE_FAILED.append(repr(error))
                warnings.warn(f'torch.compile failed, simulating eagerly: {error!r}',
                              RuntimeWarning, stacklevel=2)
        return SIMULATORS[method](self, encoding)


def simulate_blocks(circuit: ReuploadingCircuit,
                    encoding: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
    """
    Run the circuit with dense qubit blocks rolled through the axes (any q).

    :param circuit: the circuit and its parameters
    :param encoding: half-angle cos and sin of the encoding, from
        :meth:`ReuploadingCircuit.encoding_trig`
    :return: (B, len(measured)) expectation values
    """
    q, block = circuit.n_qubits, circuit.block_size
    first, later = circuit.layer_matrices(encoding)  # (B, q, 2, 2, 2), (B, L-1, q, 2, 2, 2)
    # first column U|0> of each layer-0 unitary: (B, q, 2 [part], 2 [amplitude])
    state = product_state(first[..., 0])
    schedule, final_offset = circuit._schedule
    if circuit.n_layers > 1:
        state = state * circuit.cz_signs
        blocks = later  # (B, L-1, q, 2, 2, 2)
        if block > 1:
            # (B, L-1, q, ...) -> (B, L-1, q / k, k, ...): group neighbouring qubits
            blocks = kron_matrices(blocks.unflatten(2, (q // block, block)))
            # -> (B, L-1, q / k, 2, 2**k, 2**k)
        real_blocks = real_representation(blocks)  # (B, L-1, q/k, 2d, 2d)
        offset = 0
        for layer, order in enumerate(schedule):
            for index in order:
                state = roll_qubits(state, (index * block - offset) % q, q)
                state = apply_block(state, real_blocks[:, layer, index], block)
                offset = (index + 1) * block % q
            if layer < len(schedule) - 1:
                state = state * circuit.cz_signs
    probabilities = (state * state).sum(dim=1)  # (B, 2, 2**q) -> (B, 2**q)
    return probabilities @ circuit.measure_signs


def simulate_halves(circuit: ReuploadingCircuit,
                    encoding: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
    """
    Run the circuit with the state as a (row, part, column) matrix between two qubit halves.

    Qubits 0..h-1 index the rows (R = 2**h), the rest the columns (C); the layer's gates
    are ``G_rows (x) G_columns``, applied as ``G_rows S G_columns^T``: two batched real
    matrix products on plain views of one contiguous tensor, never a transpose.

    :param circuit: the circuit and its parameters
    :param encoding: half-angle cos and sin of the encoding, from
        :meth:`ReuploadingCircuit.encoding_trig`
    :return: (B, len(measured)) expectation values
    """
    batch = encoding[0].shape[-1]
    rows_q, cols_q = circuit._halves
    rows, cols = 2 ** rows_q, 2 ** cols_q
    first, later = circuit.layer_matrices(encoding)  # (B, q, 2, 2, 2), (B, L-1, q, 2, 2, 2)
    columns = first[..., 0]  # first column U|0>: (B, q, 2 [part], 2 [amplitude])
    left = kron_vectors(columns[:, :rows_q])  # (B, 2, R)
    right = kron_vectors(columns[:, rows_q:])  # (B, 2, C)
    # (B, R, 1) x (B, 1, C) per part -> (B, R, 2, C)
    left_re, left_im = left[:, 0, :, None], left[:, 1, :, None]
    right_re, right_im = right[:, 0, None, :], right[:, 1, None, :]
    state = torch.stack([left_re * right_re - left_im * right_im,
                         left_re * right_im + left_im * right_re], dim=2)
    signs = circuit.cz_signs.view(rows, 1, cols)  # (2**q,) -> (R, 1, C)
    left_gates = left_real_matrix(kron_matrices(later[:, :, :rows_q]))  # (B, L-1, 2R, 2R)
    right_gates = right_real_matrix(kron_matrices(later[:, :, rows_q:]))  # (B, L-1, 2C, 2C)
    for layer in range(1, circuit.n_layers):
        state = state * signs  # CZ ring of the previous layer
        cone = circuit._cones[layer]
        if any(qubit < rows_q for qubit in cone):
            # (B, 2R, 2R) @ (B, 2R, C) -> (B, 2R, C): rows (row, part)
            state = torch.bmm(left_gates[:, layer - 1], state.reshape(batch, 2 * rows, cols))
        if any(qubit >= rows_q for qubit in cone):
            # (B, R, 2C) @ (B, 2C, 2C) -> (B, R, 2C): columns (part, column)
            state = torch.bmm(state.reshape(batch, rows, 2 * cols), right_gates[:, layer - 1])
        state = state.reshape(batch, rows, 2, cols)
    probabilities = (state * state).sum(dim=2).reshape(batch, rows * cols)  # (B, R C)
    return probabilities @ circuit.measure_signs


SIMULATORS = {'halves': simulate_halves, 'blocks': simulate_blocks}
COMPILE_OPTIONS = {'cpp_wrapper': True}
"""Inductor options: a C++ wrapper calls the ~50 kernels of a graph without Python."""
_COMPILED: dict = {}
_COMPILE_FAILED: list[str] = []
"""Set once torch.compile failed in this process (no C++ compiler, ...): then run eagerly."""
_KERNEL_WARNED: list[str] = []
"""Set once a circuit fell back from the kernel in this process (warn once)."""


def _warn_kernel_unavailable(error: Exception) -> None:
    """Warn once per process that circuits run the torch simulator instead of the kernel."""
    if not _KERNEL_WARNED:
        _KERNEL_WARNED.append(str(error))
        warnings.warn(f'circuit kernel unavailable, simulating with {FALLBACK_METHOD!r} '
                      f'(several times slower): {error}', RuntimeWarning, stacklevel=3)


def _is_compiler_failure(error: Exception) -> bool:
    """Return whether an exception comes from torch.compile rather than from the maths."""
    module = type(error).__module__ or ''
    return module.startswith(('torch._dynamo', 'torch._inductor'))


def _compiled(function):
    """Return ``torch.compile(function)``, created once per function and process."""
    if function not in _COMPILED:
        import torch._dynamo  # noqa: PLC0415 (only where compilation is asked for)

        # one graph per circuit shape, batch size and grad mode: raise dynamo's default of 8
        torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, 256)
        torch._dynamo.config.cache_size_limit = max(torch._dynamo.config.cache_size_limit, 256)
        _COMPILED[function] = torch.compile(function, dynamic=False, options=COMPILE_OPTIONS)
    return _COMPILED[function]


ACTOR_OUTPUTS = ('linear', 'tanh')
"""How a circuit actor maps ``y = w * <Z>`` to [-1, 1] before CleanRL's scale and bias."""


class QuantumActor(nn.Module):
    """
    Actor ``obs -> action_bias + action_scale * y``, ``y = w * <Z_0, Z_1>`` (wheel units).

    With ``output='tanh'`` y is ``tanh(w * <Z>)``: CleanRL's bounded actor, the same weights.

    :ivar output_weights: (action_dim,) trainable scaling of the expectation values
    """

    def __init__(self, circuit: ReuploadingCircuit, *, action_low: float, action_high: float,
                 pre_layer: nn.Module | None = None, input_scaling: nn.Module | None = None,
                 output_init: float = 1.0, output: str = 'linear',
                 model_name: str = '') -> None:
        """
        Wrap a circuit as an actor.

        :param circuit: measures one qubit per action dimension
        :param action_low: lower action bound (wheel units)
        :param action_high: upper action bound
        :param pre_layer: trainable classical layer before the circuit (hybrid), or None
        :param input_scaling: fixed feature scaling before everything, or None
        :param output_init: initial value of the output weights
        :param output: 'linear' (the paper's ``w * <Z>``, leaves [-1, 1] once |w| > 1) or
            'tanh' (``tanh(w * <Z>)``, always within the action bounds)
        :param model_name: architecture name, checked when loading checkpoints
        """
        super().__init__()
        if output not in ACTOR_OUTPUTS:
            raise ValueError(f'output {output!r} is not one of {ACTOR_OUTPUTS}')
        self.model_name = model_name
        self.output = output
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
        y = self.circuit(features) * self.output_weights
        if self.output == 'tanh':
            y = torch.tanh(y)
        return self.action_bias + self.action_scale * y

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
        features = self.pre_layer(self.input_scaling(torch.cat([obs, normalised], dim=-1)))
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


__all__ = ['ENCODING_AXES', 'GROUP_AXES', 'QuantumActor', 'QuantumCritic', 'ReuploadingCircuit',
           'SIMULATION_METHODS', 'circuit_weight_count', 'simulate_blocks', 'simulate_halves']
