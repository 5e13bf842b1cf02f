# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The fused C circuit kernel: gradients, dtypes, batching, wrappers, fallback, build cache."""

import json
import os
from pathlib import Path
import subprocess
import sys
import textwrap

import pytest
import torch

from qrl_nav.models import kernel
from qrl_nav.models.circuit import ReuploadingCircuit
from qrl_nav.models.zoo import build_actor_critic

F32, F64 = torch.float32, torch.float64
TOLERANCE = 1e-10
PARAMETERS = ('lambdas', 'weights', 'initial_weights')
REPOSITORY = Path(__file__).resolve().parents[1]


@pytest.fixture(scope='module', autouse=True)
def kernel_builds() -> None:
    """Skip where there is no C compiler at all; anywhere else require the kernel to build."""
    if kernel.compiler() is None:
        pytest.skip('no C compiler: the circuit kernel cannot be built here')
    for dtype in (F32, F64):
        assert kernel.available(dtype), kernel._FAILURES.get(dtype)


def circuit(method: str, *, dtype: torch.dtype = F64, n_qubits: int = 3, n_layers: int = 2,
            n_features: int = 4, measured: tuple[int, ...] = (0, 1), seed: int = 3,
            **options: str) -> ReuploadingCircuit:
    """Build a seeded circuit (its weights do not depend on the method or the options)."""
    return ReuploadingCircuit(n_qubits, n_layers, n_features, measured, dtype=dtype,
                              method=method, generator=torch.Generator().manual_seed(seed),
                              **options)


GATE_OPTIONS = [{'layer0': 'entangled', 'encoding': 'xyz'},
                {'layer0': 'rotations', 'encoding': 'x'},
                {'layer0': 'entangled', 'encoding': 'z'}]
"""The default and two others; the PennyLane reference covers every pair."""


def inputs(batch: int, n_features: int, *, dtype: torch.dtype = F64, seed: int = 4):
    """Seeded inputs with a spread comparable to scaled observations."""
    return 2.0 * torch.randn(batch, n_features, dtype=dtype,
                             generator=torch.Generator().manual_seed(seed))


def values_and_gradients(module: ReuploadingCircuit, x: torch.Tensor) -> list[torch.Tensor]:
    """Output, then gradients of a weighted sum w.r.t. the input and every parameter.

    The weights differ per measured qubit, not per sample, so that a sample's input gradient
    does not depend on the batch around it.
    """
    leaf = x.clone().requires_grad_(True)
    module.zero_grad()
    output = module(leaf)
    (output * torch.linspace(-1.0, 1.5, output.shape[1], dtype=output.dtype)).sum().backward()
    return [output.detach(), leaf.grad, *[parameter.grad.clone()
                                          for parameter in module.parameters()]]


def assert_all_close(got: list[torch.Tensor], want: list[torch.Tensor], **tolerances) -> None:
    assert len(got) == len(want)
    for index, (left, right) in enumerate(zip(got, want)):
        assert left.shape == right.shape, index
        assert torch.allclose(left, right, **tolerances), (
            index, (left - right).abs().max().item())


# ----------------------------------------------------------------------------- gradients

@pytest.mark.parametrize('options', GATE_OPTIONS)
@pytest.mark.parametrize('batch', [1, 5, 17])
def test_gradcheck(batch: int, options: dict) -> None:
    """Adjoint gradients w.r.t. inputs and all parameters against finite differences."""
    module = circuit('kernel', **options)
    lanes = kernel.library(F64).qrl_lanes()
    assert batch == 1 or batch % lanes, 'the batch should leave a partial chunk of lanes'

    def run(x, lambdas, weights, initial_weights):
        tensors = {'lambdas': lambdas, 'weights': weights, 'initial_weights': initial_weights}
        return torch.func.functional_call(module, tensors, (x,))

    arguments = [inputs(batch, 4).requires_grad_(True),
                 *[getattr(module, name).detach().clone().requires_grad_(True)
                   for name in PARAMETERS]]
    assert torch.autograd.gradcheck(run, arguments, eps=1e-6, atol=1e-7)
    # and without the input's gradient (the critic's targets, the actor's parameters only)
    arguments[0].requires_grad_(False)
    assert torch.autograd.gradcheck(run, arguments, eps=1e-6, atol=1e-7)


def test_no_grad_forward_matches_grad_forward() -> None:
    module, x = circuit('kernel', n_qubits=5, n_layers=3), inputs(9, 4)
    with torch.no_grad():
        plain = module(x)
    assert plain.grad_fn is None
    assert torch.equal(plain, module(x).detach())


def test_states_forward_and_backward_are_the_autograd_nodes() -> None:
    """forward_states / backward_states (the learner's path) give autograd's values to the bit."""
    module, x = circuit('kernel', n_qubits=5, n_layers=3), inputs(9, 4)
    weights = torch.linspace(-1.0, 1.5, 2, dtype=x.dtype)
    want = values_and_gradients(module, x)
    with torch.no_grad():
        output, states = kernel.forward_states(module, x)
        grads = {name: torch.zeros_like(getattr(module, name)) for name in PARAMETERS}
        grad_x = kernel.backward_states(module, states, weights.expand_as(output).contiguous(),
                                        input_grad=True, grads=list(grads.values()))
    order = [name for name, _ in module.named_parameters()]  # values_and_gradients' order
    got = [output, grad_x, *[grads[name] for name in order]]
    assert all(torch.equal(a, b) for a, b in zip(got, want, strict=True))
    assert kernel.backward_states(module, states, weights.expand_as(output).contiguous(),
                                  input_grad=False, grads=None) is None


def test_a_weight_step_between_the_passes_is_an_error() -> None:
    module, x = circuit('kernel'), inputs(5, 4)
    with torch.no_grad():
        output, states = kernel.forward_states(module, x)
        module.weights.add_(0.1)  # the saved final states no longer belong to these weights
        with pytest.raises(RuntimeError, match='changed in place between forward_states and '
                                               'backward_states'):
            kernel.backward_states(module, states, torch.ones_like(output), input_grad=False,
                                   grads=None)


@pytest.mark.parametrize('options', GATE_OPTIONS)
@pytest.mark.parametrize('n_qubits,n_layers,n_features,measured', [
    (12, 3, 8, (0, 1)), (12, 3, 6, (5,)), (7, 4, 9, (3, 0, 6))])
def test_bigger_circuits_match_blocks(n_qubits: int, n_layers: int, n_features: int,
                                      measured: tuple[int, ...], options: dict) -> None:
    shape = {'n_qubits': n_qubits, 'n_layers': n_layers, 'n_features': n_features,
             'measured': measured, **options}
    x = inputs(11, n_features)
    assert_all_close(values_and_gradients(circuit('kernel', **shape), x),
                     values_and_gradients(circuit('blocks', **shape), x), atol=TOLERANCE,
                     rtol=0.0)


@pytest.mark.parametrize('options', GATE_OPTIONS)
def test_float32_kernel_matches_float64_blocks(options: dict) -> None:
    shape = {'n_qubits': 8, 'n_layers': 4, 'n_features': 8, 'measured': (0, 1), **options}
    single = circuit('kernel', dtype=F32, **shape)
    double = circuit('blocks', **shape)
    # the same float32-representable weights and inputs: only the arithmetic differs
    double.load_state_dict({key: value.double() for key, value in single.state_dict().items()})
    x = inputs(21, 8, dtype=F32)
    got = values_and_gradients(single, x)
    assert all(tensor.dtype == F32 for tensor in got)
    want = values_and_gradients(double, x.double())
    assert_all_close([tensor.double() for tensor in got], want, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize('layer0', ['entangled', 'rotations'])
@pytest.mark.parametrize('dtype', [F32, F64])
def test_samples_do_not_depend_on_the_batch(dtype: torch.dtype, layer0: str) -> None:
    """Sample i gives the same value and input gradient alone as in a batch of 37."""
    module = circuit('kernel', dtype=dtype, n_qubits=5, n_layers=3, measured=(2, 0),
                     layer0=layer0)
    x = inputs(37, 4, dtype=dtype)
    batched = values_and_gradients(module, x)[:2]
    alone = [values_and_gradients(module, x[i:i + 1])[:2] for i in range(37)]
    tolerance = 1e-6 if dtype == F32 else 1e-13
    for part in range(2):
        assert torch.allclose(batched[part], torch.cat([pair[part] for pair in alone]),
                              atol=tolerance, rtol=0.0), part


@pytest.mark.parametrize('name', ['q_4_3', 'h_4_3'])
def test_actor_critic_match_blocks(name: str) -> None:
    """The zoo's wrappers (pre-layer, heads, output weights) with either simulator."""
    obs = torch.rand(6, 6, dtype=F64, generator=torch.Generator().manual_seed(1))
    action = 10.0 * torch.rand(6, 2, dtype=F64, generator=torch.Generator().manual_seed(2))
    results = {}
    for method in ('kernel', 'blocks'):
        actor, critic = build_actor_critic(name, dtype=F64, method=method,
                                           generator=torch.Generator().manual_seed(5))
        assert actor.circuit.method == critic.circuit.method == method
        with torch.no_grad():
            for module in (actor, critic):
                module.output_weights.copy_(
                    torch.linspace(0.7, 1.3, module.output_weights.numel()))
        leaves = [obs.clone().requires_grad_(True), action.clone().requires_grad_(True)]
        actions = actor(leaves[0])
        values = critic(leaves[0], leaves[1])
        ((actions * torch.tensor([[0.3, -0.8]], dtype=F64)).sum() + values.sum()).backward()
        results[method] = [actions.detach(), values.detach(), *[leaf.grad for leaf in leaves],
                           *[p.grad for module in (actor, critic) for p in module.parameters()]]
    assert_all_close(results['kernel'], results['blocks'], atol=TOLERANCE, rtol=0.0)


def test_wrong_input_dtype_names_both_dtypes() -> None:
    with pytest.raises(ValueError, match=r'torch\.float32.*torch\.float64'):
        circuit('kernel')(inputs(3, 4, dtype=F32))
    with pytest.raises(ValueError, match=r'torch\.float64.*torch\.float32'):
        circuit('kernel', dtype=F32)(inputs(3, 4))


# ----------------------------------------------------------------------------- processes

def run_python(code: str, cache: Path, *arguments: str, **environment: str) -> dict:
    """Run code in a fresh interpreter (kernel.py's caches are per process); parse its JSON."""
    env = {**os.environ, 'QRL_NAV_CACHE': str(cache), **environment}
    command = [sys.executable, '-c', textwrap.dedent(code), *arguments]
    result = subprocess.run(command, cwd=REPOSITORY,
                            env=env, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


FALLBACK = """
    import json, warnings
    import torch
    from qrl_nav.models import kernel
    from qrl_nav.models.circuit import ReuploadingCircuit

    def run(method):
        circuit = ReuploadingCircuit(4, 3, 5, (0, 1), dtype=torch.float64, method=method,
                                     generator=torch.Generator().manual_seed(3))
        x = torch.randn(6, 5, dtype=torch.float64, generator=torch.Generator().manual_seed(4))
        x.requires_grad_(True)
        output = circuit(x)
        output.sum().backward()
        return [output.detach(), x.grad, *[p.grad for p in circuit.parameters()]]

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        fallback = run('kernel')
        again = run('kernel')
    blocks = run('blocks')
    print(json.dumps({
        'available': kernel.available(torch.float64),
        'warnings': [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)],
        'max_difference': max((a - b).abs().max().item() for a, b in zip(fallback, blocks)),
        'repeatable': all(torch.equal(a, b) for a, b in zip(fallback, again)),
    }))
"""


def test_without_a_compiler_the_circuit_warns_once_and_runs_blocks(tmp_path: Path) -> None:
    result = run_python(FALLBACK, tmp_path, CC='/nonexistent/cc')
    assert result['available'] is False
    assert len(result['warnings']) == 1, result['warnings']
    assert 'circuit kernel unavailable' in result['warnings'][0]
    assert result['max_difference'] == 0.0 and result['repeatable']
    assert list(tmp_path.iterdir()) == []


BUILD = """
    import json, sys
    import torch
    from qrl_nav.models import kernel
    from qrl_nav.models.circuit import ReuploadingCircuit

    values = []
    for dtype in [getattr(torch, name) for name in sys.argv[1:]]:
        circuit = ReuploadingCircuit(3, 2, 4, (0,), dtype=dtype, method='kernel',
                                     generator=torch.Generator().manual_seed(3))
        values.append(circuit(torch.ones(2, 4, dtype=dtype)).tolist())
    failures = {str(dtype): reason for dtype, reason in kernel._FAILURES.items()}
    print(json.dumps({'values': values, 'failures': failures}))
"""


def test_kernel_builds_once_per_dtype_and_is_reused(tmp_path: Path) -> None:
    def listing() -> dict[Path, int]:
        return {path: path.stat().st_mtime_ns for path in tmp_path.iterdir()}

    double = run_python(BUILD, tmp_path, 'float64')
    assert double['failures'] == {}
    first = listing()
    assert len(first) == 1, first  # no leftover build directory either
    both = run_python(BUILD, tmp_path, 'float32', 'float64')
    assert both['failures'] == {} and both['values'][1] == double['values'][0]
    second = listing()
    assert len(second) == 2 and {**second, **first} == second, (first, second)
    assert all(path.name.startswith('circuit_kernel_') and path.suffix == '.so'
               for path in second)
    assert run_python(BUILD, tmp_path, 'float32', 'float64') == both
    assert listing() == second  # reused: nothing built, nothing rewritten
