# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Finish the runs of a sweep that are done, for the repository: curve, checkpoint scores.

For every run directory under DIR with an ``eval.json`` and no ``training_curve.png`` yet:
its training curve (``qrl-nav plot``) and the test score of every kept checkpoint actor
(``qrl-nav evaluate --run DIR --checkpoints``, 10 episodes each, the final evaluation's
seed), which shows whether a run learned and then lost it. Then it prints the files of
the finished runs that the repository keeps (the run directory's ``.gitignore`` names
those it does not), one per line, for ``git add``.

Usage: ``python scripts/sweep_results.py docs/results/claims [--episodes 10]`` (or
``scripts/land_runs.sh DIR``, which commits what it lists)
"""

import argparse
import contextlib
from pathlib import Path
import sys

from qrl_nav.cli import main as cli_main

KEPT = ('config.yaml', 'episodes.csv', 'eval.json', 'eval_tail.json', 'summary.json',
        'policy.pt', 'policy_tail.pt', 'checkpoint_evals.csv', 'training_curve.png')


def finish(run: Path, episodes: int) -> None:
    """Write a done run's curve and checkpoint scores (each skipped when there already)."""
    # stdout carries only the file list (for git add): the commands' own output goes to stderr
    with contextlib.redirect_stdout(sys.stderr):
        if (run / 'policies').is_dir() and not (run / 'checkpoint_evals.csv').exists():
            cli_main(['evaluate', '--run', str(run), '--checkpoints', '--episodes',
                      str(episodes), '--json'])
        if not (run / 'training_curve.png').exists():
            cli_main(['plot', str(run), '--out', str(run / 'training_curve.png')])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('sweep', type=Path, help='the sweep directory')
    parser.add_argument('--episodes', type=int, default=10, help='episodes per checkpoint')
    args = parser.parse_args()
    done = sorted(path.parent for path in args.sweep.glob('*/eval.json'))
    for run in done:
        finish(run, args.episodes)
    for run in done:
        for name in KEPT:
            if (run / name).exists():
                print(run / name)
    for name in ('sweep.json', '.gitignore'):
        if (args.sweep / name).exists():
            print(args.sweep / name)
    for path in sorted((args.sweep / 'configs').glob('*.yaml')):
        print(path)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
