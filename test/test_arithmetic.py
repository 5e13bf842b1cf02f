# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The arithmetic of a run: the same bits whatever the kernel's vector width, MKL pinned.

A 16-lane kernel (what AVX-512 CPUs build) is built here with ``-DVECTOR_BYTES=64``, which
GCC splits into AVX2 halves, and must equal the 8-lane AVX2 build to the bit on a batch
forward, backward and full DDPG updates; its native reduction (all 16 lanes at once) must
not, or the comparison could not tell.
"""

import json
import os
from pathlib import Path
import subprocess
import sys
import time

import pytest
import yaml

from qrl_nav.models import kernel

pytestmark = pytest.mark.skipif(not kernel.available(), reason='no C compiler for the kernel')

# Forward, backward and three DDPG updates of circuit actors and critics; prints a hash of
# every output, gradient and parameter, and the kernel's lanes.
PROBE = r"""
import hashlib, json, torch
from qrl_nav.learner.config import TrainConfig, build_learner
from qrl_nav.models import kernel
torch.set_num_threads(1)
digest = hashlib.sha256()
def add(tensor):
    digest.update(tensor.detach().contiguous().numpy().tobytes())
generator = torch.Generator().manual_seed(0)
for model, batch in (('q_4_3', 64), ('q_8_5', 12), ('h_4_5', 5)):
    learner = build_learner(TrainConfig(model=model, seed=3))
    for net, width in ((learner.actor, 6), (learner.qf1, 8)):
        x = (torch.rand(batch, width, generator=generator) * 2).requires_grad_()
        out = net(x[:, :6], x[:, 6:]) if width == 8 else net(x)
        out.backward(torch.randn(out.shape, generator=generator))
        add(out); add(x.grad)
        for p in net.parameters():
            add(p.grad)
    for _ in range(3):
        batch_data = {'obs': torch.rand(64, 6, generator=generator),
                      'next_obs': torch.rand(64, 6, generator=generator),
                      'actions': torch.rand(64, 2, generator=generator) * 10,
                      'rewards': torch.randn(64, generator=generator),
                      'dones': (torch.rand(64, generator=generator) < 0.1).float()}
        learner.update(batch_data)
    for p in [*learner.actor.parameters(), *learner.qf1.parameters()]:
        add(p)
print(json.dumps({'digest': digest.hexdigest(), **kernel.arithmetic()}))
"""


def probe(**env: str) -> dict:
    environment = {**os.environ, **env}
    result = subprocess.run([sys.executable, '-c', PROBE], capture_output=True, text=True,
                            env=environment, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_a_16_lane_kernel_gives_the_8_lane_bits():
    eight = probe(QRL_NAV_KERNEL_VECTOR_BYTES='32')
    sixteen = probe(QRL_NAV_KERNEL_VECTOR_BYTES='64')
    native = probe(QRL_NAV_KERNEL_VECTOR_BYTES='64', QRL_NAV_ARITHMETIC='native')
    assert (eight['kernel_lanes'], sixteen['kernel_lanes']) == (8, 16)
    assert sixteen['digest'] == eight['digest']
    assert native['digest'] != eight['digest'], 'the probe cannot tell reduction orders apart'
    assert probe()['digest'] == eight['digest']  # the default build is the canonical one


# A few of the project's matrix products (an actor's first layer at batch 1, a critic's
# last at batch 64, ...): on this AMD AVX2 CPU, MKL's pinned AVX2 path rounds some of them
# differently from its default path.
GEMMS = r"""
import hashlib, sys, torch
if sys.argv[1] == 'qrl_nav':
    import qrl_nav  # noqa: F401 (what every entry point imports first)
torch.set_num_threads(1)
generator = torch.Generator().manual_seed(0)
digest = hashlib.sha256()
for batch, fan_in, fan_out in ((64, 256, 1), (1, 6, 256), (64, 6, 256), (64, 256, 256)):
    x = torch.randn(batch, fan_in, generator=generator)
    w = torch.randn(fan_out, fan_in, generator=generator)
    y = torch.nn.functional.linear(x, w, torch.randn(fan_out, generator=generator))
    digest.update(y.numpy().tobytes()); digest.update((y @ w).numpy().tobytes())
print(digest.hexdigest())
"""


def gemms(importing: str, **env: str) -> str:
    environment = {key: value for key, value in os.environ.items()
                   if key not in ('MKL_CBWR', 'QRL_NAV_ARITHMETIC')}
    result = subprocess.run([sys.executable, '-c', GEMMS, importing], capture_output=True,
                            text=True, env={**environment, **env}, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.strip()


def test_portable_arithmetic_pins_mkl_in_a_fresh_process():
    pinned = gemms('torch only', MKL_CBWR='AVX2')
    default = gemms('torch only')
    if pinned == default:
        pytest.skip("MKL's pinned and default paths round alike on this CPU: nothing to tell")
    assert gemms('qrl_nav', QRL_NAV_ARITHMETIC='portable') == pinned
    assert gemms('qrl_nav') == default  # the default leaves MKL as torch has it


def test_a_sweep_task_runs_and_records_the_arithmetic_it_is_given(tmp_path, monkeypatch):
    from qrl_nav.sweep.task import run_task

    monkeypatch.setenv('QRL_NAV_ARITHMETIC', 'portable')
    monkeypatch.delenv('MKL_CBWR', raising=False)
    config = tmp_path / 'c_7_7_3x3.yaml'
    config.write_text(yaml.safe_dump({'model': 'c_7_7', 'maze': '3x3', 'steps': 150,
                                      'checkpoint_every': 100, 'eval_episodes': 1,
                                      'ddpg': {'learning_starts': 50}}))
    run = tmp_path / 'c_7_7_3x3_s1'
    outcome = run_task({'runs': [{'name': run.name, 'dir': str(run), 'seed': 1}],
                        'stacked': False, 'config': str(config),
                        'prefix': str(tmp_path / 'c_7_7_3x3'), 'out': str(tmp_path),
                        'code': None, 'submitted': time.time()})
    assert outcome['runs'][run.name]['ok'], outcome
    summary = json.loads((Path(run) / 'summary.json').read_text())
    assert (summary['arithmetic'], summary['mkl_cbwr']) == ('portable', 'AVX2')
    assert summary['torch_cpu_capability'] in ('AVX2', 'DEFAULT')  # never AVX512


def test_a_fresh_process_runs_torchs_avx2_kernels_unless_native():
    probe = ('import qrl_nav, torch; '
             'print(torch.backends.cpu.get_cpu_capability())')
    environment = {key: value for key, value in os.environ.items()
                   if key not in ('ATEN_CPU_CAPABILITY', 'QRL_NAV_ARITHMETIC')}
    if 'avx2' not in Path('/proc/cpuinfo').read_text():
        pytest.skip('no AVX2 on this CPU')
    canonical = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                               env=environment, timeout=120)
    assert canonical.stdout.strip() == 'AVX2', canonical.stderr[-2000:]
    native = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                            env={**environment, 'QRL_NAV_ARITHMETIC': 'native'}, timeout=120)
    assert native.stdout.strip() in ('AVX2', 'AVX512'), native.stderr[-2000:]
