# SPDX-License-Identifier: Apache-2.0
"""
``qrl-nav table``: Table 1 from runs' eval.json, optionally beside the paper's.

Seeds are pooled per (model, maze) as the paper's Table 1 pools seeds 1, 2, 3: successes
and episodes add up; reward mean and std are over all test episodes of all seeds; steps
over the successful ones only (none: nan). With ``--paper`` every cell also shows the
paper's values (``paper_table1.csv``) and whether we are above, level with or below the
paper, decided on the success rate alone: ours successes / episodes against the paper's
successes / 30 (so 10/10 is level with 30/30, and 3/10 with 9/30); reward and steps are
shown, not compared, as their spread over episodes makes small differences noise.

With ``--steadiness`` it prints, per cell, how the late checkpoints' actors scored
(``checkpoint_evals.csv``, written by ``qrl-nav evaluate --run DIR --checkpoints``): Table 1
tests the final actor only, and this says whether a final score is the cell's typical
late score or one draw of an actor that swings between checkpoints.
"""

import argparse
import csv
import json
import math
from pathlib import Path
import sys

from qrl_nav.errors import ConfigError
from qrl_nav.results.runs import find_runs

PAPER_TABLE = Path(__file__).with_name('paper_table1.csv')
PAPER_EPISODES = 30
"""Test episodes per cell in the paper: seeds 1, 2, 3 x 10 runs."""

STAT_KEYS = ('successes', 'reward_mean', 'reward_std', 'steps_mean', 'steps_std')
LATE_STEP = 60_000
"""Checkpoints from here on are "late": the second half of a 120,000-step run."""


def cells(run_dirs: list[str | Path]) -> dict[tuple[str, str], list[tuple[object, Path]]]:
    """Group runs by (model, maze): per cell, sorted, its (TrainConfig, run dir) by seed."""
    from qrl_nav.learner.config import TrainConfig

    groups: dict[tuple[str, str], list[tuple[TrainConfig, Path]]] = {}
    for run_dir in run_dirs:
        config = TrainConfig.from_yaml(Path(run_dir) / 'config.yaml')
        groups.setdefault((config.model, config.maze), []).append((config, Path(run_dir)))
    return {cell: sorted(runs, key=lambda run: run[0].seed)
            for cell, runs in sorted(groups.items())}


def final_evaluation(run_dir: Path) -> dict:
    """Return a finished run's eval.json."""
    eval_path = run_dir / 'eval.json'
    if not eval_path.is_file():
        raise ConfigError(f'{run_dir}: no eval.json (run `qrl-nav train` to the end)')
    return json.loads(eval_path.read_text())


def table_rows(run_dirs: list[str]) -> list[dict]:
    """Pool the evaluations of runs by (model, maze), as Table 1 pools seeds 1, 2, 3."""
    rows = []
    for (model, maze), runs in cells(run_dirs).items():
        evals = [{'seed': config.seed, **final_evaluation(run)} for config, run in runs]
        # Pool episodes: mean and std over all test episodes of all seeds.
        episodes = sum(e['episodes'] for e in evals)
        successes = sum(e['successes'] for e in evals)
        reward_mean = sum(e['reward_mean'] * e['episodes'] for e in evals) / episodes
        reward_var = sum((e['reward_std'] ** 2 + (e['reward_mean'] - reward_mean) ** 2)
                         * e['episodes'] for e in evals) / episodes
        steps = [e for e in evals if e['successes']]
        steps_mean = steps_std = None
        if steps:
            steps_mean = sum(e['steps_mean'] * e['successes'] for e in steps) / successes
            steps_var = sum((e['steps_std'] ** 2 + (e['steps_mean'] - steps_mean) ** 2)
                            * e['successes'] for e in steps) / successes
            steps_std = steps_var ** 0.5
        rows.append({'model': model, 'maze': maze, 'seeds': [e['seed'] for e in evals],
                     'successes': successes, 'episodes': episodes,
                     'reward_mean': reward_mean, 'reward_std': reward_var ** 0.5,
                     'steps_mean': steps_mean, 'steps_std': steps_std})
    return rows


def checkpoint_scores(run_dir: str | Path) -> list[tuple[int, int, int]]:
    """Return (global step, successes, episodes) of each checkpoint's actor of a run."""
    path = Path(run_dir) / 'checkpoint_evals.csv'
    if not path.is_file():
        raise ConfigError(f'{run_dir}: no checkpoint_evals.csv (qrl-nav evaluate --run '
                          f'{run_dir} --checkpoints writes it)')
    with open(path, newline='') as handle:
        return [(int(row['global_step']), int(row['successes']), int(row['episodes']))
                for row in csv.DictReader(handle)]


def split_scored(run_dirs: list[Path]) -> tuple[list[Path], list[Path]]:
    """Return (runs with ``checkpoint_evals.csv``, runs without), each in the given order."""
    scored = [run for run in run_dirs if (Path(run) / 'checkpoint_evals.csv').is_file()]
    return scored, [run for run in run_dirs if run not in scored]


def steadiness_rows(run_dirs: list[str | Path], late_step: int = LATE_STEP) -> list[dict]:
    """
    Per (model, maze): the late checkpoint actors that passed every or almost no test.

    :param run_dirs: finished runs with ``checkpoint_evals.csv`` and ``eval.json``
    :param late_step: checkpoints at or after this global step count
    :return: one dict per cell: ``model``, ``maze``, ``seeds``, ``late`` (checkpoints
        pooled over seeds), ``late_all`` (scoring every test episode), ``late_few``
        (at most a fifth), ``best_late`` (most successes; None without late checkpoints),
        ``finals`` (each seed's final successes, by seed) and ``episodes``
    """
    rows = []
    for (model, maze), runs in cells(run_dirs).items():
        late = [(successes, episodes) for _, run in runs
                for step, successes, episodes in checkpoint_scores(run) if step >= late_step]
        finals = [final_evaluation(run) for _, run in runs]
        rows.append({'model': model, 'maze': maze, 'seeds': [c.seed for c, _ in runs],
                     'late': len(late), 'late_all': sum(s == n for s, n in late),
                     'late_few': sum(5 * s <= n for s, n in late),
                     'best_late': max((s for s, _ in late), default=None),
                     'finals': [final['successes'] for final in finals],
                     'episodes': finals[0]['episodes']})
    return rows


def steadiness_markdown(rows: list[dict], late_step: int = LATE_STEP) -> str:
    """Return the steadiness rows as a Markdown table."""
    lines = [f'| model | maze | actors from {late_step // 1000}k at every test | at most a '
             'fifth | best late | final actors (per seed) |', '|---|---|---:|---:|---|---|']
    for row in rows:
        n = row['episodes']
        best = '' if row['best_late'] is None else f'{row["best_late"]}/{n}'
        finals = ', '.join(f'{final}/{n}' for final in row['finals'])
        lines.append(f'| {row["model"]} | {row["maze"]} | {row["late_all"]}/{row["late"]} | '
                     f'{row["late_few"]}/{row["late"]} | {best} | {finals} |')
    return '\n'.join(lines)


def mixed_settings(run_dirs: list[str | Path]) -> dict[tuple[str, str], list[str]]:
    """Return, per (model, maze), the config keys besides the seed on which its runs differ."""
    mixed = {}
    for cell, runs in cells(run_dirs).items():
        group = [config.to_dict() for config, _ in runs]
        keys = sorted(key for key in group[0] if key != 'seed'
                      and any(config[key] != group[0][key] for config in group))
        if keys:
            mixed[cell] = keys
    return mixed


def paper_table(path: Path = PAPER_TABLE) -> dict[tuple[str, str], dict]:
    """
    Read the paper's Table 1 (transcribed as data).

    :return: per (model, maze): weights, successes (of 30), reward and steps mean and std
        (None where the paper prints nan)
    """
    with open(path, newline='') as handle:
        rows = list(csv.DictReader(handle))
    table = {}
    for row in rows:
        values = {key: _number(row[key]) for key in STAT_KEYS}
        values['successes'] = int(row['successes'])
        table[(row['model'], row['maze'])] = {'weights': int(row['weights']), **values}
    return table


def _number(text: str) -> float | None:
    value = float(text)
    return None if math.isnan(value) else value


def versus_paper(row: dict, paper: dict) -> str:
    """Return 'above', 'level' or 'below': our success rate against the paper's (of 30)."""
    ours, theirs = row['successes'] * PAPER_EPISODES, paper['successes'] * row['episodes']
    return 'above' if ours > theirs else 'level' if ours == theirs else 'below'


def beside_paper(rows: list[dict], paper: dict[tuple[str, str], dict]) -> list[dict]:
    """Add the paper's values (``paper``; None for a cell the paper has not) and the verdict."""
    joined = []
    for row in rows:
        cell = paper.get((row['model'], row['maze']))
        theirs = None if cell is None else {key: cell[key] for key in STAT_KEYS}
        verdict = None if cell is None else versus_paper(row, cell)
        joined.append({**row, 'paper': theirs, 'vs_paper': verdict})
    return joined


def _mean_std(mean: float | None, std: float | None) -> str:
    if mean is None:
        return 'nan'
    return f'{mean:.2f} +- {"nan" if std is None else f"{std:.2f}"}'


def markdown(rows: list[dict]) -> str:
    """Table 1 as Markdown; rows from :func:`beside_paper` get the paper's columns too."""
    with_paper = bool(rows) and 'paper' in rows[0]
    header = ['model', 'maze', 'seeds', 'SR', 'reward', 'steps (successful)']
    if with_paper:
        header = ['model', 'maze', 'seeds', 'SR', 'paper SR', 'reward', 'paper reward',
                  'steps (successful)', 'paper steps', 'vs paper (SR)']
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for row in rows:
        seeds = ','.join(map(str, row['seeds']))
        success = f'{row["successes"]}/{row["episodes"]}'
        reward = _mean_std(row['reward_mean'], row['reward_std'])
        steps = _mean_std(row['steps_mean'], row['steps_std'])
        cells = [row['model'], row['maze'], seeds, success, reward, steps]
        if with_paper:
            paper = row['paper']
            theirs = ['-', '-', '-'] if paper is None else [
                f'{paper["successes"]}/{PAPER_EPISODES}',
                _mean_std(paper['reward_mean'], paper['reward_std']),
                _mean_std(paper['steps_mean'], paper['steps_std'])]
            cells = [row['model'], row['maze'], seeds, success, theirs[0], reward, theirs[1],
                     steps, theirs[2], row['vs_paper'] or '-']
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _csv_row(row: dict) -> dict:
    flat = {key: value for key, value in row.items() if key != 'paper'}
    flat['seeds'] = ' '.join(map(str, row['seeds']))
    if 'paper' in row:
        flat.update({f'paper_{key}': (row['paper'] or {}).get(key) for key in STAT_KEYS})
    return flat


def run_table(args: argparse.Namespace) -> int:
    run_dirs, skipped = find_runs(args.runs, require='eval.json')
    if skipped:
        print(f'skipped {len(skipped)} run(s) without eval.json (unfinished): '
              f'{", ".join(p.name for p in skipped)}', file=sys.stderr)
    if not run_dirs:
        raise ConfigError(f'{" ".join(args.runs)}: no finished run (eval.json) to tabulate')
    for (model, maze), keys in sorted(mixed_settings(run_dirs).items()):
        print(f'warning: {model} {maze} pools runs that differ in {keys}', file=sys.stderr)
    if args.steadiness:
        scored, unscored = split_scored(run_dirs)
        if unscored:
            print(f'skipped {len(unscored)} run(s) without checkpoint_evals.csv (qrl-nav '
                  f'evaluate --run DIR --checkpoints writes it): '
                  f'{", ".join(run.name for run in unscored)}', file=sys.stderr)
        if not scored:
            raise ConfigError(f'{" ".join(args.runs)}: no finished run with '
                              'checkpoint_evals.csv (qrl-nav evaluate --run DIR '
                              '--checkpoints writes it)')
        rows = steadiness_rows(scored)
        print(json.dumps(rows) if args.json else steadiness_markdown(rows))
        return 0
    rows = table_rows(run_dirs)
    if args.paper:
        paper = paper_table()
        rows = beside_paper(rows, paper)
        missing = len(set(paper) - {(row['model'], row['maze']) for row in rows})
        if missing:
            print(f"{missing} of the paper's {len(paper)} cells have no runs here",
                  file=sys.stderr)
    print(json.dumps(rows) if args.json else markdown(rows))
    if args.csv:
        flat = [_csv_row(row) for row in rows]
        with open(args.csv, 'w', newline='') as handle:
            writer = csv.DictWriter(handle, fieldnames=list(flat[0]))
            writer.writeheader()
            writer.writerows(flat)
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    table = subparsers.add_parser(
        'table', help="Table 1 of the paper from runs' eval.json",
        description='Pool the test episodes of seeds per (model, maze) as Table 1 does. '
                    'DIR is a run, a sweep directory or any directory holding runs.')
    table.add_argument('runs', nargs='+', metavar='DIR')
    table.add_argument('--paper', action='store_true',
                       help="beside the paper's Table 1, with above / level / below on the "
                            'success rate')
    table.add_argument('--json', action='store_true',
                       help='a JSON list, one object per (model, maze)')
    table.add_argument('--csv', metavar='FILE.csv', help='also write the table as CSV')
    table.add_argument('--steadiness', action='store_true',
                       help=f'instead: per cell, how the checkpoint actors from '
                            f'{LATE_STEP:,} steps on scored (checkpoint_evals.csv), beside '
                            "each seed's final actor")
    table.set_defaults(func=run_table)
