# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Test actors averaged over a run's recent checkpoints, beside the checkpoints themselves.

A question of the late-swing study (``docs/results/swing/``): is the final actor's score a
draw from an actor that moves a lot between nearby checkpoints, so that an average of
the last few actors' weights (as stochastic weight averaging does) would test steadier?
Each averaged actor is the element-wise mean of the weights of the ``window`` actors
kept up to that step, tested exactly as the checkpoints are (the run's test episodes).

Usage: ``python scripts/swing_averaged.py RUN_DIR [RUN_DIR ...] --window 5 --from-step
60000`` (prints a CSV: run, global_step, successes of the actor, successes of the
average); ``--final-only`` tests the last step alone. ``--target`` tests instead, beside
the final actor, the Polyak-averaged target actor of the run's last checkpoint (DDPG
keeps it for the TD target; with tau 0.005 it averages about the last 200 actor updates).
"""

import argparse
import copy
import csv
from pathlib import Path
import sys

import torch

from qrl_nav.learner.checkpoint import load_policy
from qrl_nav.learner.evaluation import evaluate_actor, evaluation_config


def averaged(actors: list[torch.nn.Module]) -> torch.nn.Module:
    """Return a copy of the last actor holding the element-wise mean of all their weights."""
    states = [actor.state_dict() for actor in actors]
    mean = {key: torch.stack([state[key] for state in states]).mean(dim=0)
            for key in states[-1]}
    result = copy.deepcopy(actors[-1])
    result.load_state_dict(mean)
    return result


def target_scores(run: Path, episodes: int) -> tuple[int, int, int]:
    """Return (step, successes of the final actor, of the checkpoint's target actor)."""
    actor, metadata = load_policy(str(run / 'policy.pt'))
    state = torch.load(run / 'checkpoint.pt', map_location='cpu', weights_only=False)
    if state['global_step'] != metadata['steps']:
        raise SystemExit(f'{run}: checkpoint at step {state["global_step"]}, policy at '
                         f'{metadata["steps"]}')
    learner = state['learner']
    for name, value in actor.state_dict().items():  # the checkpoint is this policy's run
        if not torch.equal(value, learner['actor'][name]):
            raise SystemExit(f'{run}: checkpoint actor differs from policy.pt at {name}')
    target = copy.deepcopy(actor)
    target.load_state_dict(learner['actor_target'])
    config = evaluation_config(actor, metadata, run_dir=run)
    return (metadata['steps'], evaluate_actor(actor, config, episodes)['successes'],
            evaluate_actor(target, config, episodes)['successes'])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('runs', type=Path, nargs='+')
    parser.add_argument('--window', type=int, default=5)
    parser.add_argument('--from-step', type=int, default=60_000)
    parser.add_argument('--episodes', type=int, default=10)
    parser.add_argument('--final-only', action='store_true')
    parser.add_argument('--target', action='store_true')
    args = parser.parse_args()
    writer = csv.writer(sys.stdout)
    if args.target:
        writer.writerow(['run', 'global_step', 'actor_successes', 'target_actor_successes'])
        for run in args.runs:
            writer.writerow([run.name, *target_scores(run, args.episodes)])
            sys.stdout.flush()
        return 0
    writer.writerow(['run', 'global_step', 'actor_successes',
                     f'mean_of_{args.window}_successes'])
    for run in args.runs:
        paths = sorted((run / 'policies').glob('policy_*.pt'))
        loaded = [load_policy(str(path)) for path in paths]
        for index, (actor, metadata) in enumerate(loaded):
            if (metadata['steps'] < args.from_step or index + 1 < args.window
                    or args.final_only and index + 1 < len(loaded)):
                continue
            config = evaluation_config(actor, metadata, run_dir=run)
            alone = evaluate_actor(actor, config, args.episodes)['successes']
            window = [a for a, _ in loaded[index + 1 - args.window:index + 1]]
            mean = evaluate_actor(averaged(window), config, args.episodes)['successes']
            writer.writerow([run.name, metadata['steps'], alone, mean])
            sys.stdout.flush()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
