# SPDX-License-Identifier: Apache-2.0
"""
The circuit as one fused C kernel: forward and adjoint backward, loaded through ctypes.

``circuit_kernel.c`` simulates a whole batch per call with the samples in SIMD lanes and
differentiates it by the adjoint method (see its header), encoding trigonometry included.
It has no Python or torch dependency, so it builds in about two seconds with the system's
C compiler; the library is
built on first use for this machine (``-O3 -march=native``) and cached under
``$QRL_NAV_CACHE`` (default ``~/.cache/qrl_nav``), keyed by the source, the flags, the
compiler and the CPU, so a shared home directory never hands one CPU another's build.

:class:`KernelCircuitFunction` makes it an autograd node: ``x, lambdas, weights,
initial_weights -> <Z>``.
"""

import ctypes
import hashlib
import os
from pathlib import Path
import platform
import shutil
import subprocess
import tempfile
import threading

import torch

SOURCE = Path(__file__).with_name('circuit_kernel.c')
FLAGS = ('-O3', '-march=native', '-std=c11', '-shared', '-fPIC')
PORTABLE_FLAGS = ('-O3', '-std=c11', '-shared', '-fPIC')
"""Tried when a compiler refuses -march=native (the kernel is then slower, not wrong)."""
VARIANTS = {torch.float32: (), torch.float64: ('-DREAL_IS_DOUBLE',)}
MAX_QUBITS = 30
"""The light cone travels as one int32 bit mask per layer."""
_LIBRARIES: dict = {}
_FAILURES: dict = {}
_LOCK = threading.Lock()


class KernelUnavailable(RuntimeError):
    """The C kernel could not be built or loaded (no compiler, unsupported dtype, ...)."""


def cache_dir() -> Path:
    """Return where built libraries are kept (``$QRL_NAV_CACHE`` or ``~/.cache/qrl_nav``)."""
    root = os.environ.get('QRL_NAV_CACHE')
    if root:
        return Path(root)
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'qrl_nav'


def compiler() -> str | None:
    """Return the C compiler to use: ``$CC``, else the first of cc, gcc, clang found."""
    if os.environ.get('CC'):
        return os.environ['CC']
    for name in ('cc', 'gcc', 'clang'):
        if shutil.which(name):
            return name
    return None


def _cpu_signature() -> str:
    """Return the CPU's model and feature flags (what -march=native compiles for)."""
    try:
        lines = Path('/proc/cpuinfo').read_text().splitlines()
    except OSError:
        return platform.processor()
    wanted = [line for line in lines if line.startswith(('model name', 'flags', 'Features'))]
    return '\n'.join(sorted(set(wanted)))


def _library_path(cc: str, flags: tuple[str, ...]) -> Path:
    version = subprocess.run([cc, '--version'], capture_output=True, text=True, check=False)
    key = hashlib.sha256('\0'.join([SOURCE.read_text(), cc, version.stdout, *flags,
                                    platform.machine(), _cpu_signature()]).encode())
    return cache_dir() / f'circuit_kernel_{key.hexdigest()[:16]}.so'


def _compile(cc: str, flags: tuple[str, ...], path: Path) -> str | None:
    """Build the library at ``path``; return the compiler's complaint, or None."""
    path.parent.mkdir(parents=True, exist_ok=True)
    # build beside the target, then rename: concurrent processes never load a half file
    with tempfile.TemporaryDirectory(dir=path.parent) as scratch:
        built = Path(scratch) / path.name
        result = subprocess.run([cc, *flags, '-o', str(built), str(SOURCE), '-lm'],
                                capture_output=True, text=True, check=False)
        if result.returncode != 0:
            return result.stderr.strip()
        os.replace(built, path)
    return None


def _build(dtype: torch.dtype) -> ctypes.CDLL:
    if dtype not in VARIANTS:
        raise KernelUnavailable(f'the C kernel handles float32 and float64, not {dtype}')
    cc = compiler()
    if cc is None:
        raise KernelUnavailable('no C compiler (cc, gcc or clang, or $CC) was found')
    errors = []
    for base in (FLAGS, PORTABLE_FLAGS):
        flags = base + VARIANTS[dtype]
        path = _library_path(cc, flags)
        if path.exists():
            break
        error = _compile(cc, flags, path)
        if error is None:
            break
        errors.append(error)
    else:
        raise KernelUnavailable(f'{cc} failed to build {SOURCE.name}:\n{errors[0]}')
    library = ctypes.CDLL(str(path))
    # six sizes and layer0_ring, then pointers: measured, cones, axes, x, lambdas, weights,
    # initial, signs, ...
    header = [ctypes.c_int] * 7 + [ctypes.c_void_p] * 8
    library.qrl_forward.argtypes = header + [ctypes.c_void_p] * 2
    library.qrl_backward.argtypes = header + [ctypes.c_void_p] * 6
    library.qrl_forward.restype = library.qrl_backward.restype = ctypes.c_int
    library.qrl_lanes.restype = ctypes.c_int
    return library


def library(dtype: torch.dtype) -> ctypes.CDLL:
    """
    Return the kernel library for a dtype, building it on first use.

    :param dtype: torch.float32 or torch.float64
    :return: the loaded library
    :raises KernelUnavailable: when it cannot be built or loaded (the reason is kept, so a
        failed build is not retried in this process)
    """
    with _LOCK:
        if dtype in _FAILURES:
            raise KernelUnavailable(_FAILURES[dtype])
        if dtype not in _LIBRARIES:
            try:
                _LIBRARIES[dtype] = _build(dtype)
            except (KernelUnavailable, OSError) as error:
                _FAILURES[dtype] = str(error)
                raise KernelUnavailable(str(error)) from error
        return _LIBRARIES[dtype]


def available(dtype: torch.dtype = torch.float32) -> bool:
    """Return whether the kernel builds and loads here for ``dtype``."""
    try:
        library(dtype)
    except KernelUnavailable:
        return False
    return True


def _pointer(tensor: torch.Tensor | None) -> int | None:
    return None if tensor is None else tensor.data_ptr()


def _header(circuit, tensors: list[torch.Tensor]) -> list:
    """
    Return the leading arguments of both entry points.

    :param circuit: the circuit (or a stack of circuits of one shape)
    :param tensors: x, lambdas, weights, initial weights: contiguous, of the circuit's
        dtype, referenced until the call returns; stacked, each with a leading network axis
    :return: ctypes arguments
    """
    for tensor in tensors:
        if not tensor.is_contiguous():
            raise ValueError('the circuit kernel needs contiguous tensors')
    x = tensors[0]
    networks = x.shape[0] if x.dim() == 3 else 1
    return [networks, x.shape[-2], circuit.n_qubits, circuit.n_layers, circuit.n_features,
            len(circuit.measured), int(circuit.layer0 == 'entangled'),
            _pointer(circuit.kernel_measured), _pointer(circuit.kernel_cones),
            _pointer(circuit.kernel_axes), *[_pointer(t) for t in tensors],
            _pointer(circuit.cz_signs)]


def _check(status: int, what: str) -> None:
    if status != 0:
        raise MemoryError(f'the circuit kernel ran out of memory in its {what} pass')


class KernelCircuitFunction(torch.autograd.Function):
    """
    ``<Z>`` of a :class:`~qrl_nav.models.circuit.ReuploadingCircuit` as one autograd node.

    Forward in C, backward by the adjoint method in C; first-order gradients only.
    """

    @staticmethod
    def forward(ctx, x: torch.Tensor, lambdas: torch.Tensor, weights: torch.Tensor,
                initial_weights: torch.Tensor, circuit) -> torch.Tensor:
        tensors = _inputs(x, lambdas, weights, initial_weights)
        saved = None
        if any(ctx.needs_input_grad[:4]):
            lanes = library(x.dtype).qrl_lanes()
            # (N, chunks, 2**q, 2, lanes), without N for one network
            saved = torch.empty(*x.shape[:-2], -(-x.shape[-2] // lanes), 2 ** circuit.n_qubits,
                                2, lanes, dtype=x.dtype)
            ctx.circuit = circuit
            ctx.save_for_backward(*tensors, saved)
        return _forward(circuit, tensors, saved)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out: torch.Tensor):
        *tensors, saved = ctx.saved_tensors
        x, lambdas, weights, initial_weights = tensors
        lib = library(x.dtype)
        grad_out = grad_out.to(x.dtype).contiguous()
        grad_x = torch.zeros_like(x) if ctx.needs_input_grad[0] else None
        grads = [torch.zeros_like(t) for t in (lambdas, weights, initial_weights)]
        status = lib.qrl_backward(*_header(ctx.circuit, tensors), _pointer(saved),
                                  _pointer(grad_out), _pointer(grad_x),
                                  *[_pointer(g) for g in grads])
        _check(status, 'backward')
        return grad_x, *grads, None


def _inputs(*tensors: torch.Tensor) -> list[torch.Tensor]:
    """x, lambdas, weights, initial weights as the kernel reads them."""
    return [t.detach().contiguous() for t in tensors]


def _forward(circuit, tensors: list[torch.Tensor], saved: torch.Tensor | None) -> torch.Tensor:
    """Run qrl_forward; return <Z> of shape (..., B, m), the final states into ``saved``."""
    x = tensors[0]
    out = torch.empty(*x.shape[:-1], len(circuit.measured), dtype=x.dtype)
    _check(library(x.dtype).qrl_forward(*_header(circuit, tensors), _pointer(out),
                                        _pointer(saved)), 'forward')
    return out


def simulate_kernel(circuit, x: torch.Tensor) -> torch.Tensor:
    """
    Run the circuit through the C kernel.

    :param circuit: a ReuploadingCircuit, or a
        :class:`~qrl_nav.models.stacked.StackedCircuit` (parameters with a leading network
        axis N, one kernel call for all)
    :param x: (B, f) input features, float32 or float64, on the CPU; (N, B, f) for a stack
    :return: (B, len(measured)) expectation values, (N, B, len(measured)) for a stack,
        differentiable once
    """
    if x.device.type != 'cpu':
        raise KernelUnavailable(f'the circuit kernel runs on the CPU, got {x.device}')
    if circuit.n_qubits > MAX_QUBITS:
        raise KernelUnavailable(f'the circuit kernel handles up to {MAX_QUBITS} qubits, got '
                                f'{circuit.n_qubits}')
    if x.dtype != circuit.lambdas.dtype:
        raise ValueError(f"input dtype {x.dtype} differs from the circuit's "
                         f'{circuit.lambdas.dtype}')
    parameters = (circuit.lambdas, circuit.weights, circuit.initial_weights)
    if torch.is_grad_enabled() and (x.requires_grad or any(p.requires_grad for p in parameters)):
        return KernelCircuitFunction.apply(x, *parameters, circuit)
    # no graph to build: skip autograd's bookkeeping (target networks, action selection)
    return _forward(circuit, _inputs(x, *parameters), None)
