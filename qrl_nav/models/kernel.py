# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The circuit as one fused C kernel: forward and adjoint backward, loaded through ctypes.

``circuit_kernel.c`` simulates a whole batch per call with the samples in SIMD lanes and
differentiates it by the adjoint method (see its header), encoding trigonometry included.
It has no Python or torch dependency, so it builds in about two seconds with the system's
C compiler; the library is built on first use for this machine (``-O3 -march=native``) and
cached under ``$QRL_NAV_CACHE`` (default ``~/.cache/qrl_nav``), keyed by the source, the
flags, the compiler and the CPU, so a shared home directory never hands one CPU another's
build. :mod:`~qrl_nav.models.native` builds and loads it, from a private cache only.

C trusts the sizes it is given: every call checks the shape, dtype and layout of every
array it passes against those sizes, so a wrong tensor is a ValueError naming it and the
shape expected, never a read or write past a buffer. The sizes and the circuit's four
buffers are checked once and kept on the circuit (:class:`_Plan`) until a size attribute,
a buffer (replaced or written in place) or the input's shape changes; x, the weights and
the outputs are checked on every call.

:class:`KernelCircuitFunction` makes it an autograd node: ``x, lambdas, weights,
initial_weights -> <Z>``.
"""

import ctypes
import os
from pathlib import Path
import threading

import torch

from qrl_nav.models.native import (
    NativeUnavailable,
    build_and_load,
    cache_dir,
    compiler,
    cpu_signature,
)

__all__ = ['KernelCircuitFunction', 'KernelUnavailable', 'available', 'backward_states',
           'cache_dir', 'compiler', 'forward_states', 'library', 'simulate_kernel']

SOURCE = Path(__file__).with_name('circuit_kernel.c')
# -ffp-contract=off: no a * b + c fused into an FMA, so GCC and Clang (whose default fuses)
# round alike; GCC under -std=c11 already fused none (the same machine code either way)
FLAGS = ('-O3', '-march=native', '-std=c11', '-ffp-contract=off', '-shared', '-fPIC')
PORTABLE_FLAGS = ('-O3', '-std=c11', '-ffp-contract=off', '-shared', '-fPIC')
"""Tried when a compiler refuses -march=native (the kernel is then slower, not wrong)."""
VARIANTS = {torch.float32: (), torch.float64: ('-DREAL_IS_DOUBLE',)}
ARITHMETICS = ('canonical', 'portable', 'native')
"""``QRL_NAV_ARITHMETIC`` (see ``qrl_nav/__init__.py``): the kernel sums a batch's gradients
in AVX2's order (canonical, the default, and portable) or over its whole vector (native)."""
VECTOR_BYTES = ('32', '64')
"""``QRL_NAV_KERNEL_VECTOR_BYTES``: force the vector width (testing the canonical order)."""
MAX_QUBITS = 30
"""The light cone travels as one int32 bit mask per layer."""
MAX_C_INT = 2 ** 31 - 1
_LIBRARIES: dict = {}
_FAILURES: dict = {}
_LOCK = threading.Lock()


class KernelUnavailable(RuntimeError):
    """The C kernel could not be built or loaded (no compiler, unsupported dtype, ...)."""


def build_defines() -> tuple[str, ...]:
    """
    Return the kernel's build options from the environment (see the C file's header).

    :raises KernelUnavailable: naming a bad ``QRL_NAV_ARITHMETIC`` or
        ``QRL_NAV_KERNEL_VECTOR_BYTES`` and the allowed values
    """
    arithmetic = os.environ.get('QRL_NAV_ARITHMETIC', 'canonical')
    width = os.environ.get('QRL_NAV_KERNEL_VECTOR_BYTES')
    if arithmetic not in ARITHMETICS:
        raise KernelUnavailable(f'QRL_NAV_ARITHMETIC={arithmetic!r} is not one of '
                                f'{list(ARITHMETICS)}')
    if width is not None and width not in VECTOR_BYTES:
        raise KernelUnavailable(f'QRL_NAV_KERNEL_VECTOR_BYTES={width!r} is not one of '
                                f'{list(VECTOR_BYTES)}')
    return (('-DNATIVE_REDUCTION',) if arithmetic == 'native' else ()) + \
        ((f'-DVECTOR_BYTES={width}',) if width else ())


def arithmetic() -> dict:
    """
    Return what a run's summary records of its arithmetic.

    :return: ``{'arithmetic': QRL_NAV_ARITHMETIC, 'torch_cpu_capability': the kernels torch
        runs, 'mkl_cbwr': MKL_CBWR or None,
        'kernel_lanes': the loaded kernel's vector lanes, None where none was loaded}``
    """
    loaded = _LIBRARIES.get(torch.float32) or _LIBRARIES.get(torch.float64)
    return {'arithmetic': os.environ.get('QRL_NAV_ARITHMETIC', 'canonical'),
            'torch_cpu_capability': torch.backends.cpu.get_cpu_capability(),
            'mkl_cbwr': os.environ.get('MKL_CBWR'),
            'kernel_lanes': None if loaded is None else loaded.qrl_lanes()}


def _build(dtype: torch.dtype) -> ctypes.CDLL:
    if dtype not in VARIANTS:
        raise KernelUnavailable(f'the C kernel handles float32 and float64, not {dtype}')
    defines = build_defines()
    try:
        library = build_and_load('circuit_kernel', SOURCE,
                                 [base + VARIANTS[dtype] + defines
                                  for base in (FLAGS, PORTABLE_FLAGS)],
                                 cpu_signature())
    except NativeUnavailable as error:
        raise KernelUnavailable(str(error)) from error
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


def _expect(name: str, tensor: torch.Tensor, shape: tuple[int, ...],
            dtype: torch.dtype) -> None:
    """Raise ValueError unless ``tensor`` is a contiguous CPU ``dtype`` tensor of ``shape``."""
    if tensor.shape != shape:
        raise ValueError(f'circuit kernel: {name} has shape {tuple(tensor.shape)}, '
                         f'expected {shape}')
    if tensor.dtype != dtype:
        raise ValueError(f'circuit kernel: {name} is {tensor.dtype}, expected {dtype}')
    if not (tensor.is_cpu and tensor.is_contiguous()):
        raise ValueError(f'circuit kernel: {name} must be a contiguous CPU tensor, got one on '
                         f'{tensor.device} with strides {tensor.stride()}')


def _shapes(circuit, x: torch.Tensor) -> dict[str, tuple[int, ...]]:
    """
    Return the shape of every array the kernel reads or writes, from the circuit and x's batch.

    A stack of N networks (``circuit.networks``) puts N first on x, the parameters and the
    outputs; the circuit's buffers (measured, cones, axes, CZ signs) are shared.
    """
    networks = vars(circuit).get('networks')  # a StackedCircuit's N (getattr costs 3 us)
    lead = () if networks is None else (networks,)
    q, layers, features = circuit.n_qubits, circuit.n_layers, circuit.n_features
    if x.dim() != len(lead) + 2:
        raise ValueError(f'circuit kernel: x has shape {tuple(x.shape)}, expected '
                         f'{(*lead, "batch", features)}')
    batch = x.shape[-2]
    if batch > MAX_C_INT:
        raise ValueError(f'circuit kernel: a batch of {batch} exceeds {MAX_C_INT} samples')
    return {'x': (*lead, batch, features), 'lambdas': (*lead, layers, q, features),
            'weights': (*lead, layers, q, 3), 'initial_weights': (*lead, q, 3),
            'out': (*lead, batch, len(circuit.measured)),
            'kernel_measured': (len(circuit.measured),),
            'kernel_cones': (layers + int(circuit.layer0 == 'entangled'),),
            'kernel_axes': (features,), 'cz_signs': (2 ** q,)}


INPUTS = ('x', 'lambdas', 'weights', 'initial_weights')
BUFFERS = ('kernel_measured', 'kernel_cones', 'kernel_axes', 'cz_signs')


def _require(name: str, tensor: torch.Tensor, shape: tuple[int, ...],
             dtype: torch.dtype) -> None:
    """:func:`_expect`, with the passing case first and in one expression (the hot path)."""
    if not (tensor.shape == shape and tensor.dtype == dtype and tensor.is_contiguous()
            and tensor.is_cpu):
        _expect(name, tensor, shape, dtype)


def _check_inputs(tensors: list[torch.Tensor], shapes: dict) -> None:
    """Raise ValueError naming the first of x and the weights that C would misread."""
    dtype = tensors[0].dtype
    for name, tensor in zip(INPUTS, tensors, strict=True):
        _require(name, tensor, shapes[name], dtype)


class _Plan:
    """
    What every call for one input shape passes C besides that call's arrays.

    A circuit keeps the plan it last made (:func:`_plan`): its sizes, its four buffers
    (checked once), their version counters, data pointers, sizes and strides, and x's shape
    and dtype. When any of them changes (a buffer replaced, written in place or moved, a
    size attribute set, another batch), a new plan is made and checked. x and the weights
    are checked on every call.
    """

    __slots__ = ('key', 'buffers', 'shapes', 'sizes', 'signs', 'saved_shape', 'library')

    def __init__(self, circuit, tensors: list[torch.Tensor], buffers: tuple, key: tuple) -> None:
        x = tensors[0]
        self.key = key
        self.shapes = _shapes(circuit, x)
        _check_inputs(tensors, self.shapes)
        _check_buffers(circuit, buffers, self.shapes, x.dtype)
        self.buffers = buffers
        measured, cones, axes, signs = buffers
        networks = self.shapes['x'][0] if len(self.shapes['x']) == 3 else 1
        self.sizes = (networks, x.shape[-2], circuit.n_qubits, circuit.n_layers,
                      circuit.n_features, len(circuit.measured),
                      int(circuit.layer0 == 'entangled'), measured.data_ptr(),
                      cones.data_ptr(), axes.data_ptr())
        self.signs = signs.data_ptr()
        self.library = library(x.dtype)
        self.saved_shape = _saved_shape(circuit, x, self.library.qrl_lanes())

    def __reduce__(self) -> tuple:
        # a copy or a pickle of the circuit gets no plan: the addresses in `sizes` and the
        # ids in `key` are the original's, and the copy makes its own on first use
        return _no_plan, ()


def _no_plan() -> None:
    return None


def _plan(circuit, tensors: list[torch.Tensor]) -> _Plan:
    """Return the circuit's plan for these arrays, checked: anew when anything it holds moved."""
    state = vars(circuit)
    table = circuit._buffers  # nn.Module's table: a buffer attribute costs 2 us a lookup
    buffers = tuple(table[name] for name in BUFFERS)
    x = tensors[0]
    # ids in the key are safe: the plan holds the buffers, so none is freed and its id reused.
    # What C reads is each buffer's data pointer, sizes and strides: the same tensor object
    # can move its data without a version bump (share_memory_(), `buf.data = ...`).
    key = (x.shape, x.dtype, state.get('networks'), circuit.n_qubits, circuit.n_layers,
           circuit.n_features, circuit.measured, circuit.layer0,
           *[id(t) for t in buffers], *[t._version for t in buffers],
           *[(t.data_ptr(), t.shape, t.stride()) for t in buffers])
    plan = state.get('_kernel_plan')
    if plan is not None and plan.key == key:
        _check_inputs(tensors, plan.shapes)
        return plan
    plan = _Plan(circuit, tensors, buffers, key)
    state['_kernel_plan'] = plan
    return plan


def _check_buffers(circuit, buffers: tuple, shapes: dict, dtype: torch.dtype) -> None:
    """
    Check the circuit's measured wires, cones, axes and CZ signs (``BUFFERS``) for C.

    :raises ValueError: naming a buffer of the wrong shape, dtype or layout, or a wire or
        axis C cannot index
    """
    measured, cones, axes, signs = buffers
    for name, tensor in zip(BUFFERS[:3], (measured, cones, axes), strict=True):
        _expect(name, tensor, shapes[name], torch.int32)
    _expect('cz_signs', signs, shapes['cz_signs'], dtype)
    if any(not 0 <= qubit < circuit.n_qubits for qubit in measured.tolist()):
        raise ValueError(f'circuit kernel: kernel_measured {measured.tolist()} must be in '
                         f'0..{circuit.n_qubits - 1}')
    if any(axis not in (0, 1, 2) for axis in axes.tolist()):
        raise ValueError(f'circuit kernel: kernel_axes {axes.tolist()} must be 0 (X), 1 (Y) '
                         'or 2 (Z)')


def _saved_shape(circuit, x: torch.Tensor, lanes: int) -> tuple[int, ...]:
    """(N, chunks, 2**q, 2, lanes), without N for one network: the forward's final states."""
    return (*x.shape[:-2], -(-x.shape[-2] // lanes), 2 ** circuit.n_qubits, 2, lanes)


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
        out, saved = _forward(circuit, tensors, any(ctx.needs_input_grad[:4]))
        if saved is not None:
            ctx.circuit = circuit
            ctx.save_for_backward(*tensors, saved)
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out: torch.Tensor):
        *tensors, saved = ctx.saved_tensors
        grad_x = torch.zeros_like(tensors[0]) if ctx.needs_input_grad[0] else None
        grads = [torch.zeros_like(t) for t in tensors[1:]]
        _backward(ctx.circuit, tensors, saved, grad_out, grad_x, grads)
        return grad_x, *grads, None


def _backward(circuit, tensors: list[torch.Tensor], saved: torch.Tensor,
              grad_out: torch.Tensor, grad_x: torch.Tensor | None,
              grads: list[torch.Tensor]) -> None:
    """Run qrl_backward: add the gradients into ``grad_x`` (if given) and ``grads``."""
    plan = _plan(circuit, tensors)
    dtype, shapes = tensors[0].dtype, plan.shapes
    grad_out = grad_out.to(dtype).contiguous()
    _require('saved', saved, plan.saved_shape, dtype)
    _require('grad_out', grad_out, shapes['out'], dtype)
    if grad_x is not None:
        _require('grad_x', grad_x, shapes['x'], dtype)
    for name, grad in zip(INPUTS[1:], grads, strict=True):
        _require(f'the gradient of {name}', grad, shapes[name], dtype)
    status = plan.library.qrl_backward(
        *plan.sizes, *[t.data_ptr() for t in tensors], plan.signs, saved.data_ptr(),
        grad_out.data_ptr(), _pointer(grad_x), *[g.data_ptr() for g in grads])
    _check(status, 'backward')


def _inputs(*tensors: torch.Tensor) -> list[torch.Tensor]:
    """x, lambdas, weights, initial weights as the kernel reads them."""
    return [t.detach().contiguous() for t in tensors]


def _forward(circuit, tensors: list[torch.Tensor],
             keep_states: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Run qrl_forward; return <Z> of shape (..., B, m) and the final states if kept."""
    plan = _plan(circuit, tensors)
    dtype = tensors[0].dtype
    out = torch.empty(plan.shapes['out'], dtype=dtype)
    saved = torch.empty(plan.saved_shape, dtype=dtype) if keep_states else None
    status = plan.library.qrl_forward(*plan.sizes, *[t.data_ptr() for t in tensors],
                                      plan.signs, out.data_ptr(), _pointer(saved))
    _check(status, 'forward')
    return out, saved


def forward_states(circuit, x: torch.Tensor) -> tuple[torch.Tensor, tuple]:
    """
    Run the circuit through the C kernel outside autograd, keeping what its backward needs.

    :param circuit: as for :func:`simulate_kernel`
    :param x: as for :func:`simulate_kernel`
    :return: <Z>, (..., B, m), and the states for :func:`backward_states`
    """
    _check_circuit(circuit, x)
    parameters = circuit._parameters
    # the weights themselves, not detached copies (no autograd here): kept for the backward,
    # with their version counters, so a step between the two passes is an error
    tensors = [x.detach().contiguous(), parameters['lambdas'], parameters['weights'],
               parameters['initial_weights']]
    out, saved = _forward(circuit, tensors, True)
    return out, (tensors, saved, [t._version for t in tensors])


def backward_states(circuit, states: tuple, grad_out: torch.Tensor, *, input_grad: bool,
                    grads: list[torch.Tensor] | None) -> torch.Tensor | None:
    """
    Run the adjoint backward of :func:`forward_states`, as autograd's node computes it.

    :param circuit: the circuit of the forward
    :param states: from :func:`forward_states`
    :param grad_out: gradient with respect to <Z>
    :param input_grad: return the gradient with respect to x
    :param grads: lambdas', weights' and initial weights' gradients, zeroed by the caller,
        added into in place (None: computed into scratch and dropped)
    :return: the gradient with respect to x, or None
    """
    tensors, saved, versions = states
    if [t._version for t in tensors] != versions:
        raise RuntimeError('circuit kernel: the weights or input changed in place between '
                           'forward_states and backward_states')
    grad_x = torch.zeros_like(tensors[0]) if input_grad else None
    if grads is None:
        grads = [torch.zeros_like(t) for t in tensors[1:]]
    _backward(circuit, tensors, saved, grad_out, grad_x, grads)
    return grad_x


def _check_circuit(circuit, x: torch.Tensor) -> None:
    """Raise unless the kernel can run ``circuit`` on ``x`` (device, qubits, dtype)."""
    dtype = circuit._parameters['lambdas'].dtype  # nn.Module's table, as for the buffers
    if x.device.type != 'cpu':
        raise KernelUnavailable(f'the circuit kernel runs on the CPU, got {x.device}')
    if circuit.n_qubits > MAX_QUBITS:
        raise KernelUnavailable(f'the circuit kernel handles up to {MAX_QUBITS} qubits, got '
                                f'{circuit.n_qubits}')
    if x.dtype != dtype:
        raise ValueError(f"input dtype {x.dtype} differs from the circuit's {dtype}")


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
    _check_circuit(circuit, x)
    parameters = (circuit.lambdas, circuit.weights, circuit.initial_weights)
    if torch.is_grad_enabled() and (x.requires_grad or any(p.requires_grad for p in parameters)):
        return KernelCircuitFunction.apply(x, *parameters, circuit)
    # no graph to build: skip autograd's bookkeeping (target networks, action selection)
    return _forward(circuit, _inputs(x, *parameters), False)[0]
