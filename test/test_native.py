# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The C library cache refuses what it did not build; the ctypes calls check every array."""

import copy
import gc
import json
import os
from pathlib import Path
import pickle
import shutil
import stat
import subprocess
import sys
import textwrap

import pytest
import torch

from qrl_nav.learner import optim
from qrl_nav.models import kernel, native
from qrl_nav.models.circuit import ReuploadingCircuit
from qrl_nav.models.stacked import StackedCircuit

REPOSITORY = Path(__file__).resolve().parents[1]
F64 = torch.float64
OTHER_UID = 65534  # nobody
PLANTED = """
    #include <stdio.h>
    /* Runs when the library is loaded: the marker proves that it was. */
    __attribute__((constructor)) static void planted(void) {
      FILE *marker = fopen("%s", "w");
      if (marker) fclose(marker);
    }
    int qrl_lanes(void) { return 1; }
"""


@pytest.fixture(autouse=True)
def private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Give each test a fresh cache folder (only its own builds land there)."""
    cache = tmp_path / 'home' / 'cache'
    monkeypatch.setenv('QRL_NAV_CACHE', str(cache))
    monkeypatch.delenv('CC', raising=False)
    if native.compiler() is None or shutil.which('gcc') is None:
        pytest.skip('no C compiler here')
    return cache


def mode_of(path: Path) -> int:
    return stat.S_IMODE(os.lstat(path).st_mode)


def plant(path: Path, marker: Path) -> None:
    """Compile a library whose loading creates ``marker``, at ``path``."""
    source = path.parent / 'planted.c'
    source.write_text(textwrap.dedent(PLANTED % marker))
    subprocess.run(['gcc', '-shared', '-fPIC', '-o', str(path), str(source)], check=True)
    source.unlink()


def kernel_path(dtype: torch.dtype = F64) -> Path:
    """Return the cache name the circuit kernel's first build of ``dtype`` takes."""
    return native.library_path('circuit_kernel', kernel.SOURCE, native.compiler(),
                               kernel.FLAGS + kernel.VARIANTS[dtype], native.cpu_signature())


# ----------------------------------------------------------------------------- the cache

def test_a_new_cache_folder_is_private_and_builds_leave_one_file(private_cache: Path) -> None:
    library = native.build_and_load('adam_kernel', optim.SOURCE, [optim.FLAGS])
    assert mode_of(private_cache) == 0o700
    built = list(private_cache.iterdir())
    assert len(built) == 1 and built[0].name.startswith('adam_kernel_'), built  # no scratch
    assert mode_of(built[0]) == native.LIBRARY_MODE
    assert library.qrl_adam is not None


def test_a_build_is_never_group_writable_whatever_the_umask(private_cache: Path) -> None:
    previous = os.umask(0o000)
    try:
        native.build_and_load('adam_kernel', optim.SOURCE, [optim.FLAGS])
    finally:
        os.umask(previous)
    assert [mode_of(path) for path in private_cache.iterdir()] == [native.LIBRARY_MODE]
    assert mode_of(private_cache) & native.UNSAFE_BITS == 0


@pytest.mark.parametrize('mode', [0o775, 0o757, 0o777])
def test_a_cache_folder_writable_by_others_is_refused(private_cache: Path, mode: int) -> None:
    private_cache.mkdir(parents=True)
    private_cache.chmod(mode)
    with pytest.raises(native.NativeUnavailable,
                       match=rf'kernel cache .*cache is writable by group or others '
                             rf'\(mode {mode:#o}\).*chmod 700'):
        native.build_and_load('adam_kernel', optim.SOURCE, [optim.FLAGS])
    with pytest.raises(kernel.KernelUnavailable, match='writable by group or others'):
        kernel._build(F64)
    assert list(private_cache.iterdir()) == []  # nothing built there either


def test_a_cache_folder_of_another_user_is_refused(private_cache: Path) -> None:
    if os.geteuid() != 0:
        pytest.skip('giving a folder to another user needs root')
    private_cache.mkdir(parents=True, mode=0o700)
    os.chown(private_cache, OTHER_UID, OTHER_UID)
    with pytest.raises(kernel.KernelUnavailable,
                       match=rf'belongs to uid {OTHER_UID}, not to this user'):
        kernel._build(F64)


@pytest.mark.parametrize('attack', ['group_writable', 'world_writable', 'other_owner',
                                    'symlink'])
def test_a_planted_library_is_refused_and_nothing_is_loaded(
        private_cache: Path, tmp_path: Path, attack: str) -> None:
    native.private_cache_dir()
    target, marker = kernel_path(), tmp_path / 'loaded'
    if attack == 'symlink':
        elsewhere = tmp_path / 'elsewhere.so'
        plant(elsewhere, marker)
        target.symlink_to(elsewhere)
        expected = 'not a regular file'
    else:
        plant(target, marker)
        if attack == 'other_owner':
            if os.geteuid() != 0:
                pytest.skip('giving a file to another user needs root')
            os.chown(target, OTHER_UID, OTHER_UID)
            expected = f'belongs to uid {OTHER_UID}'
        else:
            target.chmod(0o775 if attack == 'group_writable' else 0o757)
            expected = 'writable by group or others'
    with pytest.raises(kernel.KernelUnavailable,
                       match=rf'refusing to load .*{target.name}.*{expected}.*remove it'):
        kernel._build(F64)
    assert not marker.exists(), 'the planted library was loaded'
    # by path (a link's target too): the real cache's kernel of the same name may be mapped
    planted_paths = {str(target), str(target.resolve())}
    assert not any(path in line for line in Path('/proc/self/maps').read_text().splitlines()
                   for path in planted_paths)


def test_a_refused_library_falls_back_to_torch_with_the_reason(private_cache: Path,
                                                               tmp_path: Path) -> None:
    """In a fresh process a circuit warns once, naming the refusal, and runs 'blocks'."""
    native.private_cache_dir()
    target, marker = kernel_path(), tmp_path / 'loaded'
    plant(target, marker)
    target.chmod(0o777)
    code = """
        import json, warnings
        import torch
        from qrl_nav.models.circuit import ReuploadingCircuit
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            circuit = ReuploadingCircuit(3, 2, 4, (0,), dtype=torch.float64, method='kernel')
            circuit(torch.ones(2, 4, dtype=torch.float64))
        print(json.dumps([str(w.message) for w in caught]))
    """
    result = subprocess.run([sys.executable, '-c', textwrap.dedent(code)], cwd=REPOSITORY,
                            capture_output=True, text=True, timeout=120, check=True)
    messages = json.loads(result.stdout.strip().splitlines()[-1])
    assert len(messages) == 1 and 'refusing to load' in messages[0], messages
    assert not marker.exists()


# ----------------------------------------------------------------------------- $CC

@pytest.mark.parametrize('text,words', [
    ('gcc -m64', ['gcc', '-m64']),
    ("'/usr/bin/gcc' -m64  -pipe", ['/usr/bin/gcc', '-m64', '-pipe']),
])
def test_cc_splits_like_a_shell(monkeypatch: pytest.MonkeyPatch, text: str,
                                words: list[str]) -> None:
    monkeypatch.setenv('CC', text)
    assert native.compiler() == words


def test_a_blank_cc_means_the_default_compiler(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv('CC', '   ')
    assert native.compiler()[0] in ('cc', 'gcc', 'clang')


def test_cc_with_an_open_quote_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv('CC', "gcc '-m64")
    with pytest.raises(kernel.KernelUnavailable, match=r'\$CC=.*does not split'):
        kernel._build(F64)


def test_cc_with_flags_builds_the_kernel_and_it_computes_the_same(private_cache: Path) -> None:
    code = """
        import json
        import torch
        from qrl_nav.models import kernel
        from qrl_nav.models.circuit import ReuploadingCircuit
        circuit = ReuploadingCircuit(3, 2, 4, (0, 2), dtype=torch.float64, method='kernel',
                                     generator=torch.Generator().manual_seed(3))
        values = circuit(torch.linspace(-2, 2, 8, dtype=torch.float64).view(2, 4))
        print(json.dumps({'values': values.tolist(), 'failures': list(kernel._FAILURES)}))
    """
    env = {**os.environ, 'CC': 'gcc -m64', 'QRL_NAV_CACHE': str(private_cache)}
    result = subprocess.run([sys.executable, '-c', textwrap.dedent(code)], cwd=REPOSITORY,
                            env=env, capture_output=True, text=True, timeout=300, check=True)
    flagged = json.loads(result.stdout.strip().splitlines()[-1])
    assert flagged['failures'] == []
    assert [path.name.startswith('circuit_kernel_') for path in private_cache.iterdir()] == [
        True]
    circuit = ReuploadingCircuit(3, 2, 4, (0, 2), dtype=F64, method='blocks',
                                 generator=torch.Generator().manual_seed(3))
    reference = circuit(torch.linspace(-2, 2, 8, dtype=F64).view(2, 4))
    assert torch.allclose(torch.tensor(flagged['values'], dtype=F64), reference, atol=1e-12)


# ----------------------------------------------------------------------------- shapes

@pytest.fixture
def built_kernel(monkeypatch: pytest.MonkeyPatch) -> None:
    """Use the kernel of the user's cache (built once per machine, like the other tests)."""
    monkeypatch.delenv('QRL_NAV_CACHE')
    if not kernel.available(F64):
        pytest.fail(kernel._FAILURES.get(F64))


def kernel_circuit(**options) -> ReuploadingCircuit:
    return ReuploadingCircuit(3, 2, 4, (0, 1), dtype=F64, method='kernel',
                              generator=torch.Generator().manual_seed(3), **options)


def corrupt(module: torch.nn.Module, name: str, value: torch.Tensor) -> None:
    """Swap a parameter's data or a buffer behind the module's back."""
    if name in dict(module.named_parameters()):
        getattr(module, name).data = value
    else:
        setattr(module, name, value)


BAD_ARRAYS = [
    ('lambdas', torch.zeros(1, 3, 4, dtype=F64), r'lambdas has shape \(1, 3, 4\), '
                                                 r'expected \(2, 3, 4\)'),
    ('weights', torch.zeros(2, 3, 4, dtype=F64), r'weights has shape \(2, 3, 4\), '
                                                 r'expected \(2, 3, 3\)'),
    ('initial_weights', torch.zeros(3, 3, dtype=torch.float32),
     r'initial_weights is torch\.float32, expected torch\.float64'),
    ('kernel_cones', torch.zeros(1, dtype=torch.int32), r'kernel_cones has shape \(1,\), '
                                                        r'expected \(3,\)'),
    ('kernel_cones', torch.zeros(3, dtype=torch.int64), r'kernel_cones is torch\.int64'),
    ('kernel_axes', torch.tensor([0, 1, 2, 7], dtype=torch.int32), r'kernel_axes .* must be'),
    ('kernel_measured', torch.tensor([0, 5], dtype=torch.int32),
     r'kernel_measured \[0, 5\] must be in 0\.\.2'),
    ('kernel_measured', torch.tensor([0], dtype=torch.int32),
     r'kernel_measured has shape \(1,\), expected \(2,\)'),
    ('cz_signs', torch.ones(4, dtype=F64), r'cz_signs has shape \(4,\), expected \(8,\)'),
    ('cz_signs', torch.ones(16, dtype=F64)[::2], r'cz_signs must be a contiguous'),
]


@pytest.mark.parametrize('name,value,message', BAD_ARRAYS)
@pytest.mark.parametrize('grad', [False, True])
def test_a_wrong_array_is_a_value_error_naming_it(built_kernel: None, name: str,
                                                  value: torch.Tensor, message: str,
                                                  grad: bool) -> None:
    module = kernel_circuit()
    corrupt(module, name, value)
    x = torch.ones(5, 4, dtype=F64, requires_grad=grad)
    with torch.set_grad_enabled(grad), pytest.raises(ValueError, match=message):
        kernel.simulate_kernel(module, x)


@pytest.mark.parametrize('name,value,message', BAD_ARRAYS)
def test_an_array_that_breaks_after_a_good_call_is_still_named(built_kernel: None, name: str,
                                                                value: torch.Tensor,
                                                                message: str) -> None:
    # a circuit keeps the checked sizes and buffers of its last call (kernel._plan)
    module = kernel_circuit()
    x = torch.ones(5, 4, dtype=F64)
    kernel.simulate_kernel(module, x)
    corrupt(module, name, value)
    with pytest.raises(ValueError, match=message):
        kernel.simulate_kernel(module, x)


def test_a_buffer_written_in_place_after_a_good_call_is_checked_again(
        built_kernel: None) -> None:
    module = kernel_circuit()
    x = torch.ones(5, 4, dtype=F64)
    before = kernel.simulate_kernel(module, x)
    module.kernel_measured[1] = 5
    with pytest.raises(ValueError, match=r'kernel_measured \[0, 5\] must be in 0\.\.2'):
        kernel.simulate_kernel(module, x)
    module.kernel_measured[1] = 1
    assert torch.equal(kernel.simulate_kernel(module, x), before)
    assert kernel.simulate_kernel(module, torch.ones(7, 4, dtype=F64)).shape == (7, 2)


@pytest.mark.parametrize('move', ['share_memory', 'data_swap'])
def test_a_buffer_whose_data_moves_gets_a_new_plan(built_kernel: None, move: str) -> None:
    """The same tensor objects, the same versions, new storage: C must read the new one."""
    module = kernel_circuit()
    x = torch.ones(5, 4, dtype=F64)
    before = kernel.simulate_kernel(module, x)
    old = [getattr(module, name).data_ptr() for name in kernel.BUFFERS]
    if move == 'share_memory':
        module.share_memory()
    else:
        for name in kernel.BUFFERS:
            buffer = getattr(module, name)
            buffer.data = buffer.data.clone()
    new = [getattr(module, name).data_ptr() for name in kernel.BUFFERS]
    assert all(a != b for a, b in zip(old, new)), 'the move left a buffer where it was'
    assert torch.equal(kernel.simulate_kernel(module, x), before)
    plan = vars(module)['_kernel_plan']
    assert list(plan.sizes[-3:]) + [plan.signs] == new


def test_a_copied_or_pickled_circuit_makes_its_own_plan(built_kernel: None) -> None:
    module = kernel_circuit()
    x = torch.ones(5, 4, dtype=F64)
    expected = kernel.simulate_kernel(module, x)
    assert vars(module).get('_kernel_plan') is not None
    copies = [copy.deepcopy(module), pickle.loads(pickle.dumps(module))]
    del module
    gc.collect()  # the original's buffers are gone: a copy must not use their addresses
    for other in copies:
        assert vars(other).get('_kernel_plan') is None
        assert torch.equal(kernel.simulate_kernel(other, x), expected)


@pytest.mark.parametrize('shape', [(5, 3), (2, 5, 4), (5,)])
def test_a_wrong_input_shape_is_a_value_error(built_kernel: None, shape: tuple) -> None:
    with pytest.raises(ValueError, match=r'circuit kernel: x has shape'):
        kernel.simulate_kernel(kernel_circuit(), torch.ones(shape, dtype=F64))


def test_the_stack_size_passed_to_c_matches_every_array(built_kernel: None) -> None:
    stack = StackedCircuit([kernel_circuit(), kernel_circuit()])
    good = torch.ones(2, 5, 4, dtype=F64)
    assert kernel.simulate_kernel(stack, good).shape == (2, 5, 2)
    with pytest.raises(ValueError, match=r'x has shape \(3, 5, 4\), expected \(2, 5, 4\)'):
        kernel.simulate_kernel(stack, torch.ones(3, 5, 4, dtype=F64))
    stack.networks = 3  # the size C would loop over, no longer that of the weights
    with pytest.raises(ValueError, match=r'lambdas has shape \(2, 2, 3, 4\), '
                                         r'expected \(3, 2, 3, 4\)'):
        kernel.simulate_kernel(stack, torch.ones(3, 5, 4, dtype=F64, requires_grad=True))


def test_the_backward_checks_its_arrays_too(built_kernel: None) -> None:
    module = kernel_circuit()
    x = torch.ones(5, 4, dtype=F64, requires_grad=True)
    output = kernel.simulate_kernel(module, x)
    module.n_layers = 3  # the sizes C would be given no longer describe the saved arrays
    with pytest.raises(ValueError, match='circuit kernel: lambdas has shape'):
        output.sum().backward()


def test_the_c_adam_checks_sizes_and_layouts() -> None:
    fused = optim.fused_adam()
    if fused is None:
        pytest.skip(optim._STATE.get('reason'))
    tensors = [torch.zeros(10) for _ in range(4)]
    optim._adam_kernel(*fused, *tensors, 1.0, 1e-3, 0.9, 0.999, 1e-8)  # the right sizes run
    for index, name in enumerate(('param', 'grad', 'exp_avg', 'exp_avg_sq')):
        short = list(tensors)
        short[index] = torch.zeros(9)
        # C steps param.numel() elements of each: the first other tensor is then too long
        message = (rf'{name} has 9 elements, expected 10' if index else
                   r'grad has 10 elements, expected 9')
        with pytest.raises(ValueError, match=rf'C Adam: {message}'):
            optim._adam_kernel(*fused, *short, 1.0, 1e-3, 0.9, 0.999, 1e-8)
    strided = list(tensors)
    strided[1] = torch.zeros(20)[::2]
    with pytest.raises(ValueError, match='C Adam: grad must be a contiguous float32'):
        optim._adam_kernel(*fused, *strided, 1.0, 1e-3, 0.9, 0.999, 1e-8)
    doubles = [torch.zeros(10, dtype=F64)] + tensors[1:]
    with pytest.raises(ValueError, match='C Adam: param must be a contiguous float32'):
        optim._adam_kernel(*fused, *doubles, 1.0, 1e-3, 0.9, 0.999, 1e-8)
