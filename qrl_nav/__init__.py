"""
Quantum, hybrid and classical DDPG navigation for a differential-drive robot.

``QRL_NAV_ARITHMETIC`` names the arithmetic of a run, recorded in its ``summary.json``:

- ``canonical`` (default): the circuit kernel sums a batch's gradients in an AVX2
  vector's order whatever the CPU's vector width; MKL (torch's matrix products) picks its
  kernels per CPU, as torch does by default. Circuit runs (q_*) repeat bit for bit on every
  x86-64 CPU with AVX2; runs with matrix products (c_*, h_*) only on the same CPU type.
- ``portable``: canonical, and MKL's AVX2 code path pinned (``MKL_CBWR=AVX2``, set here
  before torch's first matrix product, unless MKL_CBWR is set already): every model
  repeats on every x86-64 CPU with AVX2. MKL's pinned path rounds some of the project's
  small products differently from its default one, so these runs differ from the default's.
- ``native``: the kernel sums over its whole vector (16 lanes on AVX-512), the fastest.

A program that imports torch and computes a matrix product before importing qrl_nav gets
MKL's default path: set ``MKL_CBWR=AVX2`` in its environment instead.
"""

import os

__version__ = '0.1.0'

if os.environ.get('QRL_NAV_ARITHMETIC') == 'portable':
    os.environ.setdefault('MKL_CBWR', 'AVX2')  # MKL reads it at its first call
