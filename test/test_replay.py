# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The replay ring: order of overwriting, sampling, checkpoints and files."""

import numpy as np
import pytest
import torch

from qrl_nav.errors import CheckpointError
from qrl_nav.learner.replay import ReplayBuffer


def filled(capacity: int, steps: int, obs_dim: int = 6, action_dim: int = 2) -> ReplayBuffer:
    """Step ``k`` stores obs k, next_obs k + 1, action k, reward k, terminated at k = 6."""
    buffer = ReplayBuffer(capacity, obs_dim, action_dim)
    for step in range(steps):
        buffer.add(np.full(obs_dim, step), np.full(obs_dim, step + 1), np.full(action_dim, step),
                   step, step == 6)
    return buffer


def test_replay_ring_overwrites_oldest_and_round_trips(tmp_path):
    buffer = filled(capacity=5, steps=7)
    assert len(buffer) == 5
    # steps 5 and 6 overwrote slots 0 and 1, the oldest
    assert buffer.rewards.tolist() == [5, 6, 2, 3, 4]
    assert buffer.dones.tolist() == [0, 1, 0, 0, 0]
    assert buffer.position == 2 and buffer.full
    batch = buffer.sample(16, np.random.default_rng(0))
    assert batch['obs'].shape == (16, 6) and batch['dones'].shape == (16,)
    assert batch['actions'].shape == (16, 2) and batch['rewards'].shape == (16,)
    assert torch.equal(batch['next_obs'][:, 0], batch['obs'][:, 0] + 1)
    assert torch.equal(batch['actions'][:, 0], batch['obs'][:, 0])
    assert torch.equal(batch['rewards'], batch['obs'][:, 0])
    assert torch.equal(batch['dones'], (batch['obs'][:, 0] == 6).float())
    buffer.save(tmp_path / 'buffer.npz')
    loaded = ReplayBuffer.load(tmp_path / 'buffer.npz')
    assert loaded.position == buffer.position and loaded.full
    for name in ('obs', 'next_obs', 'actions', 'rewards', 'dones'):
        assert np.array_equal(getattr(loaded, name), getattr(buffer, name)), name


def test_a_partial_ring_samples_only_what_it_holds():
    buffer = filled(capacity=10, steps=3)
    assert len(buffer) == 3 and not buffer.full and buffer.position == 3
    batch = buffer.sample(200, np.random.default_rng(1))
    assert set(batch['rewards'].tolist()) == {0.0, 1.0, 2.0}  # never an empty slot's zeros...
    assert batch['obs'].dtype == torch.float32
    # ...and uniform: each held transition about a third of the draws
    counts = np.bincount(batch['rewards'].numpy().astype(int), minlength=3)
    assert counts.min() > 40
    full = filled(capacity=3, steps=3)
    assert len(full) == 3 and full.full and full.position == 0


def test_sample_is_the_generators_indices_in_the_asked_dtype():
    buffer = filled(capacity=8, steps=8)
    batch = buffer.sample(5, np.random.default_rng(3), dtype=torch.float64)
    expected = np.random.default_rng(3).integers(0, 8, size=5)
    assert batch['rewards'].tolist() == expected.astype(float).tolist()
    assert all(value.dtype == torch.float64 for value in batch.values())


def test_shapes_follow_obs_and_action_sizes(tmp_path):
    empty = ReplayBuffer(4)
    assert len(empty) == 0 and empty.position == 0 and empty.full is False
    buffer = filled(capacity=4, steps=2, obs_dim=3, action_dim=1)
    assert buffer.obs.shape == buffer.next_obs.shape == (4, 3)
    assert buffer.actions.shape == (4, 1)
    assert buffer.rewards.shape == buffer.dones.shape == (4,)
    buffer.save(tmp_path / 'small.npz')
    loaded = ReplayBuffer.load(tmp_path / 'small.npz')
    assert loaded.obs.shape == (4, 3) and loaded.actions.shape == (4, 1)


def test_the_ring_stores_float32():
    buffer = ReplayBuffer(2)
    buffer.add(np.full(6, 0.1), np.full(6, 0.2), np.full(2, 0.3), 0.4, True)
    for name, value in (('obs', 0.1), ('next_obs', 0.2), ('actions', 0.3), ('rewards', 0.4),
                        ('dones', 1.0)):
        stored = getattr(buffer, name)
        assert stored.dtype == np.float32, name
        assert stored.reshape(2, -1)[0].tolist() == [float(np.float32(value))] * (
            stored.size // 2), name


def test_state_dict_holds_what_was_added_and_loads_back():
    buffer = filled(capacity=5, steps=3)
    state = buffer.state_dict()
    assert (state['capacity'], state['position'], state['full']) == (5, 3, False)
    assert state['rewards'].tolist() == [0, 1, 2] and state['obs'].shape == (3, 6)
    assert state['next_obs'][:, 0].tolist() == [1, 2, 3]
    assert state['actions'][:, 0].tolist() == [0, 1, 2]
    assert state['dones'].tolist() == [0, 0, 0]
    other = ReplayBuffer(5)
    other.load_state_dict({**state, 'obs': torch.as_tensor(state['obs'])})  # as checkpoints
    assert len(other) == 3 and other.position == 3 and not other.full
    for name in ('obs', 'next_obs', 'actions', 'rewards', 'dones'):
        assert np.array_equal(getattr(other, name), getattr(buffer, name)), name


def test_errors_name_what_is_wrong(tmp_path):
    with pytest.raises(ValueError, match='^capacity must be >= 1, got 0$'):
        ReplayBuffer(0)
    assert len(ReplayBuffer(1)) == 0
    with pytest.raises(ValueError, match='^cannot sample from an empty replay buffer$'):
        ReplayBuffer(3).sample(1, np.random.default_rng(0))
    state = filled(capacity=5, steps=2).state_dict()
    with pytest.raises(CheckpointError, match=r'^replay buffer of capacity 5 and obs size 6 does '
                                              r'not fit capacity 4, obs size 6$'):
        ReplayBuffer(4).load_state_dict(state)
    with pytest.raises(CheckpointError, match='obs size 6 does not fit capacity 5, obs size 3'):
        ReplayBuffer(5, obs_dim=3).load_state_dict(state)
    path = tmp_path / 'not_a_buffer.npz'
    path.write_text('hello')
    with pytest.raises(CheckpointError, match=f'^{path}: not a replay buffer file'):
        ReplayBuffer.load(path)
