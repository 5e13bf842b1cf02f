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
average); ``--final-only`` tests the last step alone.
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('runs', type=Path, nargs='+')
    parser.add_argument('--window', type=int, default=5)
    parser.add_argument('--from-step', type=int, default=60_000)
    parser.add_argument('--episodes', type=int, default=10)
    parser.add_argument('--final-only', action='store_true')
    args = parser.parse_args()
    writer = csv.writer(sys.stdout)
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
