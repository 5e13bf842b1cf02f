# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Replay buffer: a numpy ring of transitions (s, a, r, s', terminated), saved with a run."""

from pathlib import Path

import numpy as np
import torch

from qrl_nav.errors import CheckpointError


class ReplayBuffer:
    """Fixed-capacity ring; the oldest transition is overwritten first (CleanRL's semantics)."""

    def __init__(self, capacity: int, obs_dim: int = 6, action_dim: int = 2) -> None:
        if capacity < 1:
            raise ValueError(f'capacity must be >= 1, got {capacity}')
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.actions = np.zeros((capacity, action_dim), dtype=np.float32)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.dones = np.zeros(capacity, dtype=np.float32)
        self.position = 0
        self.full = False

    def __len__(self) -> int:
        return self.capacity if self.full else self.position

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: float,
            terminated: bool) -> None:
        """Store one transition; `terminated` only (truncation is not a terminal state)."""
        self.obs[self.position] = obs
        self.next_obs[self.position] = next_obs
        self.actions[self.position] = action
        self.rewards[self.position] = reward
        self.dones[self.position] = float(terminated)
        self.position = (self.position + 1) % self.capacity
        self.full = self.full or self.position == 0

    def sample(self, batch_size: int, rng: np.random.Generator,
               dtype: torch.dtype = torch.float32) -> dict[str, torch.Tensor]:
        """Uniform sample with replacement, as tensors keyed like `DDPG.update` expects."""
        if len(self) == 0:
            raise ValueError('cannot sample from an empty replay buffer')
        index = rng.integers(0, len(self), size=batch_size)
        return {name: torch.as_tensor(getattr(self, name)[index], dtype=dtype)
                for name in ('obs', 'actions', 'rewards', 'next_obs', 'dones')}

    def state_dict(self) -> dict:
        size = len(self)
        return {'capacity': self.capacity, 'position': self.position, 'full': self.full,
                'obs': self.obs[:size].copy(), 'next_obs': self.next_obs[:size].copy(),
                'actions': self.actions[:size].copy(), 'rewards': self.rewards[:size].copy(),
                'dones': self.dones[:size].copy()}

    def load_state_dict(self, state: dict) -> None:
        if state['capacity'] != self.capacity or state['obs'].shape[1] != self.obs.shape[1]:
            raise CheckpointError(
                f'replay buffer of capacity {state["capacity"]} and obs size '
                f'{state["obs"].shape[1]} does not fit capacity {self.capacity}, '
                f'obs size {self.obs.shape[1]}')
        size = len(state['obs'])
        for name in ('obs', 'next_obs', 'actions', 'rewards', 'dones'):
            getattr(self, name)[:size] = np.asarray(state[name])  # checkpoints hold tensors
        self.position = int(state['position'])
        self.full = bool(state['full'])

    def save(self, path: str | Path) -> None:
        """Write the buffer as a compressed .npz (for offline training or inspection)."""
        np.savez_compressed(path, **self.state_dict())

    @classmethod
    def load(cls, path: str | Path) -> 'ReplayBuffer':
        try:
            with np.load(path) as data:
                state = {key: data[key] for key in data.files}
        except (OSError, ValueError) as error:
            raise CheckpointError(f'{path}: not a replay buffer file ({error})') from None
        buffer = cls(int(state['capacity']), state['obs'].shape[1], state['actions'].shape[1])
        buffer.load_state_dict(state)
        return buffer
