# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""A shipped policy over DDS: sim_node, agent_node and the episode runner as processes."""

import os
from pathlib import Path

from node_processes import domain_id
import pytest

from qrl_nav.bag import BagReader
from qrl_nav.mdp.reward import NEAR_OPTIMAL_STEPS, THRESHOLDS
from qrl_nav.nodes.deploy import run_dds_episodes, split_episodes

pytestmark = pytest.mark.dds


def test_split_episodes_cuts_at_resets():
    path = [(0.5, 0.5), (0.6, 0.5), (2.4, 2.4), (0.5, 0.5), (0.7, 0.5)]
    assert split_episodes(path) == [[(0.5, 0.5), (0.6, 0.5)], [(2.4, 2.4)],
                                    [(0.5, 0.5), (0.7, 0.5)]]


def test_shipped_policy_reaches_the_goal_over_dds(tmp_path, monkeypatch):
    monkeypatch.delenv('CYCLONEDDS_URI', raising=False)
    monkeypatch.setenv('ROS_DOMAIN_ID', domain_id('test_deploy'))
    monkeypatch.setenv('QRL_NAV_DDS_TAG', f'qrl_nav_test_deploy_{os.getpid()}')
    monkeypatch.setenv('QRL_NAV_TRANSPORT', 'dds')
    summary = run_dds_episodes('c_256_256_3x3', '3x3', 2, tmp_path, timeout_s=180)
    assert summary['episodes'] == 2 and summary['successes'] == 2
    # the shipped policy clears the paper's tolerant threshold t2 in at most 150 % of the
    # near-optimal steps (its definition)
    assert summary['steps_mean'] <= 1.5 * NEAR_OPTIMAL_STEPS['3x3']
    assert summary['reward_mean'] > THRESHOLDS['3x3'][1]
    topics = BagReader(summary['bag']).info()['topics']
    # one answer a step, repeated if sim_node resent an observation under load
    assert topics['/trainer/cmd_vel']['count'] >= summary['steps']
    assert topics['/initialpose']['count'] >= 2  # the first episode and the second
    assert topics['/scan']['count'] >= summary['steps'] + 2
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([Path(summary['bag'])],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        odom = [c for c in reader.connections if c.topic == '/odom']
        xs = [reader.deserialize(raw, c.msgtype).pose.pose.position.x
              for c, _, raw in reader.messages(connections=odom)]
    assert len(xs) == topics['/odom']['count'] and max(xs) > 2.0  # reached the goal column
    assert (tmp_path / 'dds_trajectory.png').stat().st_size > 1000
