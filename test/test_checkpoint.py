# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Checkpoint and policy files: loading never runs code; old checkpoints convert once."""

import numpy as np
import pytest
import torch

from qrl_nav.cli import main
from qrl_nav.errors import CheckpointError
from qrl_nav.learner.checkpoint import CHECKPOINT_FORMAT, load_file, load_policy, upgrade_file
from qrl_nav.nodes.agent_node import load_actor

TINY = ['--model', 'c_7_7', '--maze', '3x3', '--seed', '3', '--learning-starts', '100',
        '--checkpoint-every', '100', '--quiet']


class _RunsCode:
    """Unpickling this object calls ``os.system`` (what a crafted .pt would do)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        import os
        return os.system, (f'touch {self.marker}',)


def test_a_file_whose_unpickling_runs_code_is_refused(tmp_path):
    marker = tmp_path / 'ran'
    crafted = tmp_path / 'policy.pt'
    torch.save({'format': 'qrl_nav.policy', 'version': 1, 'model_name': 'c_7_7',
                'actor': {}, 'metadata': {'x': _RunsCode(marker)}}, crafted)
    for load in (lambda: load_policy(str(crafted)), lambda: load_actor(str(crafted)),
                 lambda: load_file(crafted, CHECKPOINT_FORMAT)):
        with pytest.raises(CheckpointError, match='refused'):
            load()
    assert main(['evaluate', '--policy', str(crafted)]) == 2
    assert not marker.exists()  # nothing it carries ran


def test_checkpoints_hold_no_numpy_and_load_weights_only(tmp_path):
    out = tmp_path / 'run'
    assert main(['train', *TINY, '--steps', '250', '--no-eval', '--out', str(out)]) == 0
    state = torch.load(out / 'checkpoint.pt', weights_only=True)  # raises on any pickle
    assert state['version'] == 2 and torch.is_tensor(state['buffer']['obs'])
    assert state['buffer']['obs'].dtype == torch.float32 and len(state['buffer']['obs']) == 250


def test_a_version_1_checkpoint_is_refused_then_upgraded_and_resumes(tmp_path, capsys):
    out = tmp_path / 'run'
    assert main(['train', *TINY, '--steps', '250', '--no-eval', '--out', str(out)]) == 0
    path = out / 'checkpoint.pt'
    state = torch.load(path, weights_only=True)
    # What version 1 wrote: numpy arrays for the buffer and the observation.
    old = {**state, 'version': 1, 'obs': np.asarray(state['obs']),
           'buffer': {key: value.numpy() if torch.is_tensor(value) else value
                      for key, value in state['buffer'].items()}}
    torch.save(old, path)
    with pytest.raises(CheckpointError, match='checkpoint upgrade'):
        load_file(path, CHECKPOINT_FORMAT)
    assert main(['checkpoint', 'upgrade', str(out)]) == 0
    assert 'converted from format version 1 to 2' in capsys.readouterr().out
    upgraded = load_file(path, CHECKPOINT_FORMAT)
    for key in ('obs', 'next_obs', 'actions', 'rewards', 'dones'):
        np.testing.assert_array_equal(np.asarray(upgraded['buffer'][key]), old['buffer'][key])
    assert 'nothing to do' in upgrade_file(path)
    assert main(['train', '--resume', str(out), '--steps', '300', '--quiet', '--no-eval']) == 0
