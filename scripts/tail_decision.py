# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Would a tail-averaged actor test steadier than the final one? Replay it on kept actors.

For runs trained with an actor kept every 1,000 steps (``--checkpoint-every 1000``), this
pretends each run ended at every ``--every``-th step from ``--from-step`` on, and tests at
each such end T, on the run's 10 test episodes: the actor kept at T (the paper's final
actor, had the run ended there) and, for each window W, the mean of the kept actors'
weights over (T - W, T], averaged by :class:`qrl_nav.learner.tail.TailAverage` as
training does. Kept actors fall at the first episode end past each multiple of 1,000
steps, a few steps after the snapshots that training averages.

Usage: ``python scripts/tail_decision.py RUN_DIR [...] --windows 5000 10000 20000
--out FILE.csv`` (one row per run and end step: successes and reward of each actor).
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import csv
from functools import partial
from pathlib import Path

from qrl_nav.learner.checkpoint import load_policy
from qrl_nav.learner.evaluation import evaluate_actor, evaluation_config
from qrl_nav.learner.tail import TailAverage


def run_rows(run: Path, windows: list[int], from_step: int, every: int) -> list[dict]:
    """Test the kept and averaged actors of one run at each pretended end step."""
    kept = [load_policy(str(path)) for path in sorted((run / 'policies').glob('policy_*.pt'))]
    # each kept actor stands for the snapshot at the multiple of 1,000 it follows
    kept = [(metadata['steps'] // 1000 * 1000, actor, metadata) for actor, metadata in kept]
    config = evaluation_config(kept[0][1], kept[0][2], run_dir=run)
    rows = []
    for end, actor, _ in kept:
        if end < from_step or end % every:
            continue
        result = evaluate_actor(actor, config, config.eval_episodes)
        row = {'run': run.name, 'end_step': end, 'final_successes': result['successes'],
               'final_reward': result['reward_mean']}
        for window in windows:
            tail = TailAverage(window, end)
            for step, other, _ in kept:
                if end - window < step <= end:
                    tail.add(other, step)
            averaged = evaluate_actor(tail.actor(actor), config, config.eval_episodes)
            row[f'tail_{window}_successes'] = averaged['successes']
            row[f'tail_{window}_reward'] = averaged['reward_mean']
        rows.append(row)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('runs', type=Path, nargs='+')
    parser.add_argument('--windows', type=int, nargs='+', default=[5000, 10000, 20000])
    parser.add_argument('--from-step', type=int, default=60_000)
    parser.add_argument('--every', type=int, default=2000, help='a multiple of 1,000')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--out', type=Path, required=True)
    args = parser.parse_args()
    with ProcessPoolExecutor(args.workers) as pool:
        work = partial(run_rows, windows=args.windows, from_step=args.from_step,
                       every=args.every)
        rows = [row for rows in pool.map(work, args.runs) for row in rows]
    with open(args.out, 'w', newline='') as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
