# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The PyTorch state-vector simulator: the circuit kernel's reference and fallback.

It runs a :class:`~qrl_nav.models.circuit.ReuploadingCircuit` with torch operations only,
differentiated by autograd, optionally through torch.compile.

Each layer's gates of one qubit are fused into one unitary (:mod:`qrl_nav.models.gates`)
per sample; the state is a real tensor with a part axis (0 real, 1 imaginary).

State layouts (two methods, the same results)
---------------------------------------------
``'halves'`` (up to 10 qubits): qubits 0..h-1 (h = q // 2) index the rows
(R = 2**h) and the rest the columns (C) of a state matrix held as ``(B, R, 2, C)``, axes
(sample, row, part, column). A layer's gates are ``G_rows (x) G_columns``, and
``S -> G_rows S G_columns^T`` is two batched real matrix products on plain views: the rows
with their part, ``(B, 2R, C)``, then the columns with their part, ``(B, R, 2C)``. No
transposes, two products per layer, at the price of building the 2**h x 2**h gates.

``'blocks'`` (any q): ``(B, 2, 2**q)``, axes (sample, part, amplitude), the
amplitude bits being the qubits in the current axis order, most significant first. Gates
act on dense blocks of ``block_size`` neighbouring qubits: the block is brought to the
most significant bits, multiplied with one batched real matrix product, and rolled to the
least significant bits (so the next block is in front). The simulator tracks that cyclic
rotation as an ``offset``: the axis order is (offset, offset + 1, ..., q - 1, 0, ...,
offset - 1), and ``offset = 0`` is PennyLane's wire order (wire 0 most significant). The
CZ ring is invariant under cyclic relabelling of the qubits, so its sign vector needs no
offset.

Both apply only the gates in the circuit's light cone, and build the state before the
first CZ ring directly as a product state of the per-qubit columns ``U |0>``.
"""

from typing import TYPE_CHECKING
import warnings

import torch

from qrl_nav.models.gates import (
    Quaternion,
    fusable_runs,
    hamilton_parts,
    kron_matrices,
    kron_vectors,
    left_real_matrix,
    parts_to_matrix,
    product_state,
    real_representation,
    right_real_matrix,
    rotation_parts,
    run_parts,
)

if TYPE_CHECKING:
    from qrl_nav.models.circuit import ReuploadingCircuit

MAX_HALF_QUBITS = 5
"""Largest half for 'halves' (a 2**5 x 2**5 complex gate per sample and layer)."""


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


def block_schedule(n_qubits: int, block_size: int,
                   cones: list[set[int]]) -> tuple[list[list[int]], int]:
    """
    Blocks that 'blocks' applies per fused layer 1..G-1 (cyclic order), and the final offset.

    :param n_qubits: q
    :param block_size: qubits per block, a divisor of q
    :param cones: per fused layer the qubits in the light cone
        (:func:`~qrl_nav.models.circuit.light_cone`)
    :return: (blocks per fused layer, offset of the axis order after the last one)
    """
    count = n_qubits // block_size
    offset, schedule = 0, []
    for cone in cones[1:]:
        active = {qubit // block_size for qubit in cone}
        start = offset // block_size
        order = [(start + step) % count for step in range(count)
                 if (start + step) % count in active]
        schedule.append(order)
        if order:
            offset = (order[-1] + 1) * block_size % n_qubits
    return schedule, offset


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

def encoding_trig(circuit: 'ReuploadingCircuit',
                  x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Half-angle cosines and sines of every encoding rotation, batch axis last.

    Computed outside any compiled region: ATen's vectorised cos and sin are faster than
    what the compiler generates for this layout.

    :param circuit: the circuit and its parameters
    :param x: (B, f) input features
    :return: cos and sin of ``lambda * x / 2``, each (L, q, f, B)
    """
    windows = cyclic_windows_batch_last(x, circuit.n_qubits)  # (q, f, B)
    # (L, q, f, 1) * (q, f, B) -> (L, q, f, B)
    half = (0.5 * circuit.lambdas).unsqueeze(-1) * windows
    return torch.cos(half), torch.sin(half)


def layer_quaternions(circuit: 'ReuploadingCircuit', encoding: tuple[torch.Tensor, torch.Tensor]
                      ) -> tuple[Quaternion, Quaternion]:
    """
    One fused unitary per sample, fused layer and qubit, with the batch axis last.

    A fused layer is what lies between two CZ rings (:attr:`ReuploadingCircuit.n_fused`).
    The f encoding rotations fuse in runs with a closed form (X, Y, Z triples for the
    'xyz' encoding, the last one shorter where 3 does not divide f); the variational and
    initial blocks are one triple each and do not depend on the sample.

    :param circuit: the circuit and its parameters
    :param encoding: from :func:`encoding_trig`
    :return: fused layer 0 (the initial block, and with ``layer0='rotations'`` layer 0's
        encoding and variational block), components (q, B); fused layers 1..G-1,
        components (G-1, q, B)
    """
    cos_half, sin_half = encoding  # (L, q, f, B)
    axes = circuit.encoding_axes
    layer = None
    for start, stop in fusable_runs(axes):
        run = run_parts(cos_half[:, :, start:stop].unbind(2), sin_half[:, :, start:stop].unbind(2),
                        axes[start:stop])
        layer = run if layer is None else hamilton_parts(run, layer)
    # variational block: (L, q, 3) -> three (L, q, 1) angles, broadcast over the batch
    layer = hamilton_parts(rotation_parts(*circuit.weights.unsqueeze(-1).unbind(-2)), layer)
    initial = rotation_parts(*circuit.initial_weights.unsqueeze(-1).unbind(-2))  # (q, 1)
    if circuit.layer0 == 'entangled':  # a CZ ring between the initial block and layer 0
        shape = layer[0].shape[1:]  # (q, B)
        return tuple(part.expand(shape) for part in initial), layer
    first = hamilton_parts(tuple(part[0] for part in layer), initial)  # (q, B)
    return first, tuple(part[1:] for part in layer)


def layer_matrices(circuit: 'ReuploadingCircuit', encoding: tuple[torch.Tensor, torch.Tensor]
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Return the fused unitaries as 2x2 complex matrices, batch first.

    :param circuit: the circuit and its parameters
    :param encoding: from :func:`encoding_trig`
    :return: fused layer 0 (B, q, 2, 2, 2) and fused layers 1..G-1 (B, G-1, q, 2, 2, 2)
    """
    first, later = layer_quaternions(circuit, encoding)
    # (q, B, 2, 2, 2) -> (B, q, 2, 2, 2); (G-1, q, B, ...) -> (B, G-1, q, ...)
    return (parts_to_matrix(first).movedim(1, 0),
            parts_to_matrix(later).movedim(2, 0))


def simulate_blocks(circuit: 'ReuploadingCircuit',
                    encoding: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
    """
    Run the circuit with dense qubit blocks rolled through the axes (any q).

    :param circuit: the circuit and its parameters
    :param encoding: half-angle cos and sin of the encoding, from
        :func:`encoding_trig`
    :return: (B, len(measured)) expectation values
    """
    q, block = circuit.n_qubits, circuit.block_size
    first, later = layer_matrices(circuit, encoding)  # (B, q, 2, 2, 2), (B, G-1, q, 2, 2, 2)
    # first column U|0> of each fused layer-0 unitary: (B, q, 2 [part], 2 [amplitude])
    state = product_state(first[..., 0])
    schedule, _ = circuit._schedule
    if circuit.n_fused > 1:
        state = state * circuit.cz_signs
        blocks = later  # (B, G-1, q, 2, 2, 2)
        if block > 1:
            # (B, G-1, q, ...) -> (B, G-1, q / k, k, ...): group neighbouring qubits
            blocks = kron_matrices(blocks.unflatten(2, (q // block, block)))
            # -> (B, G-1, q / k, 2, 2**k, 2**k)
        real_blocks = real_representation(blocks)  # (B, G-1, q/k, 2d, 2d)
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


def simulate_halves(circuit: 'ReuploadingCircuit',
                    encoding: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
    """
    Run the circuit with the state as a (row, part, column) matrix between two qubit halves.

    Qubits 0..h-1 index the rows (R = 2**h), the rest the columns (C); the layer's gates
    are ``G_rows (x) G_columns``, applied as ``G_rows S G_columns^T``: two batched real
    matrix products on plain views of one contiguous tensor, never a transpose.

    :param circuit: the circuit and its parameters
    :param encoding: half-angle cos and sin of the encoding, from
        :func:`encoding_trig`
    :return: (B, len(measured)) expectation values
    """
    batch = encoding[0].shape[-1]
    rows_q, cols_q = circuit._halves
    rows, cols = 2 ** rows_q, 2 ** cols_q
    first, later = layer_matrices(circuit, encoding)  # (B, q, 2, 2, 2), (B, G-1, q, 2, 2, 2)
    columns = first[..., 0]  # first column U|0>: (B, q, 2 [part], 2 [amplitude])
    left = kron_vectors(columns[:, :rows_q])  # (B, 2, R)
    right = kron_vectors(columns[:, rows_q:])  # (B, 2, C)
    # (B, R, 1) x (B, 1, C) per part -> (B, R, 2, C)
    left_re, left_im = left[:, 0, :, None], left[:, 1, :, None]
    right_re, right_im = right[:, 0, None, :], right[:, 1, None, :]
    state = torch.stack([left_re * right_re - left_im * right_im,
                         left_re * right_im + left_im * right_re], dim=2)
    signs = circuit.cz_signs.view(rows, 1, cols)  # (2**q,) -> (R, 1, C)
    left_gates = left_real_matrix(kron_matrices(later[:, :, :rows_q]))  # (B, G-1, 2R, 2R)
    right_gates = right_real_matrix(kron_matrices(later[:, :, rows_q:]))  # (B, G-1, 2C, 2C)
    for layer in range(1, circuit.n_fused):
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


def simulate_torch(circuit: 'ReuploadingCircuit', x: torch.Tensor, method: str) -> torch.Tensor:
    """
    Run the circuit with a torch method, through torch.compile where the circuit asks for it.

    :param circuit: the circuit and its parameters
    :param x: (B, f) input features
    :param method: 'blocks' or 'halves'
    :return: (B, len(measured)) expectation values
    """
    encoding = encoding_trig(circuit, x)
    if circuit.compile and not _COMPILE_FAILED:
        try:
            return _compiled(SIMULATORS[method])(circuit, encoding)
        except Exception as error:  # noqa: BLE001 (any compiler failure: run eagerly)
            if not _is_compiler_failure(error):
                raise
            _COMPILE_FAILED.append(repr(error))
            warnings.warn(f'torch.compile failed, simulating eagerly: {error!r}',
                          RuntimeWarning, stacklevel=3)
    return SIMULATORS[method](circuit, encoding)
