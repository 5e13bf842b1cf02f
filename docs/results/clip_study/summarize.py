# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Markdown tables of the clip study's runs: out-of-bounds fraction over training, results.

``actor_out_of_bounds`` in episodes.csv is the fraction of the last actor update's batch
(64 states x 2 wheels) outside [0, 10] at each episode's end; this averages it over the
episodes of each 20,000-step window. Usage::

    python docs/results/clip_study/summarize.py RUN_DIR ...
"""

import csv
import json
from pathlib import Path
import sys

import yaml

WINDOWS = [(5_000, 20_000), (20_000, 40_000), (40_000, 60_000), (60_000, 80_000),
           (80_000, 100_000), (100_000, 120_001)]


def read_csv(path: Path) -> list[dict]:
    with open(path, newline='') as handle:
        return list(csv.DictReader(handle))


def window_means(rows: list[dict], key: str) -> list[float | None]:
    means = []
    for start, stop in WINDOWS:
        values = [float(row[key]) for row in rows
                  if start < int(row['global_step']) <= stop and row[key] != '']
        means.append(sum(values) / len(values) if values else None)
    return means


def describe(run: Path) -> dict:
    config = yaml.safe_load((run / 'config.yaml').read_text())
    episodes = read_csv(run / 'episodes.csv')
    result = json.loads((run / 'eval.json').read_text()) if (run / 'eval.json').is_file() \
        else None
    checkpoints = read_csv(run / 'checkpoint_evals.csv') \
        if (run / 'checkpoint_evals.csv').is_file() else []
    return {'run': run.name, 'model': config['model'],
            'variant': config['ddpg'].get('actor_loss_clip'),
            'oob': window_means(episodes, 'actor_out_of_bounds'),
            'success': window_means(episodes, 'success'),
            'last_step': int(episodes[-1]['global_step']), 'eval': result,
            'checkpoints': [int(row['successes']) for row in checkpoints]}


def fmt(values: list[float | None], scale: float = 100.0) -> str:
    return ' / '.join('-' if v is None else f'{scale * v:.0f}' for v in values)


def main(runs: list[str]) -> None:
    print('| run | actor_loss_clip | out of bounds, % (5-20k / 20-40k / ... / 100-120k) '
          '| training successes, % (same windows) | final SR | final reward '
          '| checkpoint SRs (10k, 20k, ..., 120k) |')
    print('|---|---|---|---|---|---|---|')
    for run in runs:
        row = describe(Path(run))
        result = row['eval']
        sr = f'{result["successes"]}/{result["episodes"]}' if result else \
            f'(at {row["last_step"]} steps)'
        reward = f'{result["reward_mean"]:.2f} +- {result["reward_std"]:.2f}' if result else ''
        print(f'| {row["run"]} | {row["variant"]} | {fmt(row["oob"])} | '
              f'{fmt(row["success"])} | {sr} | {reward} | '
              f'{" ".join(map(str, row["checkpoints"]))} |')


if __name__ == '__main__':
    main(sys.argv[1:])
