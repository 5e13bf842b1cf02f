# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Quantum, hybrid and classical DDPG navigation for a differential-drive robot.

``QRL_NAV_ARITHMETIC`` names the arithmetic of a run, recorded in its ``summary.json``:

- ``canonical`` (default): the circuit kernel sums a batch's gradients in an AVX2
  vector's order whatever the CPU's vector width, and torch's own kernels (reductions,
  elementwise functions) run their AVX2 versions on a CPU with AVX-512 too
  (``ATEN_CPU_CAPABILITY=avx2``, set here before torch is imported, on CPUs with AVX2,
  unless set already: on an AVX2 CPU it is torch's own choice). MKL (torch's matrix
  products) picks its kernels per CPU, as torch does by default. Circuit runs (q_*) are
  then the same arithmetic on every x86-64 CPU with AVX2; runs with matrix products
  (c_*, h_*) only on the same CPU type.
- ``portable``: canonical, and MKL's AVX2 code path pinned (``MKL_CBWR=AVX2``, set here
  before torch's first matrix product, unless MKL_CBWR is set already): every model
  repeats on every x86-64 CPU with AVX2. MKL's pinned path rounds some of the project's
  small products differently from its default one, so these runs differ from the default's.
- ``native``: the kernel sums over its whole vector (16 lanes on AVX-512) and torch picks
  its kernels per CPU: the fastest.

A program that imports torch before qrl_nav gets torch's and MKL's choices for its CPU:
set ``ATEN_CPU_CAPABILITY=avx2`` (and for ``portable`` ``MKL_CBWR=AVX2``) in its
environment instead.
"""

import os

__version__ = '0.1.0'


def _cpu_flags() -> set[str]:
    try:
        with open('/proc/cpuinfo') as cpuinfo:
            line = next((line for line in cpuinfo if line.startswith('flags')), '')
    except OSError:
        return set()
    return set(line.partition(':')[2].split())


_ARITHMETIC = os.environ.get('QRL_NAV_ARITHMETIC', 'canonical')
if _ARITHMETIC != 'native' and 'avx2' in _cpu_flags():
    os.environ.setdefault('ATEN_CPU_CAPABILITY', 'avx2')  # torch reads it when imported
if _ARITHMETIC == 'portable':
    os.environ.setdefault('MKL_CBWR', 'AVX2')  # MKL reads it at its first call
