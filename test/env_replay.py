# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Test helper: replay recorded transitions in ``MazeEnv`` and measure the differences."""

import numpy as np

from sim_node.env import MazeEnv


def replay_in_env(obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                  next_obs: np.ndarray, dones: np.ndarray, maze: str = '3x3',
                  max_steps: int = 100, scan_rays: int = 360,
                  episode_lengths: list[int] | None = None) -> dict:
    """
    Replay recorded transitions' actions in ``MazeEnv`` and compare what it computes.

    Episodes start at the maze start and end after a terminal transition or ``max_steps``
    transitions, as trainer_node runs them: the tests check topic training and bags against
    the in-process environment with it.

    :param obs: (N, 6) observations s
    :param actions: (N, 2) wheel speeds a
    :param rewards: (N,) rewards r
    :param next_obs: (N, 6) next observations s'
    :param dones: (N,) terminated flags
    :param maze: maze name
    :param max_steps: the episode step limit of the recording
    :param scan_rays: LiDAR rays of the recording's sim
    :param episode_lengths: transitions of each episode, in order (episodes.csv's steps),
        where episodes may also end early (a restarted simulator); the rest after them is
        one more episode
    :return: ``{'transitions', 'episodes', 'obs_error', 'next_obs_error', 'reward_error',
        'done_mismatches'}`` (errors are maximum absolute differences)
    """
    obs, actions, rewards, next_obs, dones = (np.asarray(values) for values in (
        obs, actions, rewards, next_obs, dones))  # checkpoints hold tensors
    env = MazeEnv(maze, max_steps=max_steps, scan_rays=scan_rays)
    errors = {'transitions': len(actions), 'episodes': 0, 'obs_error': 0.0,
              'next_obs_error': 0.0, 'reward_error': 0.0, 'done_mismatches': 0}
    current, steps = None, 0
    ends = set(np.cumsum(episode_lengths).tolist()) if episode_lengths else set()
    try:
        for index in range(len(actions)):
            if current is None or index in ends:
                current, _ = env.reset()
                errors['episodes'] += 1
                steps = 0
            errors['obs_error'] = max(errors['obs_error'],
                                      float(np.abs(current - obs[index]).max()))
            current, reward, terminated, truncated, _ = env.step(actions[index])
            steps += 1
            errors['next_obs_error'] = max(errors['next_obs_error'],
                                           float(np.abs(current - next_obs[index]).max()))
            errors['reward_error'] = max(errors['reward_error'],
                                         abs(float(reward) - float(rewards[index])))
            errors['done_mismatches'] += int(bool(terminated) != bool(dones[index]))
            if terminated or truncated or steps >= max_steps:
                current = None
    finally:
        env.close()
    return errors
