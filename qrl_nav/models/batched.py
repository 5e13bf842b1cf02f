# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Linear layers of one network or of a stack of N, rounding exactly as ``nn.Linear`` does.

One network: ``linear`` is F.linear's ``addmm(bias, x, W.t())``; ``linear_backward`` runs
what autograd's AddmmBackward0 runs for it (``mm(grad.t(), x)`` for the weight, ``sum``
over the batch for the bias, ``mm(grad, W)`` for the input). A stack, weights (N, out, in)
and inputs (N, B, in), should round like N separate networks, but a batched product does
not always round like ``mm``: on torch 2.13's MKL CPU build ``bmm`` differs from ``mm``
where a matrix has one column (the critic's output layer) and for products under 400
multiply-adds (torch's own small-matrix loop), and equals it elsewhere. Which one holds
depends on the build, so each product shape is probed once: the batched call where it
equals the per-network ``mm`` on random data, else a loop of that ``mm`` over the networks.
Elementwise operations and the batch-axis ``sum`` round alike either way (tested).

Where the matrices lie matters too: on an AVX2 CPU (AMD EPYC, torch 2.13's MKL) ``mm`` and
``addmm`` round by the alignment of their first operand and of their ``out=`` (off a
16-byte boundary, other floats than on tensors of their own; AVX-512 Xeons hid this). A
network's slice of a stack is such a tensor; :func:`_product` copies an operand that
does not start on a 64-byte boundary (torch's own alignment) and writes into ``out`` in
place only when it does. The learner's flat buffers start every weight on one
(``learner/optim.py``).
"""

import torch
from torch import nn

_PROBES: dict = {}
ALIGNMENT = 64
"""Bytes: torch's CPU allocator's alignment, so outputs at it round as fresh ones do."""


def _fresh(tensor: torch.Tensor) -> torch.Tensor:
    """Return the tensor, or an aligned copy where it starts off the boundary (a slice)."""
    return tensor if tensor.data_ptr() % ALIGNMENT == 0 else tensor.clone()


def _product(function, *args: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """
    Return ``function(*args)`` (mm, addmm, bmm) rounded as on tensors of their own.

    The operands are made aligned (:func:`_fresh`), and ``out``, if given, is written in
    place only when it is aligned too.
    """
    args = tuple(_fresh(arg) for arg in args)
    if out is None:
        return function(*args)
    if out.data_ptr() % ALIGNMENT == 0:
        return function(*args, out=out)
    return out.copy_(function(*args))


def _forward_batched(x: torch.Tensor, weight: torch.Tensor,
                     bias: torch.Tensor) -> torch.Tensor:
    # (N, B, in) x (N, in, out) + (N, 1, out) -> (N, B, out)
    return _product(torch.baddbmm, bias.unsqueeze(1), x, weight.transpose(1, 2))


def _forward_loop(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    out = x.new_empty(x.shape[0], x.shape[1], weight.shape[1])
    for index in range(x.shape[0]):
        _product(torch.addmm, bias[index], x[index], weight[index].t(), out=out[index])
    return out


def _weight_batched(grad: torch.Tensor, x: torch.Tensor,
                    out: torch.Tensor | None = None) -> torch.Tensor:
    # (N, out, B) x (N, B, in) -> (N, out, in)
    return _product(torch.bmm, grad.transpose(1, 2), x, out=out)


def _weight_loop(grad: torch.Tensor, x: torch.Tensor,
                 out: torch.Tensor | None = None) -> torch.Tensor:
    if out is None:
        out = x.new_empty(x.shape[0], grad.shape[2], x.shape[2])
    for index in range(x.shape[0]):
        _product(torch.mm, grad[index].t(), x[index], out=out[index])
    return out


def _input_batched(grad: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    # (N, B, out) x (N, out, in) -> (N, B, in)
    return _product(torch.bmm, grad, weight)


def _input_loop(grad: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    out = grad.new_empty(grad.shape[0], grad.shape[1], weight.shape[2])
    for index in range(grad.shape[0]):
        _product(torch.mm, grad[index], weight[index], out=out[index])
    return out


def batched_rounds_like_mm(kind: str, networks: int, batch: int, fan_in: int, fan_out: int,
                           dtype: torch.dtype) -> bool:
    """
    Return whether the batched product of ``kind`` equals the per-network ``mm`` (cached).

    :param kind: 'forward', 'weight' or 'input' (the three products of a linear layer)
    :param networks: N
    :param batch: B
    :param fan_in: the layer's input width
    :param fan_out: its output width
    :param dtype: float dtype
    :return: True where every probe draw agrees to the bit
    """
    key = (kind, networks, batch, fan_in, fan_out, dtype)
    if key not in _PROBES:
        generator = torch.Generator().manual_seed(0)
        agree = True
        for _ in range(2):
            x, weight, bias, grad = (torch.randn(*shape, generator=generator, dtype=dtype)
                                     for shape in ((networks, batch, fan_in),
                                                   (networks, fan_out, fan_in),
                                                   (networks, fan_out),
                                                   (networks, batch, fan_out)))
            if kind == 'forward':
                pair = _forward_batched(x, weight, bias), _forward_loop(x, weight, bias)
            elif kind == 'weight':
                pair = _weight_batched(grad, x), _weight_loop(grad, x)
            else:
                pair = _input_batched(grad, weight), _input_loop(grad, weight)
            agree = agree and torch.equal(*pair)
        _PROBES[key] = agree
    return _PROBES[key]


def _batched(kind: str, x: torch.Tensor, weight: torch.Tensor) -> bool:
    return batched_rounds_like_mm(kind, x.shape[0], x.shape[1], weight.shape[2],
                                  weight.shape[1], weight.dtype)


def linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """
    Return ``x W^T + b``: (B, in) -> (B, out), or (N, B, in) -> (N, B, out) for a stack.

    :param x: input
    :param weight: (out, in), or (N, out, in)
    :param bias: (out,), or (N, out)
    """
    if weight.dim() == 2:
        return _product(torch.addmm, bias, x, weight.t())
    if _batched('forward', x, weight):
        return _forward_batched(x, weight, bias)
    return _forward_loop(x, weight, bias)


def linear_grads(x: torch.Tensor, weight: torch.Tensor, grad: torch.Tensor, *, weights: bool,
                 input_grad: bool, weight_out: torch.Tensor | None = None,
                 bias_out: torch.Tensor | None = None) -> tuple:
    """
    Return the gradients of :func:`linear` for the gradient ``grad`` of its output.

    :param x: the layer's input
    :param weight: its weight
    :param grad: gradient with respect to its output
    :param weights: compute the weight and bias gradients
    :param input_grad: compute the input gradient
    :param weight_out: where to write the weight gradient (a new tensor if None)
    :param bias_out: where to write the bias gradient (a new tensor if None)
    :return: (input, weight, bias) gradients, None for those not asked for
    """
    grad_x = grad_weight = grad_bias = None
    stacked = weight.dim() == 3
    if weights:
        if not stacked:
            grad_weight = _product(torch.mm, grad.t(), x, out=weight_out)
        elif _batched('weight', x, weight):
            grad_weight = _weight_batched(grad, x, out=weight_out)
        else:
            grad_weight = _weight_loop(grad, x, out=weight_out)
        # sum over the batch axis: autograd's sum_to of addmm's broadcast bias
        grad_bias = torch.sum(grad, 1 if stacked else 0, out=bias_out)
    if input_grad:
        if not stacked:
            grad_x = _product(torch.mm, grad, weight)
        elif _batched('input', x, weight):
            grad_x = _input_batched(grad, weight)
        else:
            grad_x = _input_loop(grad, weight)
    return grad_x, grad_weight, grad_bias


def linear_backward(x: torch.Tensor, weight: nn.Parameter, bias: nn.Parameter,
                    grad: torch.Tensor, *, weights: bool,
                    input_grad: bool) -> torch.Tensor | None:
    """
    :func:`linear_grads` writing the weight gradients into ``weight.grad``, ``bias.grad``.

    :return: the input gradient, or None
    """
    if weights:
        for param in (weight, bias):
            if param.grad is None:
                param.grad = torch.empty_like(param)
    grad_x, _, _ = linear_grads(x, weight, grad, weights=weights, input_grad=input_grad,
                                weight_out=weight.grad if weights else None,
                                bias_out=bias.grad if weights else None)
    return grad_x


class _StackedLinearFunction(torch.autograd.Function):
    """Autograd node of a stacked linear layer, with :func:`linear_grads` as its backward."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor,
                bias: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(x, weight)
        return linear(x, weight, bias)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad: torch.Tensor):
        x, weight = ctx.saved_tensors
        return linear_grads(x, weight, grad.contiguous(),
                            weights=any(ctx.needs_input_grad[1:]),
                            input_grad=ctx.needs_input_grad[0])


class StackedLinear(nn.Module):
    """N linear layers of one shape: ``forward`` maps (N, B, in) to (N, B, out)."""

    def __init__(self, layers: list[nn.Linear]) -> None:
        """
        Stack copies of the layers' weights.

        :param layers: linear layers with biases, all of one shape and dtype
        :raises ValueError: for layers of different shapes
        """
        super().__init__()
        shapes = {tuple(layer.weight.shape) for layer in layers}
        if len(shapes) != 1 or any(layer.bias is None for layer in layers):
            raise ValueError(f'layers to stack need one shape and biases, got {sorted(shapes)}')
        self.weight = nn.Parameter(torch.stack([layer.weight.detach() for layer in layers]))
        self.bias = nn.Parameter(torch.stack([layer.bias.detach() for layer in layers]))

    def extra_repr(self) -> str:
        """Summarise the stack's shape."""
        networks, fan_out, fan_in = self.weight.shape
        return f'networks={networks}, in_features={fan_in}, out_features={fan_out}'

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """
        Apply every network's layer to its own batch.

        :param x: (N, B, in)
        :return: (N, B, out)
        """
        if x.dim() != 3 or x.shape[0] != self.weight.shape[0]:
            raise ValueError(f'expected input of shape ({self.weight.shape[0]}, batch, '
                             f'{self.weight.shape[2]}), got {tuple(x.shape)}')
        if torch.is_grad_enabled() and (x.requires_grad or self.weight.requires_grad):
            return _StackedLinearFunction.apply(x, self.weight, self.bias)
        return linear(x.contiguous(), self.weight, self.bias)
