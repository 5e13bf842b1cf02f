# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The README's main job, end to end with a shorter training budget (slow: ~2 minutes)."""

import json
import os

from node_processes import domain_id
import pytest

from qrl_nav.cli import main


@pytest.mark.slow
@pytest.mark.dds
def test_demo_writes_every_result(tmp_path, monkeypatch):
    monkeypatch.delenv('CYCLONEDDS_URI', raising=False)
    monkeypatch.setenv('ROS_DOMAIN_ID', domain_id('test_demo'))
    monkeypatch.setenv('QRL_NAV_DDS_TAG', f'qrl_nav_test_demo_{os.getpid()}')
    monkeypatch.setenv('QRL_NAV_TRANSPORT', 'dds')
    out = tmp_path / 'demo'
    assert main(['demo', '--out', str(out), '--episodes', '1', '--train-steps', '3000']) == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['evaluate']['successes'] == 10
    assert summary['dds']['successes'] == 1
    for name in ('eval_trajectories.png', 'training_curve.png', 'dds/dds_trajectory.png'):
        assert (out / name).stat().st_size > 10_000, name
    assert (out / 'dds' / 'bag_0' / 'metadata.yaml').is_file()
