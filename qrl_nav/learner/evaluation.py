# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The test of a trained actor: deterministic episodes with seeded start noise (Table 1).

One evaluation for every run and policy: the actor acts without exploration noise; each
of ``episodes`` test episodes starts at the maze start plus a uniform offset drawn from
``eval_seed``; steps are averaged over successful episodes only, as in the paper's
Table 1; standard deviations are over episodes (ddof 0). Evaluating a run or a policy
uses the run's own settings (reward variant, episode length, start noise, model
options), read from its ``config.yaml`` or from the policy file's metadata.
"""

import csv
import json
import os
from pathlib import Path

import numpy as np
import torch

from qrl_nav.errors import ConfigError
from qrl_nav.learner.checkpoint import load_policy, model_options
from qrl_nav.learner.config import TrainConfig, make_env
from qrl_nav.learner.tail import TAIL_POLICY

# What a policy's metadata may carry of its run, beyond the model options.
RUN_SETTINGS = ('reward_variant', 'max_episode_steps', 'eval_start_noise_m',
                'eval_start_noise_yaw_rad')
CHECKPOINT_EVAL_FIELDS = ('global_step', 'successes', 'episodes', 'reward_mean', 'reward_std',
                          'steps_mean', 'steps_std')


def evaluate_actor(actor: torch.nn.Module, config: TrainConfig, episodes: int,
                   record_paths: bool = False) -> dict:
    """
    Run the deterministic actor for ``episodes`` test episodes.

    :param actor: an actor in eval mode (observation batch -> wheel speeds)
    :param config: the run's settings (maze, reward, episode length, start noise, seed)
    :param episodes: number of test episodes
    :param record_paths: also return each episode's (x, y) path under ``'paths'``
    :return: ``{'successes', 'episodes', 'reward_mean', 'reward_std', 'steps_mean',
        'steps_std'}``; no success gives ``steps_mean = steps_std = None``
    """
    torch.set_num_threads(config.threads)
    env = make_env(config, evaluation=True)
    low, high = env.action_space.low, env.action_space.high
    returns, steps, successes, paths = [], [], 0, []
    obs, _ = env.reset(seed=config.eval_seed)
    for _ in range(episodes):
        path = [env.unwrapped.world.pose()[:2]] if record_paths else None
        episode_return, episode_steps, done, info = 0.0, 0, False, {}
        while not done:
            with torch.no_grad():
                action = actor(torch.as_tensor(obs).unsqueeze(0)).squeeze(0).numpy()
            obs, reward, terminated, truncated, info = env.step(np.clip(action, low, high))
            episode_return += reward
            episode_steps += 1
            done = terminated or truncated
            if record_paths:
                path.append(tuple(info['pose'][:2]))
        returns.append(episode_return)
        if info['success']:
            successes += 1
            steps.append(episode_steps)
        paths.append(path)
        obs, _ = env.reset()
    env.close()
    result = {'successes': successes, 'episodes': episodes,
              'reward_mean': round(float(np.mean(returns)), 4),
              'reward_std': round(float(np.std(returns)), 4),
              'steps_mean': round(float(np.mean(steps)), 2) if steps else None,
              'steps_std': round(float(np.std(steps)), 2) if steps else None}
    if record_paths:
        result['paths'] = paths
    return result


def evaluation_config(actor: torch.nn.Module, metadata: dict, maze: str | None = None,
                      eval_seed: int | None = None, run_dir: str | Path | None = None
                      ) -> TrainConfig:
    """
    Build the TrainConfig that evaluates a loaded policy as its run's final evaluation did.

    :param actor: from :func:`qrl_nav.learner.checkpoint.load_policy`
    :param metadata: the policy's metadata (model options, training maze, run settings)
    :param maze: test maze (default: the training maze, else 3x3)
    :param eval_seed: seed of the test episodes' start noise (default: the run's)
    :param run_dir: the run directory, whose ``config.yaml`` then gives the settings
    :return: the config for :func:`evaluate_actor`
    """
    config_path = Path(run_dir) / 'config.yaml' if run_dir is not None else None
    if config_path is not None and config_path.is_file():
        values = TrainConfig.from_yaml(config_path).to_dict()
    else:
        values = {'model': actor.model_name, 'maze': metadata.get('maze', '3x3'),
                  **{key: metadata[key] for key in RUN_SETTINGS if key in metadata}}
    values.update(model_options(metadata))
    values['model'] = actor.model_name
    if maze is not None:
        values['maze'] = maze
    if eval_seed is not None:
        values['eval_seed'] = eval_seed
    return TrainConfig.from_dict(values)


def final_evaluation(out: Path, config: TrainConfig) -> dict:
    """
    Test a finished run's ``policy.pt`` with the run's config; write ``eval.json``.

    A run with a tail-averaged actor (``policy_tail.pt``) has it tested first, on the same
    episodes, into ``eval_tail.json``: ``eval.json`` marks a run done, so a done run has
    both.

    :return: the final actor's result; with ``'tail_average'``, the averaged actor's
    """
    tail = None
    if (Path(out) / TAIL_POLICY).is_file():
        actor, _ = load_policy(str(Path(out) / TAIL_POLICY))
        tail = evaluate_actor(actor, config, config.eval_episodes)
        (Path(out) / 'eval_tail.json').write_text(json.dumps(tail, indent=2) + '\n')
    actor, _ = load_policy(str(out))
    result = evaluate_actor(actor, config, config.eval_episodes)
    (Path(out) / 'eval.json').write_text(json.dumps(result, indent=2) + '\n')
    return result if tail is None else {**result, 'tail_average': tail}


def evaluate_checkpoints(run_dir: str | Path, episodes: int, seed: int | None = None,
                         maze: str | None = None) -> list[dict]:
    """
    Evaluate the actor of every checkpoint of a run, as the final evaluation does.

    :param run_dir: training run directory with ``policies/policy_<step>.pt``
    :param episodes: test episodes per checkpoint
    :param seed: seed of the test episodes' start noise (default: the run's)
    :param maze: test maze (default: the training maze)
    :return: one row per checkpoint (:data:`CHECKPOINT_EVAL_FIELDS`), also written to
        ``checkpoint_evals.csv`` in the run
    """
    paths = sorted((Path(run_dir) / 'policies').glob('policy_*.pt'))
    if not paths:
        raise ConfigError(f'{run_dir}: no policies/policy_<step>.pt (runs keep them from '
                          f'their first checkpoint on)')
    rows = []
    for path in paths:
        actor, metadata = load_policy(str(path))
        config = evaluation_config(actor, metadata, maze, seed, run_dir=run_dir)
        result = evaluate_actor(actor, config, episodes)
        rows.append({'global_step': metadata.get('steps'), **result})
    path = Path(run_dir) / 'checkpoint_evals.csv'
    partial = path.with_name(path.name + '.tmp')  # a kill mid-write leaves no half table
    with open(partial, 'w', newline='') as handle:
        writer = csv.DictWriter(handle, CHECKPOINT_EVAL_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(partial, path)
    return rows
