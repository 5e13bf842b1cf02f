# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
How often kept actors' raw actions leave the wheel bounds [0, 10] (the clip study).

For every policy file given: the fraction of action components outside the bounds and
their mean overshoot (rad/s, 0 inside, over all components) on

- ``test``: the states of its 10 deterministic test episodes (the run's evaluation,
  :func:`qrl_nav.learner.evaluation.evaluate_actor`, with a recorder around the actor);
- ``random``: 500 random states of its maze: a uniform free pose (clearance >= 5 cm),
  a uniform yaw and one uniform random action from there (as before ``learning_starts``),
  the observation after it; seeded, the same states for every policy of a maze;
- ``buffer``: where the run directory above ``policies/`` holds a ``checkpoint.pt``,
  the observations of its final replay buffer (the last 20,000 training states).

``--slopes RUN ...`` instead tells, at a run's final checkpoint, how many out-of-bounds
components the critic would pull back inside (:func:`inward_slopes`).

Also the largest |output weight| of the actor, and which side the test actions leave
on (``test_above``: the fraction of components above 10). Usage (from the repository root)::

    PYTHONPATH=$PWD python docs/results/clip_study/posthoc.py POLICY.pt ... --csv OUT.csv
"""

import argparse
import csv
import math
from pathlib import Path

import numpy as np
import torch

from qrl_nav.learner.checkpoint import CHECKPOINT_FORMAT, load_file, load_policy
from qrl_nav.learner.config import make_env
from qrl_nav.learner.ddpg import out_of_bounds
from qrl_nav.learner.evaluation import evaluate_actor, evaluation_config

LOW, HIGH = torch.tensor(0.0), torch.tensor(10.0)
FIELDS = ('policy', 'model', 'maze', 'steps', 'max_abs_w', 'test_oob', 'test_above',
          'test_overshoot',
          'test_successes', 'random_oob', 'random_overshoot', 'buffer_oob', 'buffer_overshoot')


class Recorder(torch.nn.Module):
    """Pass an actor through and keep every raw action it returns."""

    def __init__(self, actor: torch.nn.Module) -> None:
        super().__init__()
        self.actor = actor
        self.actions = []

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        action = self.actor(obs)
        self.actions.append(action.detach())
        return action


def random_states(config, count: int = 500, seed: int = 0) -> torch.Tensor:
    """Observations after one uniform random action from uniform free poses (seeded)."""
    env = make_env(config)
    maze, radius = env.unwrapped.maze, env.unwrapped.drive.base_radius_m
    rng = np.random.default_rng(seed)
    states = []
    while len(states) < count:
        x, y = rng.uniform(0.0, maze.size, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        action = rng.uniform(0.0, 10.0, 2)
        if maze.clearance_m(x, y) - radius < 0.05:
            continue
        env.reset(options={'pose': (x, y, yaw)})
        obs, _, terminated, _, _ = env.step(action)
        if not terminated:
            states.append(obs)
    env.close()
    return torch.as_tensor(np.array(states))


def buffer_states(policy_path: Path, steps: int | None) -> torch.Tensor | None:
    """Return the final replay buffer's observations, for a run's final actor, or None."""
    run = policy_path.parent.parent if policy_path.parent.name == 'policies' \
        else policy_path.parent
    if not (run / 'checkpoint.pt').is_file():
        return None
    state = load_file(run / 'checkpoint.pt', CHECKPOINT_FORMAT)
    if state['global_step'] != steps:
        return None
    return torch.as_tensor(np.asarray(state['buffer']['obs']))  # its filled part


def inward_slopes(run: Path) -> dict:
    """
    Count the out-of-bounds actions the final critic would pull back inside.

    On the replay buffer's states: for every action component outside [0, 10], the sign of
    dQ/da at the clipped action (what 'clip' shows the critic). Inward (dQ/da < 0 above
    10, > 0 below 0) is where 'clip' leaves a component stuck that the critic would move.

    :return: counts: components, outside, inward among them
    """
    from qrl_nav.learner.config import TrainConfig, build_learner

    state = load_file(run / 'checkpoint.pt', CHECKPOINT_FORMAT)
    learner = build_learner(TrainConfig.from_dict(state['config']))
    learner.load_state_dict(state['learner'])
    obs = torch.as_tensor(np.asarray(state['buffer']['obs']))
    with torch.no_grad():
        raw = learner.actor(obs)
    clipped = learner.clip(raw).requires_grad_(True)
    learner.qf1(obs, clipped).sum().backward()
    slope = clipped.grad
    above, below = raw > HIGH, raw < LOW
    inward = (above & (slope < 0)) | (below & (slope > 0))
    return {'run': run.name, 'components': raw.numel(), 'outside': int((above | below).sum()),
            'above': int(above.sum()), 'inward': int(inward.sum()),
            'inward_above': int((inward & above).sum())}


def measure(path: str, states_by_maze: dict) -> dict:
    actor, metadata = load_policy(path)
    config = evaluation_config(actor, metadata)
    recorder = Recorder(actor)
    result = evaluate_actor(recorder, config, config.eval_episodes)
    tested = torch.cat(recorder.actions)
    test = out_of_bounds(tested, LOW, HIGH)
    if config.maze not in states_by_maze:
        states_by_maze[config.maze] = random_states(config)
    with torch.no_grad():
        random = out_of_bounds(actor(states_by_maze[config.maze]), LOW, HIGH)
    outputs = actor.parameter_groups()['output']
    row = {'policy': path, 'model': actor.model_name, 'maze': config.maze,
           'steps': metadata.get('steps'),
           'max_abs_w': max((p.abs().max().item() for p in outputs), default=float('nan')),
           'test_successes': result['successes'],
           'test_oob': test['charts/actor_out_of_bounds'],
           'test_above': (tested > HIGH).float().mean().item(),  # of all components
           'test_overshoot': test['charts/actor_overshoot'],
           'random_oob': random['charts/actor_out_of_bounds'],
           'random_overshoot': random['charts/actor_overshoot']}
    buffer = buffer_states(Path(path), metadata.get('steps')) if Path(path).is_file() \
        else None
    if buffer is not None:
        with torch.no_grad():
            stored = out_of_bounds(actor(buffer), LOW, HIGH)
        row['buffer_oob'] = stored['charts/actor_out_of_bounds']
        row['buffer_overshoot'] = stored['charts/actor_overshoot']
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('policies', nargs='*')
    parser.add_argument('--csv')
    parser.add_argument('--slopes', nargs='+', metavar='RUN', default=[],
                        help='instead: inward_slopes() of these run directories')
    args = parser.parse_args()
    torch.set_num_threads(1)
    for run in args.slopes:
        print(inward_slopes(Path(run)))
    if not args.policies:
        return
    states_by_maze, rows = {}, []
    for path in args.policies:
        row = measure(path, states_by_maze)
        rows.append(row)
        print(', '.join(f'{k}={v:.4g}' if isinstance(v, float) else f'{k}={v}'
                        for k, v in row.items()), flush=True)
    with open(args.csv, 'w', newline='') as handle:
        writer = csv.DictWriter(handle, FIELDS)
        writer.writeheader()
        writer.writerows({k: f'{v:.4g}' if isinstance(v, float) else v for k, v in row.items()}
                         for row in rows)


if __name__ == '__main__':
    main()
