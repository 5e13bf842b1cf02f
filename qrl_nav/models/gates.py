# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Single-qubit gates as quaternions and their complex matrices, in real torch arithmetic.

Every rotation is in SU(2) and so is every product of them, so one qubit's gates of one
layer fuse into a single unit quaternion ``a = (a0, a1, a2, a3)``:
``U = a0 I - i (a1 X + a2 Y + a3 Z)``; ``RX(t)`` is ``(cos t/2, sin t/2, 0, 0)``. An X, Y, Z
triple has a closed form (:func:`rotation_parts_trig`), and products are Hamilton products
(:func:`hamilton_parts`), all on real tensors batched over (sample, layer, qubit). Complex
numbers never appear: a complex tensor is a real one with a part axis (0 real, 1
imaginary), and a complex matrix acts on stacked (real, imaginary) vectors through its real
representation (:func:`real_representation`, :func:`left_real_matrix`,
:func:`right_real_matrix`). The PyTorch simulator (:mod:`qrl_nav.models.torch_sim`) is
built from these; the C kernel has its own copy of the quaternion maths.
"""

import torch

GROUP_AXES = ('X', 'Y', 'Z')
"""Rotations fuse in groups of three about X, then Y, then Z (:func:`rotation_parts_trig`)."""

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


def axis_rotation_parts(cos_half: torch.Tensor, sin_half: torch.Tensor,
                        axis: str) -> Quaternion:
    """
    Components of one rotation ``R_axis(t) = (cos t/2, sin t/2 e_axis)``.

    :param cos_half: cos(t/2)
    :param sin_half: sin(t/2)
    :param axis: 'X', 'Y' or 'Z'
    :return: four tensors of the angle's shape
    """
    zero = torch.zeros_like(cos_half)
    return (cos_half, *(sin_half if name == axis else zero for name in GROUP_AXES))


def fusable_runs(axes: tuple[str, ...]) -> list[tuple[int, int]]:
    """
    Split a sequence of rotations into runs with a closed form: X, X Y and X Y Z.

    A rotation that starts no such run (Y or Z after a full or broken run) is a run alone.

    :param axes: the axis of each rotation, in the order they act
    :return: (start, stop) of each run, in order
    """
    runs, start = [], 0
    while start < len(axes):
        stop = start + 1
        if axes[start] == GROUP_AXES[0]:
            while (stop < len(axes) and stop - start < len(GROUP_AXES)
                   and axes[stop] == GROUP_AXES[stop - start]):
                stop += 1
        runs.append((start, stop))
        start = stop
    return runs


def run_parts(cos_half: tuple[torch.Tensor, ...], sin_half: tuple[torch.Tensor, ...],
              axes: tuple[str, ...]) -> Quaternion:
    """
    Components of the product of one run of :func:`fusable_runs`.

    :param cos_half: cos(t/2) of the run's rotations, in the order they act
    :param sin_half: sin(t/2), the same order
    :param axes: their axes: a prefix of X, Y, Z, or one axis alone
    :return: four tensors of the angles' shape
    """
    if axes[0] == GROUP_AXES[0]:
        return rotation_parts_trig(cos_half, sin_half)
    return axis_rotation_parts(cos_half[0], sin_half[0], axes[0])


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
