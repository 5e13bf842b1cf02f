# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The hardware study: shipped circuit policies under finite shots, noise and a fake device.

For every policy and mode it runs the ordinary test (``qrl-nav evaluate``'s, the policy's
maze, its seeded start noise) with the actor read out as :func:`hardware_actor` says, and
appends one row to ``results.csv`` in OUT (resumable: rows already there are skipped).
Then it writes ``results.md`` (the table) and ``sr_vs_shots_and_noise.png``.

Modes: ``exact``, ``shots:N``, ``depolarizing:P`` (P after every CZ, P/10 after every
one-qubit gate, exact expectation values), ``backend:NAME`` (Qiskit Aer on a fake IBM
device, ``--backend-shots`` shots per step; only for the policies of ``--backend-mazes``).

Usage: ``nice -n 10 python scripts/hardware_results.py --out docs/results/hardware``
"""

import argparse
import csv
from pathlib import Path
import time

from qrl_nav.learner.checkpoint import load_policy
from qrl_nav.learner.evaluation import evaluate_actor, evaluation_config
from qrl_nav.learner.hardware import hardware_actor
from qrl_nav.render import plot_hardware_results

POLICIES = ('q_8_5_3x3', 'q_8_5_4x4', 'q_8_5_5x5')
MODES = ('exact', 'shots:16', 'shots:64', 'shots:256', 'shots:1024', 'depolarizing:0.0001',
         'depolarizing:0.001', 'depolarizing:0.01', 'backend:fake_torino')
FIELDS = ('policy', 'maze', 'mode', 'shots', 'noise', 'backend', 'successes', 'episodes',
          'reward_mean', 'reward_std', 'steps_mean', 'steps_std', 'wall_s', 'depth',
          'two_qubit_gates', 'physical_qubits')


def readout_options(mode: str, backend_shots: int) -> dict:
    """Return :func:`hardware_actor`'s options for a mode name."""
    kind, _, value = mode.partition(':')
    if kind == 'exact':
        return {}
    if kind == 'shots':
        return {'shots': int(value)}
    if kind == 'depolarizing':
        return {'noise': mode}
    if kind == 'backend':
        return {'backend': value, 'shots': backend_shots}
    raise ValueError(f'unknown mode {mode!r}')


def policy_label(policy: str) -> str:
    """Name a policy: a shipped name as it is, a run's policy.pt after its run directory."""
    return Path(policy).parent.name if Path(policy).name == 'policy.pt' else policy


def evaluate_mode(policy: str, mode: str, episodes: int, backend_shots: int) -> dict:
    """Run one policy's test in one mode and return its row."""
    actor, metadata = load_policy(policy)
    config = evaluation_config(actor, metadata)
    options = readout_options(mode, backend_shots)
    start = time.perf_counter()
    if options:
        actor = hardware_actor(actor, seed=config.eval_seed, **options)
    result = evaluate_actor(actor, config, episodes)
    row = {'policy': policy_label(policy), 'maze': config.maze, 'mode': mode,
           'shots': options.get('shots', ''), 'noise': options.get('noise', ''),
           'backend': options.get('backend', ''), **result,
           'wall_s': round(time.perf_counter() - start, 1)}
    stats = getattr(actor.circuit, 'stats', None) if options else None
    if stats:
        row.update(depth=stats['depth'], two_qubit_gates=stats['two_qubit_gates'],
                   physical_qubits=' '.join(map(str, stats['physical_qubits'])))
    return row


def read_rows(path: Path) -> list[dict]:
    """Return the rows of results.csv (none when it does not exist)."""
    if not path.exists():
        return []
    with open(path, newline='') as handle:
        return list(csv.DictReader(handle))


def markdown(rows: list[dict]) -> str:
    """Format the rows as a Markdown table."""
    lines = ['| policy | mode | SR | reward | steps (successful) | wall time | device circuit |',
             '|---|---|---|---|---|---:|---|']
    for row in rows:
        steps = (f'{float(row["steps_mean"]):.1f} +- {float(row["steps_std"]):.1f}'
                 if row['steps_mean'] not in ('', None) else '-')
        device = (f'depth {row["depth"]}, {row["two_qubit_gates"]} CZ on qubits '
                  f'{row["physical_qubits"]}' if row.get('depth') else '')
        lines.append(f'| {row["policy"]} | {row["mode"]} | {row["successes"]}/{row["episodes"]} '
                     f'| {float(row["reward_mean"]):.2f} +- {float(row["reward_std"]):.2f} '
                     f'| {steps} | {float(row["wall_s"]):.0f} s | {device} |')
    return '\n'.join(lines) + '\n'


def pivot_markdown(rows: list[dict]) -> str:
    """Format the rows as one line per mode and one column per policy (SR, reward, steps)."""
    policies = sorted({row['policy'] for row in rows})
    modes = list(dict.fromkeys(row['mode'] for row in rows))
    by_key = {(row['policy'], row['mode']): row for row in rows}
    lines = ['| mode | ' + ' | '.join(policies) + ' | wall time (s) |',
             '|---|' + '---|' * len(policies) + '---|']
    for mode in modes:
        cells, times = [], []
        for policy in policies:
            row = by_key.get((policy, mode))
            if row is None:
                cells.append('not run')
                continue
            steps = (f', {float(row["steps_mean"]):.1f} steps'
                     if row['steps_mean'] not in ('', None) else '')
            cells.append(f'{row["successes"]}/{row["episodes"]}, '
                         f'{float(row["reward_mean"]):.2f}{steps}')
            times.append(f'{float(row["wall_s"]):.0f}')
        lines.append(f'| {mode} | ' + ' | '.join(cells) + f' | {" / ".join(times)} |')
    return '\n'.join(lines) + '\n'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('--out', type=Path, default=Path('docs/results/hardware'))
    parser.add_argument('--episodes', type=int, default=30)
    parser.add_argument('--policies', nargs='+', default=list(POLICIES))
    parser.add_argument('--modes', nargs='+', default=list(MODES))
    parser.add_argument('--backend-shots', type=int, default=1024)
    parser.add_argument('--backend-mazes', nargs='+', default=['3x3'],
                        help='run backend modes only for the policies of these mazes')
    parser.add_argument('--report', action='store_true', help='only write the table and plot')
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / 'results.csv'
    rows = read_rows(path)
    done = {(row['policy'], row['mode']) for row in rows}

    for mode in [] if args.report else args.modes:
        for policy in args.policies:
            if (policy_label(policy), mode) in done:
                continue
            if mode.startswith('backend:') and not any(f'_{maze}' in policy_label(policy)
                                                       for maze in args.backend_mazes):
                continue
            row = evaluate_mode(policy, mode, args.episodes, args.backend_shots)
            print(row, flush=True)
            rows.append({key: row.get(key, '') for key in FIELDS})
            with open(path, 'w', newline='') as handle:
                writer = csv.DictWriter(handle, FIELDS)
                writer.writeheader()
                writer.writerows(rows)
    (args.out / 'results.md').write_text(pivot_markdown(rows) + '\n' + markdown(rows))
    plot_hardware_results(rows, args.out / 'sr_vs_shots_and_noise.png')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
