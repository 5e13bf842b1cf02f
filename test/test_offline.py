# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Transitions rebuilt from recorded bags equal the environment's; offline training runs."""

import json
from pathlib import Path

from env_replay import replay_in_env
import numpy as np
import pytest

from qrl_nav.cli import main
from qrl_nav.errors import BagError
from qrl_nav.learner.offline import transitions_from_bag

EXAMPLE_BAG = Path(__file__).resolve().parent.parent / 'bags' / 'example_3x3'


def test_example_bag_transitions_equal_the_env():
    transitions, maze = transitions_from_bag(EXAMPLE_BAG)
    assert maze == '3x3' and len(transitions) == 16
    assert transitions[-1].success and transitions[-1].terminated
    assert not any(t.terminated for t in transitions[:-1])
    stack = {name: np.array([getattr(t, name) for t in transitions])
             for name in ('obs', 'action', 'reward', 'next_obs', 'terminated')}
    errors = replay_in_env(stack['obs'], stack['action'], stack['reward'], stack['next_obs'],
                           stack['terminated'], maze)
    assert errors['obs_error'] < 1e-6 and errors['next_obs_error'] < 1e-6
    assert errors['reward_error'] < 1e-6 and errors['done_mismatches'] == 0
    # the scripted driver's return: 15 progress rewards (about 2.3 m) and the goal's +10
    assert 12.0 < stack['reward'].sum() < 12.6


def test_reward_variant_is_applied_to_recorded_transitions():
    from qrl_nav.mdp.reward import RewardConfig
    literal, _ = transitions_from_bag(EXAMPLE_BAG, reward=RewardConfig(variant='paper_literal'))
    default, _ = transitions_from_bag(EXAMPLE_BAG)
    assert sum(t.reward for t in literal) < sum(t.reward for t in default) - 3.0


def test_train_from_bag_end_to_end(tmp_path, capsys):
    out = tmp_path / 'offline'
    assert main(['train', '--from-bag', str(EXAMPLE_BAG), '--model', 'c_7_7', '--steps', '150',
                 '--out', str(out), '--quiet']) == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['transitions'] == 16 and summary['updates'] == 150
    assert summary['maze'] == '3x3'
    assert (out / 'policy.pt').is_file() and (out / 'eval.json').is_file()
    rows = (out / 'updates.csv').read_text().splitlines()
    assert rows[0] == 'update,qf1_loss,actor_loss' and rows[-1].startswith('150,')
    assert '150 updates on 16 transitions' in capsys.readouterr().out


def test_bag_without_commands_is_refused(tmp_path):
    from qrl_nav import transport
    from qrl_nav.bag import BagWriter
    transport.backend_module('dds')  # serialisation only, no participant
    with BagWriter(tmp_path / 'scans', custom_data={'qrl_nav.maze': '3x3'}) as writer:
        writer.add_topic('/scan', transport.msgs.LaserScan, 'sensor')
        writer.write('/scan', transport.msgs.LaserScan(), 1)
    with pytest.raises(BagError, match='no commands on /trainer/cmd_vel or /cmd_vel'):
        transitions_from_bag(tmp_path / 'scans')
