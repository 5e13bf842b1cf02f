# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The circuit simulators' parts and whole against plain dense matrix products.

The whole circuit's reference here (:func:`reference_expectations`) and the PennyLane one
of ``test_paper_circuit.py`` are written from the paper's description, gate by gate; they
take only the weights from the module under test.
"""

import functools
import math

import pytest
import torch

from qrl_nav.models import circuit as circuit_module
from qrl_nav.models import gates, kernel, torch_sim
from qrl_nav.models.circuit import ReuploadingCircuit

TOLERANCE = 1e-10
F64 = torch.float64

PAULI = {
    'I': torch.eye(2, dtype=torch.complex128),
    'X': torch.tensor([[0, 1], [1, 0]], dtype=torch.complex128),
    'Y': torch.tensor([[0, -1j], [1j, 0]], dtype=torch.complex128),
    'Z': torch.tensor([[1, 0], [0, -1]], dtype=torch.complex128),
}


def rotation_matrix(axis: str, angle: float) -> torch.Tensor:
    """Plain ``exp(-i angle/2 sigma)``."""
    return (math.cos(angle / 2) * PAULI['I'] - 1j * math.sin(angle / 2) * PAULI[axis])


def matrix_from_parts(parts: torch.Tensor) -> torch.Tensor:
    """(..., 2, n, n) (part, row, column) -> complex (..., n, n)."""
    return torch.complex(parts[..., 0, :, :], parts[..., 1, :, :])


def kron_all(matrices: list[torch.Tensor]) -> torch.Tensor:
    """Kronecker product, first factor most significant."""
    return functools.reduce(torch.kron, matrices)


def operator_on(gate: torch.Tensor, qubit: int, n_qubits: int) -> torch.Tensor:
    """Dense 2**q operator of a single-qubit gate (qubit 0 most significant)."""
    factors = [PAULI['I']] * n_qubits
    factors[qubit] = gate
    return kron_all(factors)


ENCODING_ROTATIONS = {'xyz': 'XYZ', 'x': 'X', 'y': 'Y', 'z': 'Z'}
"""Per encoding option the rotation axes that encoding positions k = 0, 1, ... cycle through."""


def cz_ring_diagonal(n_qubits: int) -> torch.Tensor:
    """Diagonal of CZ(0, 1) CZ(1, 2) ... CZ(q - 1, 0), qubit 0 most significant."""
    diagonal = torch.ones(2 ** n_qubits, dtype=torch.complex128)
    for qubit in range(n_qubits):
        other = (qubit + 1) % n_qubits
        for index in range(2 ** n_qubits):
            bits = [(index >> (n_qubits - 1 - j)) & 1 for j in range(n_qubits)]
            if bits[qubit] and bits[other]:
                diagonal[index] *= -1
    return diagonal


def reference_expectations(circuit: ReuploadingCircuit, x: torch.Tensor, layer0: str,
                           encoding: str) -> torch.Tensor:
    """
    Gate-by-gate dense complex simulation of one input, plain matrix products only.

    Layer 0 is RX, RY, RZ on every qubit, then (``layer0='entangled'``) the CZ ring; each
    of the L layers encodes feature ``x[(j + k) mod f]`` at position k of qubit j as the
    angle ``lambda * x`` about the k-th axis of ``ENCODING_ROTATIONS[encoding]`` (cyclic),
    then RX, RY, RZ, then the CZ ring. Only the weights come from ``circuit``.
    """
    q, layers, f = circuit.n_qubits, circuit.n_layers, circuit.n_features
    state = torch.zeros(2 ** q, dtype=torch.complex128)
    state[0] = 1.0
    weights0, weights, lambdas = (circuit.initial_weights.detach(), circuit.weights.detach(),
                                  circuit.lambdas.detach())
    for qubit in range(q):
        for axis, angle in zip('XYZ', weights0[qubit]):
            state = operator_on(rotation_matrix(axis, float(angle)), qubit, q) @ state
    cz_ring = cz_ring_diagonal(q)
    if layer0 == 'entangled':
        state = cz_ring * state
    axes = ENCODING_ROTATIONS[encoding]
    for layer in range(layers):
        for qubit in range(q):
            for k in range(f):
                angle = float(lambdas[layer, qubit, k] * x[(qubit + k) % f])
                gate = rotation_matrix(axes[k % len(axes)], angle)
                state = operator_on(gate, qubit, q) @ state
        for qubit in range(q):
            for axis, angle in zip('XYZ', weights[layer, qubit]):
                state = operator_on(rotation_matrix(axis, float(angle)), qubit, q) @ state
        state = cz_ring * state
    values = []
    for qubit in circuit.measured:
        values.append(torch.vdot(state, operator_on(PAULI['Z'], qubit, q) @ state).real)
    return torch.stack(values)


# ----------------------------------------------------------------------------- kernels

def random_quaternions(shape: tuple[int, ...], seed: int) -> torch.Tensor:
    """Random unit quaternions."""
    values = torch.randn(*shape, 4, dtype=F64, generator=torch.Generator().manual_seed(seed))
    return values / values.norm(dim=-1, keepdim=True)


def quaternion_matrix(quaternions: torch.Tensor) -> torch.Tensor:
    """Complex 2x2 matrices of quaternions through the simulator's matrix map."""
    return matrix_from_parts(gates.quaternion_to_matrix(quaternions))


def test_rotation_xyz_matches_matrices() -> None:
    angles = torch.randn(6, 3, dtype=F64, generator=torch.Generator().manual_seed(0))
    got = quaternion_matrix(gates.rotation_xyz(angles))
    want = torch.stack([rotation_matrix('Z', float(z)) @ rotation_matrix('Y', float(y))
                        @ rotation_matrix('X', float(x)) for x, y, z in angles])
    assert torch.allclose(got, want, atol=TOLERANCE)
    assert gates.GROUP_AXES == circuit_module.VARIATIONAL_AXES == ('X', 'Y', 'Z')


def test_hamilton_product_is_matrix_product() -> None:
    left, right = random_quaternions((7,), 1), random_quaternions((7,), 2)
    got = quaternion_matrix(gates.hamilton_product(left, right))
    want = quaternion_matrix(left) @ quaternion_matrix(right)
    assert torch.allclose(got, want, atol=TOLERANCE)


@pytest.mark.parametrize('count', [1, 2, 3, 5, 6, 8, 11])
def test_chain_product_order(count: int) -> None:
    quaternions = random_quaternions((3, count), count)
    got = quaternion_matrix(gates.chain_product(quaternions))
    matrices = quaternion_matrix(quaternions)
    want = matrices[:, 0]
    for position in range(1, count):
        want = matrices[:, position] @ want  # later rotations act after earlier ones
    assert torch.allclose(got, want, atol=TOLERANCE)


def test_complex_kron_and_real_representation() -> None:
    first, second = random_quaternions((4,), 3), random_quaternions((4,), 4)
    first_parts = gates.quaternion_to_matrix(first)
    second_parts = gates.quaternion_to_matrix(second)
    kron = gates.complex_kron(first_parts, second_parts)
    want = torch.stack([torch.kron(a, b) for a, b in zip(matrix_from_parts(first_parts),
                                                        matrix_from_parts(second_parts))])
    assert torch.allclose(matrix_from_parts(kron), want, atol=TOLERANCE)
    real = gates.real_representation(kron)
    vector = torch.randn(4, 4, dtype=torch.complex128)
    stacked = torch.cat([vector.real, vector.imag], dim=1).unsqueeze(-1)  # (4, 8, 1)
    product = (real @ stacked).squeeze(-1)
    assert torch.allclose(torch.complex(product[:, :4], product[:, 4:]),
                          (want @ vector.unsqueeze(-1)).squeeze(-1), atol=TOLERANCE)


def test_half_matrices_act_on_rows_and_columns() -> None:
    rows = gates.kron_matrices(gates.quaternion_to_matrix(random_quaternions((3, 2), 9)))
    cols = gates.kron_matrices(gates.quaternion_to_matrix(random_quaternions((3, 3), 10)))
    psi = torch.randn(3, 4, 8, dtype=torch.complex128)
    want = matrix_from_parts(rows) @ psi @ matrix_from_parts(cols).transpose(-1, -2)
    state = torch.stack([psi.real, psi.imag], dim=2)  # (B, R, 2, C)
    state = torch.bmm(gates.left_real_matrix(rows), state.reshape(3, 8, 8))
    state = torch.bmm(state.reshape(3, 4, 16), gates.right_real_matrix(cols))
    state = state.reshape(3, 4, 2, 8)
    assert torch.allclose(torch.complex(state[:, :, 0], state[:, :, 1]), want, atol=TOLERANCE)


@pytest.mark.parametrize('n_qubits,n_features', [(2, 6), (4, 6), (8, 8), (13, 6), (3, 1)])
def test_cyclic_windows_are_the_shifted_features(n_qubits: int, n_features: int) -> None:
    x = torch.randn(3, n_features, dtype=F64)
    index = torch.tensor([[(j + k) % n_features for k in range(n_features)]
                          for j in range(n_qubits)])
    assert torch.equal(torch_sim.cyclic_windows(x, n_qubits), x[:, index])
    assert torch.equal(torch_sim.cyclic_windows_batch_last(x, n_qubits),
                       x[:, index].permute(1, 2, 0))


def random_state(batch: int, n_qubits: int, seed: int) -> torch.Tensor:
    """Random (B, 2, 2**q) real-part / imaginary-part state."""
    return torch.randn(batch, 2, 2 ** n_qubits, dtype=F64,
                       generator=torch.Generator().manual_seed(seed))


def to_complex_state(state: torch.Tensor) -> torch.Tensor:
    """(B, 2, 2**q) -> complex (B, 2**q)."""
    return torch.complex(state[:, 0], state[:, 1])


def apply_block_plain(state: torch.Tensor, matrix: torch.Tensor,
                      block_size: int) -> torch.Tensor:
    """Apply a dense (gate x I) product, then roll the qubit axes (the reference)."""
    batch, _, size = state.shape
    n_qubits = size.bit_length() - 1
    dim = 2 ** block_size
    # [[A, -B], [B, A]] -> A + iB
    real_part, imag_part = matrix[:, :dim, :dim], matrix[:, dim:, :dim]
    gate = torch.complex(real_part, imag_part)
    dense = torch.stack([torch.kron(g, torch.eye(size // dim, dtype=torch.complex128))
                         for g in gate])
    product = (dense @ to_complex_state(state).unsqueeze(-1)).squeeze(-1)
    # roll: the block's qubits move from the front to the back
    rolled = product.reshape(batch, *([2] * n_qubits))
    order = [0, *range(block_size + 1, n_qubits + 1), *range(1, block_size + 1)]
    rolled = rolled.permute(order).reshape(batch, size)
    return torch.stack([rolled.real, rolled.imag], dim=1)


def random_block_matrix(batch: int, block_size: int, seed: int) -> torch.Tensor:
    """Real representation of random per-sample block gates (products of single qubits)."""
    quaternions = random_quaternions((batch, block_size), seed)
    parts = gates.quaternion_to_matrix(quaternions)
    kron = parts[:, 0]
    for member in range(1, block_size):
        kron = gates.complex_kron(kron, parts[:, member])
    return gates.real_representation(kron)


BLOCK_IMPLEMENTATIONS = {'bmm': torch_sim.apply_block, 'plain': apply_block_plain}


@pytest.mark.parametrize('implementation', sorted(BLOCK_IMPLEMENTATIONS))
@pytest.mark.parametrize('n_qubits,block_size', [(2, 1), (4, 2), (6, 2), (8, 4)])
def test_apply_block(implementation: str, n_qubits: int, block_size: int) -> None:
    state = random_state(3, n_qubits, 5)
    matrix = random_block_matrix(3, block_size, 6)
    got = BLOCK_IMPLEMENTATIONS[implementation](state, matrix, block_size)
    want = apply_block_plain(state, matrix, block_size)
    assert torch.allclose(got, want, atol=TOLERANCE)


@pytest.mark.parametrize('shift', [0, 1, 3])
def test_roll_qubits_is_axis_rotation(shift: int) -> None:
    state = random_state(2, 5, 7)
    got = torch_sim.roll_qubits(state, shift, 5)
    axes = state.reshape(2, 2, *([2] * 5))
    order = [0, 1, *range(2 + shift, 7), *range(2, 2 + shift)]
    assert torch.equal(got, axes.permute(order).reshape(2, 2, 32))


@pytest.mark.parametrize('n_qubits', [2, 3, 4, 8])
def test_cz_ring_signs_match_cz_products(n_qubits: int) -> None:
    dense = torch.eye(2 ** n_qubits, dtype=F64)
    for qubit in range(n_qubits):
        other = (qubit + 1) % n_qubits
        diagonal = torch.tensor([-1.0 if ((i >> (n_qubits - 1 - qubit)) & 1)
                                 and ((i >> (n_qubits - 1 - other)) & 1) else 1.0
                                 for i in range(2 ** n_qubits)], dtype=F64)
        dense = torch.diag(diagonal) @ dense
    assert torch.equal(circuit_module.cz_ring_signs(n_qubits), torch.diagonal(dense))
    # invariant under a cyclic relabelling of the qubits, which the simulator relies on
    signs = circuit_module.cz_ring_signs(n_qubits)
    rolled = torch_sim.roll_qubits(signs.view(1, 1, -1).expand(1, 2, -1), 1, n_qubits)
    assert torch.equal(rolled[0, 0], signs)
    with pytest.raises(ValueError, match='^a CZ ring needs at least 2 qubits, got 1$'):
        circuit_module.cz_ring_signs(1)


def test_product_state_is_kron() -> None:
    quaternions = random_quaternions((2, 3), 8)
    parts = gates.quaternion_to_matrix(quaternions)
    columns = parts[..., 0]  # (B, q, 2, 2): U|0>
    got = to_complex_state(gates.product_state(columns))
    vectors = matrix_from_parts(parts)[..., 0]  # (B, q, 2)
    want = torch.stack([kron_all(list(vectors[b])) for b in range(2)])
    assert torch.allclose(got, want, atol=TOLERANCE)


CIRCUIT_OPTIONS = {
    'kernel': {'method': 'kernel'},
    'halves': {'method': 'halves'},
    'blocks-1': {'method': 'blocks', 'block_size': 1},
    'blocks-2': {'method': 'blocks', 'block_size': 2},
    'blocks-4': {'method': 'blocks', 'block_size': 4},
}


GATE_OPTIONS = [('entangled', 'xyz'), ('rotations', 'xyz'), ('entangled', 'x'),
                ('rotations', 'y'), ('entangled', 'z')]
"""(layer0, encoding) pairs: every value of each option at least once."""


@pytest.mark.parametrize('layer0,encoding', GATE_OPTIONS)
@pytest.mark.parametrize('implementation', sorted(CIRCUIT_OPTIONS))
@pytest.mark.parametrize('use_light_cone', [True, False])
@pytest.mark.parametrize('n_qubits,n_layers,measured,n_features', [
    (4, 1, (0, 1), 6), (4, 3, (0,), 7), (8, 4, (0, 1), 6), (5, 2, (0,), 4)])
def test_simulator_matches_dense_reference(layer0: str, encoding: str, implementation: str,
                                           use_light_cone: bool, n_qubits: int, n_layers: int,
                                           measured: tuple[int, ...], n_features: int) -> None:
    options = CIRCUIT_OPTIONS[implementation]
    if n_qubits % options.get('block_size', 1):
        pytest.skip('block size does not divide the qubits')
    if options['method'] == 'kernel':
        assert_kernel_builds(F64)
    generator = torch.Generator().manual_seed(11)
    circuit = ReuploadingCircuit(n_qubits, n_layers, n_features, measured, dtype=F64,
                                 generator=generator, use_light_cone=use_light_cone,
                                 layer0=layer0, encoding=encoding, **options)
    x = torch.randn(2, n_features, dtype=F64, generator=generator)
    got = circuit(x)
    want = cached_reference(n_qubits, n_layers, measured, n_features, layer0, encoding)
    assert torch.allclose(got, want, atol=TOLERANCE, rtol=0.0)


def assert_kernel_builds(dtype: torch.dtype) -> None:
    """Require the C kernel wherever there is a C compiler (elsewhere circuits fall back)."""
    if kernel.compiler() is not None:
        assert kernel.available(dtype), kernel._FAILURES.get(dtype)


@functools.cache
def cached_reference(n_qubits: int, n_layers: int, measured: tuple[int, ...], n_features: int,
                     layer0: str, encoding: str) -> torch.Tensor:
    """Dense reference of the seeded circuit above (its weights do not depend on options)."""
    generator = torch.Generator().manual_seed(11)
    circuit = ReuploadingCircuit(n_qubits, n_layers, n_features, measured, dtype=F64,
                                 generator=generator)
    x = torch.randn(2, n_features, dtype=F64, generator=generator)
    return torch.stack([reference_expectations(circuit, sample, layer0, encoding)
                        for sample in x])


@pytest.mark.parametrize('layer0', ['entangled', 'rotations'])
def test_light_cone_and_blocks_agree_in_gradient(layer0: str) -> None:
    x = torch.randn(3, 8, dtype=F64, generator=torch.Generator().manual_seed(2))
    assert_kernel_builds(F64)
    results = []
    for method, block_size, cone in (('blocks', 1, False), ('blocks', 2, True),
                                     ('blocks', 4, True), ('halves', None, True),
                                     ('kernel', None, True), ('kernel', None, False)):
        circuit = ReuploadingCircuit(8, 4, 8, (0,), dtype=F64, block_size=block_size,
                                     use_light_cone=cone, method=method, layer0=layer0,
                                     generator=torch.Generator().manual_seed(3))
        inputs = x.clone().requires_grad_(True)
        circuit(inputs).sum().backward()
        results.append([inputs.grad, *[p.grad for p in circuit.parameters()]])
    for other in results[1:]:
        for got, want in zip(other, results[0]):
            assert torch.allclose(got, want, atol=TOLERANCE)


def test_only_kernel_circuits_within_its_qubit_limit_say_they_run_on_it(monkeypatch) -> None:
    """The learner skips autograd exactly for these (the kernel refuses wider circuits)."""
    assert ReuploadingCircuit(4, 2, 6, (0,), method='kernel').on_kernel()
    assert not ReuploadingCircuit(4, 2, 6, (0,), method='blocks').on_kernel()
    assert_kernel_builds(F64)  # else 'kernel' runs 'blocks' and the check below is moot
    monkeypatch.setattr(circuit_module, 'MAX_QUBITS', 4)  # a 31-qubit circuit takes GiBs
    at_limit = ReuploadingCircuit(4, 2, 6, (0, 1), dtype=F64, method='kernel')
    assert at_limit.on_kernel()
    assert not ReuploadingCircuit(5, 2, 6, (0,), method='kernel').on_kernel()
    reference = ReuploadingCircuit(4, 2, 6, (0, 1), dtype=F64, method='blocks')
    reference.load_state_dict(at_limit.state_dict())
    x = torch.linspace(-1.0, 1.0, 18, dtype=F64).reshape(3, 6)
    with torch.no_grad():  # at the limit the kernel still gets its light-cone masks
        assert torch.allclose(at_limit(x), reference(x), atol=TOLERANCE)


def test_a_circuit_runs_eager_unless_asked_to_compile() -> None:
    """torch.compile costs seconds to minutes per input shape: never a default."""
    assert ReuploadingCircuit(4, 2, 6, (0,)).compile is False


def test_bad_shapes_name_the_value() -> None:
    circuit = ReuploadingCircuit(4, 2, 6, (0, 1))
    with pytest.raises(ValueError, match=r'\(batch, 6\), got \(3, 5\)'):
        circuit(torch.zeros(3, 5))
    with pytest.raises(ValueError, match='at least 2 qubits, got 1'):
        ReuploadingCircuit(1, 2, 6, (0,))
    with pytest.raises(ValueError, match='block_size 3 does not divide 4'):
        ReuploadingCircuit(4, 2, 6, (0,), block_size=3)
    with pytest.raises(ValueError, match="'fast'"):
        ReuploadingCircuit(4, 2, 6, (0,), method='fast')
    with pytest.raises(ValueError, match=r"layer0 must be one of \('entangled', 'rotations'\), "
                                         r"got 'cz'"):
        ReuploadingCircuit(4, 2, 6, (0,), layer0='cz')
    with pytest.raises(ValueError, match=r"encoding must be one of .*'xyz'.*got 'xy'"):
        ReuploadingCircuit(4, 2, 6, (0,), encoding='xy')


def test_circuit_arguments_at_their_limits() -> None:
    smallest = ReuploadingCircuit(2, 1, 1, (1,))  # 2 qubits, 1 layer, 1 feature
    assert smallest(torch.zeros(3, 1)).shape == (3, 1)
    with pytest.raises(ValueError, match='^the circuit needs at least 1 layer, got 0$'):
        ReuploadingCircuit(4, 0, 6, (0,))
    with pytest.raises(ValueError, match='^the circuit needs at least 1 feature, got 0$'):
        ReuploadingCircuit(4, 2, 0, (0,))
    for measured in ((2,), (-1,), (0, 5), ()):
        with pytest.raises(ValueError, match=r'^measured qubits .* must be in 0\.\.1$'):
            ReuploadingCircuit(2, 1, 3, measured)
    with pytest.raises(ValueError, match=r"^method must be one of \('kernel', 'halves', "
                                         r"'blocks'\), got 'fast'$"):
        ReuploadingCircuit(4, 2, 6, (0,), method='fast')
    widest = 2 * torch_sim.MAX_HALF_QUBITS
    ReuploadingCircuit(widest, 1, 2, (0,), method='halves')
    ReuploadingCircuit(widest + 2, 1, 2, (0,), method='blocks')
    with pytest.raises(ValueError, match=rf"^method 'halves' handles up to {widest} qubits, "
                                         rf'got {widest + 2}$'):
        ReuploadingCircuit(widest + 2, 1, 2, (0,), method='halves')


@pytest.mark.parametrize('layer0, masks', [
    # q = 8, L = 3, measured (0, 1): fused layer g of G keeps qubits within G - 1 - g steps
    ('entangled', [0b11111111, 0b11001111, 0b10000111, 0b00000011]),  # G = 4
    ('rotations', [0b11001111, 0b10000111, 0b00000011])])  # G = 3
def test_light_cone_keeps_the_qubits_within_reach(layer0: str, masks: list[int]) -> None:
    circuit = ReuploadingCircuit(8, 3, 6, (0, 1), layer0=layer0)
    assert circuit.use_light_cone is True
    assert circuit.kernel_cones.tolist() == masks
    assert circuit_module.light_cone(8, len(masks), (0, 1)) == [
        {qubit for qubit in range(8) if mask >> qubit & 1} for mask in masks]
    everything = ReuploadingCircuit(8, 3, 6, (0, 1), layer0=layer0, use_light_cone=False)
    assert everything.kernel_cones.tolist() == [0b11111111] * len(masks)


@pytest.mark.parametrize('dtype', [torch.float32, torch.float64])
def test_only_the_angles_are_saved_and_buffers_follow_the_dtype(dtype: torch.dtype) -> None:
    circuit = ReuploadingCircuit(4, 2, 6, (0, 1), dtype=dtype, method='blocks')
    assert set(circuit.state_dict()) == {'initial_weights', 'weights', 'lambdas'}
    assert circuit.cz_signs.dtype == circuit.measure_signs.dtype == dtype
    assert circuit(torch.zeros(3, 6, dtype=dtype)).dtype == dtype
    assert circuit.compile is False and circuit.method == 'blocks'


def test_weight_count_is_the_papers_formula() -> None:
    # 3q + 3Lq + fLq + outputs, with q = 4, L = 3, f = 5 and 2 outputs: 12 + 36 + 60 + 2
    assert circuit_module.circuit_weight_count(4, 3, 5, 2) == 110
    circuit = ReuploadingCircuit(4, 3, 5, (0, 1))
    assert sum(p.numel() for p in circuit.parameters()) + 2 == 110


@pytest.mark.parametrize('axes,runs', [
    ('XYZXYZ', [(0, 3), (3, 6)]), ('XYZXYZX', [(0, 3), (3, 6), (6, 7)]),
    ('XXX', [(0, 1), (1, 2), (2, 3)]), ('YY', [(0, 1), (1, 2)]), ('XYY', [(0, 2), (2, 3)]),
    ('ZXY', [(0, 1), (1, 3)])])
def test_rotation_runs_multiply_to_the_rotations(axes: str, runs: list) -> None:
    """Runs of fused rotations: their closed forms times each other give the plain product."""
    assert gates.fusable_runs(tuple(axes)) == runs
    angles = torch.randn(len(axes), dtype=F64, generator=torch.Generator().manual_seed(4))
    cos_half, sin_half = torch.cos(0.5 * angles), torch.sin(0.5 * angles)
    product = None
    for start, stop in runs:
        parts = gates.run_parts(tuple(cos_half[start:stop]), tuple(sin_half[start:stop]),
                                tuple(axes[start:stop]))
        product = parts if product is None else gates.hamilton_parts(parts, product)
    want = PAULI['I']
    for axis, angle in zip(axes, angles):
        want = rotation_matrix(axis, float(angle)) @ want
    got = matrix_from_parts(gates.parts_to_matrix(tuple(torch.as_tensor(p) for p in product)))
    assert torch.allclose(got, want, atol=TOLERANCE)


@pytest.mark.slow
def test_compiled_circuit_matches_eager() -> None:
    """torch.compile gives the eager result and gradients (a minute or more of compilation)."""
    # torch.compile applies to the torch simulators, not to the default C kernel
    eager = ReuploadingCircuit(4, 3, 8, (0,), generator=torch.Generator().manual_seed(1),
                               method='blocks')
    compiled = ReuploadingCircuit(4, 3, 8, (0,), generator=torch.Generator().manual_seed(1),
                                  method='blocks', compile=True)
    x = torch.rand(16, 8, generator=torch.Generator().manual_seed(2))
    results = []
    for circuit in (eager, compiled):
        inputs = x.clone().requires_grad_(True)
        circuit(inputs).sum().backward()
        results.append([circuit(x).detach(), inputs.grad,
                        *[p.grad for p in circuit.parameters()]])
    for got, want in zip(results[1], results[0]):
        assert torch.allclose(got, want, atol=1e-5)
