# SPDX-License-Identifier: Apache-2.0
"""The circuit simulator against plain matrix products and PennyLane's default.qubit."""

import functools
import math

import pytest
import torch

from qrl_nav.models import circuit as circuit_module
from qrl_nav.models import gates, kernel, torch_sim
from qrl_nav.models.circuit import ENCODING_AXES, ReuploadingCircuit
from qrl_nav.models.zoo import build_actor_critic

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


def reference_expectations(circuit: ReuploadingCircuit, x: torch.Tensor) -> torch.Tensor:
    """Gate-by-gate dense complex simulation of one input, plain matrix products only."""
    q, layers, f = circuit.n_qubits, circuit.n_layers, circuit.n_features
    state = torch.zeros(2 ** q, dtype=torch.complex128)
    state[0] = 1.0
    weights0, weights, lambdas = (circuit.initial_weights.detach(), circuit.weights.detach(),
                                  circuit.lambdas.detach())
    for qubit in range(q):
        for axis, angle in zip('XYZ', weights0[qubit]):
            state = operator_on(rotation_matrix(axis, float(angle)), qubit, q) @ state
    cz_ring = torch.ones(2 ** q, dtype=torch.complex128)
    for qubit in range(q):
        other = (qubit + 1) % q
        for index in range(2 ** q):
            bits = [(index >> (q - 1 - j)) & 1 for j in range(q)]
            if bits[qubit] and bits[other]:
                cz_ring[index] *= -1
    for layer in range(layers):
        for qubit in range(q):
            for k in range(f):
                angle = float(lambdas[layer, qubit, k] * x[(qubit + k) % f])
                gate = rotation_matrix(ENCODING_AXES[k % 3], angle)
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
    assert circuit_module.ENCODING_AXES == gates.GROUP_AXES == circuit_module.VARIATIONAL_AXES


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


@pytest.mark.parametrize('implementation', sorted(CIRCUIT_OPTIONS))
@pytest.mark.parametrize('use_light_cone', [True, False])
@pytest.mark.parametrize('n_qubits,n_layers,measured,n_features', [
    (4, 1, (0, 1), 6), (4, 3, (0,), 7), (8, 4, (0, 1), 6), (5, 2, (0,), 4)])
def test_simulator_matches_dense_reference(implementation: str, use_light_cone: bool,
                                           n_qubits: int, n_layers: int,
                                           measured: tuple[int, ...], n_features: int) -> None:
    options = CIRCUIT_OPTIONS[implementation]
    if n_qubits % options.get('block_size', 1):
        pytest.skip('block size does not divide the qubits')
    if options['method'] == 'kernel':
        assert_kernel_builds(F64)
    generator = torch.Generator().manual_seed(11)
    circuit = ReuploadingCircuit(n_qubits, n_layers, n_features, measured, dtype=F64,
                                 generator=generator, use_light_cone=use_light_cone, **options)
    x = torch.randn(2, n_features, dtype=F64, generator=generator)
    got = circuit(x)
    want = cached_reference(n_qubits, n_layers, measured, n_features)
    assert torch.allclose(got, want, atol=TOLERANCE)


def assert_kernel_builds(dtype: torch.dtype) -> None:
    """Require the C kernel wherever there is a C compiler (elsewhere circuits fall back)."""
    if kernel.compiler() is not None:
        assert kernel.available(dtype), kernel._FAILURES.get(dtype)


@functools.cache
def cached_reference(n_qubits: int, n_layers: int, measured: tuple[int, ...],
                     n_features: int) -> torch.Tensor:
    """Dense reference of the seeded circuit above (its weights do not depend on options)."""
    generator = torch.Generator().manual_seed(11)
    circuit = ReuploadingCircuit(n_qubits, n_layers, n_features, measured, dtype=F64,
                                 generator=generator)
    x = torch.randn(2, n_features, dtype=F64, generator=generator)
    return torch.stack([reference_expectations(circuit, sample) for sample in x])


def test_light_cone_and_blocks_agree_in_gradient() -> None:
    x = torch.randn(3, 8, dtype=F64, generator=torch.Generator().manual_seed(2))
    assert_kernel_builds(F64)
    results = []
    for method, block_size, cone in (('blocks', 1, False), ('blocks', 2, True),
                                     ('blocks', 4, True), ('halves', None, True),
                                     ('kernel', None, True), ('kernel', None, False)):
        circuit = ReuploadingCircuit(8, 4, 8, (0,), dtype=F64, block_size=block_size,
                                     use_light_cone=cone, method=method,
                                     generator=torch.Generator().manual_seed(3))
        inputs = x.clone().requires_grad_(True)
        circuit(inputs).sum().backward()
        results.append([inputs.grad, *[p.grad for p in circuit.parameters()]])
    for other in results[1:]:
        for got, want in zip(other, results[0]):
            assert torch.allclose(got, want, atol=TOLERANCE)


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


# ----------------------------------------------------------------------------- PennyLane

@pytest.fixture
def qml():
    """PennyLane, for the tests that compare with it (skipped where it is not installed)."""
    return pytest.importorskip('pennylane')


ROTATIONS = {'X': 'RX', 'Y': 'RY', 'Z': 'RZ'}


def pennylane_expectations(qml, circuit: ReuploadingCircuit,
                           x: torch.Tensor) -> torch.Tensor:
    """Run the same circuit, written independently in PennyLane (default.qubit, backprop)."""
    q, layers, f = circuit.n_qubits, circuit.n_layers, circuit.n_features
    device = qml.device('default.qubit', wires=q)

    @qml.qnode(device, interface='torch', diff_method='backprop')
    def run(inputs, initial_weights, weights, lambdas):
        for wire in range(q):
            qml.RX(initial_weights[wire, 0], wires=wire)
            qml.RY(initial_weights[wire, 1], wires=wire)
            qml.RZ(initial_weights[wire, 2], wires=wire)
        for layer in range(layers):
            for wire in range(q):
                for k in range(f):
                    gate = getattr(qml, ROTATIONS[ENCODING_AXES[k % 3]])
                    gate(lambdas[layer, wire, k] * inputs[:, (wire + k) % f], wires=wire)
            for wire in range(q):
                qml.RX(weights[layer, wire, 0], wires=wire)
                qml.RY(weights[layer, wire, 1], wires=wire)
                qml.RZ(weights[layer, wire, 2], wires=wire)
            for wire in range(q):
                qml.CZ(wires=[wire, (wire + 1) % q])
        return [qml.expval(qml.PauliZ(wire)) for wire in circuit.measured]

    values = run(x, circuit.initial_weights, circuit.weights, circuit.lambdas)
    return torch.stack(list(values), dim=1)


def pennylane_actor(qml, actor: torch.nn.Module, obs: torch.Tensor) -> torch.Tensor:
    """Run the actor with its circuit through PennyLane (same pre-layer and head)."""
    features = actor.pre_layer(actor.input_scaling(obs))
    expectations = pennylane_expectations(qml, actor.circuit, features)
    return actor.action_bias + actor.action_scale * expectations * actor.output_weights


def pennylane_critic(qml, critic: torch.nn.Module, obs: torch.Tensor,
                     action: torch.Tensor) -> torch.Tensor:
    """Run the critic with its circuit through PennyLane (same normalisation and head)."""
    normalised = (action - critic.action_bias) / critic.action_scale
    features = critic.pre_layer(critic.input_scaling(torch.cat([obs, normalised], dim=1)))
    return pennylane_expectations(qml, critic.circuit, features) * critic.output_weights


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
    return obs, 10.0 * torch.rand(batch, 2, dtype=F64, generator=generator)


@pytest.mark.parametrize('name', ['q_4_3', 'q_8_5', 'h_4_3'])
@pytest.mark.parametrize('role', ['actor', 'critic'])
def test_matches_pennylane_default_qubit(qml, name: str, role: str) -> None:
    actor, critic = build_actor_critic(name, dtype=F64,
                                       generator=torch.Generator().manual_seed(5))
    obs, action = random_batch(4, 6)
    with torch.no_grad():  # non-trivial output weights so that their gradient is tested too
        for module in (actor, critic):
            module.output_weights.copy_(torch.linspace(0.7, 1.3, module.output_weights.numel()))
    if role == 'actor':
        module, inputs = actor, [obs]
        forwards = (actor, lambda o: pennylane_actor(qml, actor, o))
        weights = torch.tensor([[0.3, -0.8]], dtype=F64)
    else:
        module, inputs = critic, [obs, action]
        forwards = (critic, lambda o, a: pennylane_critic(qml, critic, o, a))
        weights = torch.tensor([[1.0]], dtype=F64)
    # ours is the default method, the C kernel: check that it is what ran, in float64
    assert module.circuit.method == circuit_module.DEFAULT_METHOD == 'kernel'
    assert_kernel_builds(F64)
    ran = []
    hook = module.circuit.register_forward_hook(
        lambda _module, _inputs, output: ran.append((type(output.grad_fn).__name__,
                                                     output.dtype)))
    ours = outputs_and_gradients(module, inputs, forwards[0], weights)
    hook.remove()
    if kernel.compiler() is not None:
        assert ran == [('KernelCircuitFunctionBackward', F64)], ran
    theirs = outputs_and_gradients(module, inputs, forwards[1], weights)
    assert len(ours) == len(theirs)
    for index, (got, want) in enumerate(zip(ours, theirs)):
        assert got.shape == want.shape, index
        assert torch.allclose(got, want, atol=TOLERANCE, rtol=0.0), (
            index, (got - want).abs().max().item())



@pytest.mark.parametrize('device_name', ['default.qubit', 'lightning.qubit'])
@pytest.mark.parametrize('own,method', [('qrl_nav', 'kernel'), ('qrl_nav_torch', 'blocks')])
def test_bench_pennylane_circuit_matches_ours(qml, device_name: str, own: str,
                                              method: str) -> None:
    from qrl_nav.bench import build_backend

    ours, _ = build_backend('q_4_3', own, compile=False)
    assert ours.circuit.method == method and not ours.circuit.compile
    theirs, _ = build_backend('q_4_3', device_name, compile=False)
    obs, _ = random_batch(3, 4)
    obs = obs.float()
    assert torch.allclose(ours(obs), theirs(obs), atol=1e-4)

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
