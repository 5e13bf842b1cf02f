# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Adam and Polyak averaging on flat weight buffers: a handful of operations per step.

A network of many small tensors costs torch's per-operation overhead once per tensor and
operation (Adam runs nine operations per tensor). :class:`FlatWeights` makes every weight of
a network a view of one buffer, and every gradient a view of a second one, in the order of
the optimiser's parameter groups; :class:`Adam` then steps a group's contiguous segment in
one call of a small C kernel (``models/adam_kernel.c``) and the soft target update is one
``lerp_`` of the whole buffer. Every operation is elementwise, so the results are those of torch's
single-tensor Adam and per-tensor ``lerp_`` to the bit (tested); where the kernel cannot
be built, or its self-check against torch's operations fails, the same nine torch
operations run on the flat segment instead, with the same results.

Module ``state_dict`` and optimiser ``state_dict`` keep their per-tensor layout (the tensors
are views), so checkpoints read and write as before.

Every weight starts at a 64-byte boundary of its buffer (zeros pad the gaps, and Adam and
Polyak leave zeros zero), as a tensor of its own would: MKL's matrix products on an AVX2
CPU round by their operands' alignment, so a weight at any other offset would give other
floats than CleanRL's separately allocated ones.
"""

import copy
import ctypes
from pathlib import Path
import threading

import torch
from torch import nn
from torch.optim.optimizer import _get_scalar_dtype

from qrl_nav.models.batched import ALIGNMENT
from qrl_nav.models.native import build_and_load, cpu_signature

SOURCE = Path(__file__).resolve().parents[1] / 'models' / 'adam_kernel.c'  # models/*.c ships
FLAGS = ('-O3', '-march=native', '-ffp-contract=off', '-std=c11', '-shared', '-fPIC')
_STATE: dict = {}
_LOCK = threading.Lock()


class FlatWeights:
    """
    One network's weights as views of one buffer ``data``, gradients as views of ``grad``.

    :ivar params: the parameters, in buffer order
    :ivar segments: (start, stop) of each parameter group in the buffers
    :ivar grad_views: each parameter's gradient view (what its ``grad`` is set to)
    """

    def __init__(self, groups: list[list[nn.Parameter]]) -> None:
        """
        Move the weights into fresh buffers; the Parameter objects stay the same.

        :param groups: parameter groups (each a list), in optimiser order
        :raises ValueError: for mixed dtypes or a parameter listed twice
        """
        self.params = [param for group in groups for param in group]
        if len({id(param) for param in self.params}) != len(self.params):
            raise ValueError('FlatWeights: a parameter appears twice')
        dtypes = {param.dtype for param in self.params}
        if len(dtypes) != 1:
            raise ValueError(f'FlatWeights: one dtype needed, got {sorted(map(str, dtypes))}')
        self.offsets, size = aligned_offsets(self.params)
        self.data = self.params[0].new_zeros(size)
        for param, view in zip(self.params, self.views(self.data), strict=True):
            view.copy_(param.detach())
        self.grad = torch.zeros_like(self.data)
        starts = [*self.offsets, size]  # a group spans its weights and their padding
        self.segments, first = [], 0
        for group in groups:
            self.segments.append((starts[first], starts[first + len(group)]))
            first += len(group)
        self._bind()

    def _bind(self) -> None:
        """Point every parameter's data and grad at its slice of the buffers."""
        for param, data, grad in zip(self.params, self.views(self.data), self.views(self.grad),
                                     strict=True):
            param.data = data
            param.grad = grad
        self.grad_views = [param.grad for param in self.params]

    def __deepcopy__(self, memo: dict) -> 'FlatWeights':
        """Copy buffers and parameters together (a Parameter's own copy would not share)."""
        copied = object.__new__(FlatWeights)
        memo[id(self)] = copied
        copied.params = [copy.deepcopy(param, memo) for param in self.params]
        copied.data = copy.deepcopy(self.data, memo)
        copied.grad = copy.deepcopy(self.grad, memo)
        copied.segments = list(self.segments)
        copied.offsets = list(self.offsets)
        copied._bind()
        return copied

    def views(self, buffer: torch.Tensor) -> list[torch.Tensor]:
        """Return ``buffer`` (of the flat size) cut into the parameters' shapes."""
        return [buffer[offset:offset + param.numel()].view(param.shape)
                for param, offset in zip(self.params, self.offsets, strict=True)]


def aligned_offsets(params: list[torch.Tensor]) -> tuple[list[int], int]:
    """
    Return each tensor's start in a flat buffer where each begins on an ALIGNMENT boundary.

    :param params: tensors of one dtype, in buffer order
    :return: (start offsets in elements, the buffer's size in elements)
    """
    step = max(1, ALIGNMENT // params[0].element_size())
    offsets, offset = [], 0
    for param in params:
        offsets.append(offset)
        offset += -(-param.numel() // step) * step
    return offsets, offset


def soft_update_flat(targets: list[FlatWeights], sources: list[FlatWeights],
                     tau: float) -> None:
    """Polyak averaging of whole buffers: target <- target + tau (source - target)."""
    with torch.no_grad():
        torch._foreach_lerp_([t.data for t in targets], [s.data for s in sources], tau)


def _build() -> ctypes.CDLL:
    """Build (once per machine) and load the C Adam from the private kernel cache."""
    library = build_and_load('adam_kernel', SOURCE, [FLAGS], cpu_signature())
    library.qrl_adam.argtypes = ([ctypes.c_long] + [ctypes.c_void_p] * 4
                                 + [ctypes.c_float] * 6 + [ctypes.c_void_p])
    library.qrl_adam.restype = None
    return library


def _torch_vs_sqrt() -> int | None:
    """Return the address of the vsSqrt that torch's float sqrt calls, if it exports one."""
    path = Path(torch.__file__).parent / 'lib' / 'libtorch_cpu.so'
    try:
        return ctypes.cast(ctypes.CDLL(str(path)).vsSqrt, ctypes.c_void_p).value
    except (OSError, AttributeError):
        return None


def _adam_torch(param: torch.Tensor, grad: torch.Tensor, exp_avg: torch.Tensor,
                exp_avg_sq: torch.Tensor, step: float, lr: float, beta1: float, beta2: float,
                eps: float) -> None:
    """Run torch's single-tensor Adam (no weight decay, amsgrad or maximize), on any tensors."""
    exp_avg.lerp_(grad, 1 - beta1)
    exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
    step_size = lr / (1 - beta1 ** step)
    bias_correction2_sqrt = (1 - beta2 ** step) ** 0.5
    denom = (exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(eps)
    param.addcdiv_(exp_avg, denom, value=-step_size)


def _adam_kernel(library: ctypes.CDLL, sqrt: int, param: torch.Tensor, grad: torch.Tensor,
                 exp_avg: torch.Tensor, exp_avg_sq: torch.Tensor, step: float, lr: float,
                 beta1: float, beta2: float, eps: float) -> None:
    """
    :func:`_adam_torch` in one pass of the C kernel (contiguous float32 tensors).

    :raises ValueError: unless the four tensors are contiguous float32 CPU tensors of one
        size (C reads and writes ``param.numel()`` elements of each)
    """
    tensors = (param, grad, exp_avg, exp_avg_sq)
    _check_kernel_tensors(tensors)
    _adam_call(library, sqrt, param.numel(), [t.data_ptr() for t in tensors], step, lr, beta1,
               beta2, eps)


def _adam_call(library: ctypes.CDLL, sqrt: int, size: int, pointers: list[int], step: float,
               lr: float, beta1: float, beta2: float, eps: float) -> None:
    """Call the C Adam on checked tensors: torch's scalars, computed as torch does."""
    step_size = lr / (1 - beta1 ** step)
    bias_correction2_sqrt = (1 - beta2 ** step) ** 0.5
    library.qrl_adam(size, *pointers, 1 - beta1, beta2, 1 - beta2, bias_correction2_sqrt, eps,
                     -step_size, sqrt)


def _check_kernel_tensors(tensors: tuple[torch.Tensor, ...]) -> None:
    """Raise ValueError unless param, grad and moments are what the C Adam may step."""
    size = tensors[0].numel()
    for name, tensor in zip(('param', 'grad', 'exp_avg', 'exp_avg_sq'), tensors, strict=True):
        if tensor.numel() != size:
            raise ValueError(f'C Adam: {name} has {tensor.numel()} elements, expected {size} '
                             "(param's)")
        if (tensor.dtype != torch.float32 or tensor.device.type != 'cpu'
                or not tensor.is_contiguous()):
            raise ValueError(f'C Adam: {name} must be a contiguous float32 CPU tensor, got '
                             f'{tensor.dtype} on {tensor.device}, strides {tensor.stride()}')


class _Segment:
    """
    One parameter group's slice of the flat buffers: weights, gradients, both moments.

    The C Adam's checks of the four slices run once, here; a step compares their addresses
    with the checked ones (a buffer swapped since falls back to :func:`adam_segment`).
    """

    def __init__(self, tensors: tuple[torch.Tensor, ...]) -> None:
        self.tensors = tensors
        self.fused = fused_adam() if tensors[0].dtype == torch.float32 else None
        if self.fused is not None:
            _check_kernel_tensors(tensors)
        self.pointers = [t.data_ptr() for t in tensors]

    def step(self, step: float, lr: float, beta1: float, beta2: float, eps: float) -> None:
        """One Adam step of the segment (``step``: the count after it)."""
        tensors = self.tensors
        if self.fused is None or [t.data_ptr() for t in tensors] != self.pointers:
            adam_segment(*tensors, step, lr, beta1, beta2, eps)
            return
        _adam_call(*self.fused, tensors[0].numel(), self.pointers, step, lr, beta1, beta2, eps)


def _self_check(library: ctypes.CDLL, sqrt: int) -> bool:
    """Return whether the kernel takes torch's steps exactly (tails, tiny gradients)."""
    generator = torch.Generator().manual_seed(0)
    size = 3000  # not a multiple of the kernel's block or any vector width
    ours = [torch.randn(size, generator=generator) * 0.1 for _ in range(2)]
    ours.append(torch.rand(size, generator=generator) * 0.01)
    theirs = [t.clone() for t in ours]
    for step in range(1, 6):
        grad = torch.randn(size, generator=generator) * 10.0 ** torch.randint(
            -8, 2, (size,), generator=generator)
        _adam_kernel(library, sqrt, ours[0], grad, ours[1], ours[2], float(step), 1e-3, 0.9,
                     0.999, 1e-8)
        _adam_torch(theirs[0], grad, theirs[1], theirs[2], float(step), 1e-3, 0.9, 0.999, 1e-8)
    return all(torch.equal(a, b) for a, b in zip(ours, theirs, strict=True))


def fused_adam() -> tuple[ctypes.CDLL, int] | None:
    """Return (library, torch's vsSqrt) when the C Adam is usable here, else None (cached)."""
    with _LOCK:
        if 'fused' not in _STATE:
            _STATE['fused'] = None
            sqrt = _torch_vs_sqrt()
            if sqrt is not None:
                try:
                    library = _build()
                except OSError as error:
                    _STATE['reason'] = str(error)
                else:
                    if _self_check(library, sqrt):
                        _STATE['fused'] = (library, sqrt)
                    else:
                        _STATE['reason'] = 'the C Adam rounds unlike torch here'
            else:
                _STATE['reason'] = "torch's library exports no vsSqrt (not an MKL build)"
        return _STATE['fused']


def adam_segment(param: torch.Tensor, grad: torch.Tensor, exp_avg: torch.Tensor,
                 exp_avg_sq: torch.Tensor, step: float, lr: float, beta1: float,
                 beta2: float, eps: float) -> None:
    """
    One Adam step of flat, contiguous tensors, in place: torch's arithmetic to the bit.

    :param step: the step count after this step (1 on the first)
    """
    fused = fused_adam() if param.dtype == torch.float32 else None
    if fused is not None:
        _adam_kernel(*fused, param, grad, exp_avg, exp_avg_sq, step, lr, beta1, beta2, eps)
    else:
        _adam_torch(param, grad, exp_avg, exp_avg_sq, step, lr, beta1, beta2, eps)


class Adam(torch.optim.Adam):
    """
    ``torch.optim.Adam`` with its per-step bookkeeping trimmed, for networks of a few tensors.

    With the options DDPG uses (no weight decay, amsgrad, maximize, capturable, foreach or
    fused) ``step`` runs the arithmetic of torch's single-tensor Adam, operation for
    operation, so results and ``state_dict`` are torch's to the bit (tested); it skips the
    optimiser hooks and the profiler and dispatch layers. Given the network's
    :class:`FlatWeights`, its moments live in flat buffers too and a step is one
    :func:`adam_segment` per parameter group over ``flat.grad`` (gradients that autograd
    put elsewhere, after ``zero_grad``, are copied there first). Every weight is stepped:
    torch skips one whose ``grad`` is None, this Adam raises. Other options go to torch's
    ``step``.
    """

    _PLAIN = {'amsgrad': False, 'weight_decay': 0, 'maximize': False, 'capturable': False,
              'differentiable': False, 'foreach': None, 'fused': None}

    def __init__(self, params, flat: FlatWeights | None = None, **options) -> None:  # noqa: ANN001
        """
        Build the optimiser.

        :param params: parameters or parameter groups, as for ``torch.optim.Adam``
        :param flat: the weights' flat buffers, in the same order as ``params``
        :param options: ``torch.optim.Adam``'s options
        """
        super().__init__(params, **options)
        self.flat = flat
        if flat is None:
            return
        ordered = [p for group in self.param_groups for p in group['params']]
        if [id(p) for p in ordered] != [id(p) for p in flat.params]:
            raise ValueError('Adam: the flat buffers list the parameters in another order')
        self.exp_avg = torch.zeros_like(flat.data)
        self.exp_avg_sq = torch.zeros_like(flat.data)
        self.steps = torch.zeros(len(ordered), dtype=_get_scalar_dtype())
        self.step_count = 0
        self._adopt_state()

    def _adopt_state(self) -> None:
        """Point the per-tensor state at the flat buffers, keeping loaded values."""
        moments = zip(self.flat.params, self.flat.views(self.exp_avg),
                      self.flat.views(self.exp_avg_sq), strict=True)
        counts = set()
        for index, (param, exp_avg, exp_avg_sq) in enumerate(moments):
            loaded = self.state.get(param, {})
            step = self.steps[index]
            if loaded:
                exp_avg.copy_(loaded['exp_avg'])
                exp_avg_sq.copy_(loaded['exp_avg_sq'])
                step.copy_(loaded['step'])
            counts.add(float(step))
            self.state[param] = {'step': step, 'exp_avg': exp_avg, 'exp_avg_sq': exp_avg_sq}
        if len(counts) != 1:
            raise ValueError(f'Adam: flat moments need one step count, got {sorted(counts)}')
        self.step_count = int(counts.pop())

    _FLAT_STATE = ('flat', 'exp_avg', 'exp_avg_sq', 'steps', 'step_count')

    def __getstate__(self) -> dict:
        """Keep the flat buffers through copy and pickle (torch keeps only its own state)."""
        state = super().__getstate__()
        state.update({key: self.__dict__[key] for key in self._FLAT_STATE
                      if key in self.__dict__})
        return state

    def load_state_dict(self, state_dict: dict) -> None:
        """Load torch's layout; with flat buffers, copy the moments into them."""
        super().load_state_dict(state_dict)
        if self.flat is not None:
            self._adopt_state()

    def step(self, closure=None):  # noqa: ANN001, ANN201 (torch's signature)
        """Take one Adam step (see the class docstring)."""
        if closure is not None or not self._plain():
            return super().step(closure)
        if self.flat is not None:
            return self._flat_step()  # tensors that need no autograd: no no_grad context
        with torch.no_grad():
            self._tensor_step()
        return None

    def step_flat(self) -> None:
        """
        :meth:`step`, skipping torch's per-call wrapper (optimiser hooks, profiler record).

        The learner's own call: its optimisers carry no hooks, and the wrapper costs more
        than a step of a circuit's few hundred weights.
        """
        if self.flat is None or not self._plain():
            self.step()
            return
        self._flat_step()

    def _plain(self) -> bool:
        """Return whether every group has the options this class runs itself."""
        return all(group.get(key) == value for group in self.param_groups
                   for key, value in self._PLAIN.items())

    def _tensor_step(self) -> None:
        for group in self.param_groups:
            beta1, beta2 = group['betas']
            for param in group['params']:
                if param.grad is None:
                    continue
                state = self.state[param]
                if not state:
                    state['step'] = torch.tensor(0.0, dtype=_get_scalar_dtype())
                    state['exp_avg'] = torch.zeros_like(param,
                                                        memory_format=torch.preserve_format)
                    state['exp_avg_sq'] = torch.zeros_like(param,
                                                           memory_format=torch.preserve_format)
                state['step'] += 1
                _adam_torch(param, param.grad, state['exp_avg'], state['exp_avg_sq'],
                            state['step'].item(), group['lr'], beta1, beta2, group['eps'])

    def _gather_grads(self) -> None:
        """Copy gradients that autograd stored elsewhere (after ``zero_grad``) to the buffer."""
        for param, view in zip(self.flat.params, self.flat.grad_views, strict=True):
            if param.grad is not view:
                if param.grad is None:
                    raise ValueError(f'Adam: a weight of shape {tuple(param.shape)} has no '
                                     'gradient; flat buffers step every weight')
                view.copy_(param.grad)
                param.grad = view

    def _segments(self) -> list[_Segment]:
        """Return each group's :class:`_Segment`, made on first use (not copied or pickled)."""
        segments = self.__dict__.get('_flat_segments')
        if segments is None:
            flat = self.flat
            segments = self.__dict__['_flat_segments'] = [
                _Segment((flat.data[start:stop], flat.grad[start:stop],
                          self.exp_avg[start:stop], self.exp_avg_sq[start:stop]))
                for start, stop in flat.segments]
        return segments

    def _flat_step(self) -> None:
        self._gather_grads()
        self.steps.add_(1)
        self.step_count += 1
        step = float(self.step_count)
        for group, segment in zip(self.param_groups, self._segments(), strict=True):
            beta1, beta2 = group['betas']
            segment.step(step, group['lr'], beta1, beta2, group['eps'])
