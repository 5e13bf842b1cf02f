# Copyright 2026 The qrl_nav authors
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
from qrl_nav.results.runs import find_runs, warn_short_sweeps

PAPER_TABLE = Path(__file__).with_name('paper_table1.csv')
PAPER_EPISODES = 30
"""Test episodes per cell in the paper: seeds 1, 2, 3 x 10 runs."""
PAPER_SEEDS = 3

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


def tail_evaluation(run_dir: Path) -> dict | None:
    """Return a run's eval_tail.json (its tail-averaged actor's test), None without one."""
    path = run_dir / 'eval_tail.json'
    return json.loads(path.read_text()) if path.is_file() else None


def pooled(evals: list[dict]) -> dict:
    """Pool runs' test episodes: counts add up, reward and steps over all episodes."""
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
    return {'successes': successes, 'episodes': episodes, 'reward_mean': reward_mean,
            'reward_std': reward_var ** 0.5, 'steps_mean': steps_mean, 'steps_std': steps_std}


def table_rows(run_dirs: list[str]) -> list[dict]:
    """Pool the evaluations of runs by (model, maze), as Table 1 pools seeds 1, 2, 3."""
    rows = []
    for (model, maze), runs in cells(run_dirs).items():
        evals = [{'seed': config.seed, **final_evaluation(run)} for config, run in runs]
        tails = [{'seed': config.seed, **tail} for config, run in runs
                 if (tail := tail_evaluation(run)) is not None]
        rows.append({'model': model, 'maze': maze, 'seeds': [e['seed'] for e in evals],
                     **pooled(evals), 'runs': evals, 'tail_runs': tails})
    return rows


def with_intervals(rows: list[dict]) -> list[dict]:
    """
    Add each cell's intervals, the seed being the unit (:mod:`.stats`).

    The success rate's interval uses the design effect of the intra-run correlation pooled
    over all rows (``icc``, and its ``design_effect``); the reward's is the t interval over
    the seeds' means.
    A cell with tail-averaged runs gets the same for them under ``tail``. The per-run
    ``runs`` and ``tail_runs`` are dropped.
    """
    from qrl_nav.results import stats

    def icc(key: str) -> float:
        return stats.pooled_icc([stats.success_runs([r['successes'] for r in row[key]],
                                                    [r['episodes'] for r in row[key]])
                                 for row in rows])

    episodes = episodes_per_run(rows)
    rho = {key: icc(key) for key in ('runs', 'tail_runs')}
    deffs = {key: stats.design_effect(rho[key], episodes) for key in rho}
    reward_rho = stats.pooled_icc([[(r['reward_mean'], r['reward_std'] ** 2, r['episodes'])
                                    for r in row['runs']] for row in rows])
    reward_deff = stats.design_effect(reward_rho, episodes)
    out = []
    for row in rows:
        runs, tails = row['runs'], row['tail_runs']
        cell = {key: value for key, value in row.items() if key not in ('runs', 'tail_runs')}
        cell.update(intervals(runs, deffs['runs']), icc=rho['runs'],
                    design_effect=deffs['runs'], reward_design_effect=reward_deff)
        cell['tail'] = None
        if tails:
            cell['tail'] = {'seeds': [r['seed'] for r in tails], **pooled(tails),
                            **intervals(tails, deffs['tail_runs']),
                            'icc': rho['tail_runs'], 'design_effect': deffs['tail_runs']}
        out.append(cell)
    return out


def episodes_per_run(rows: list[dict]) -> float:
    """Return the mean number of test episodes of a run (10 in Table 1)."""
    counts = [run['episodes'] for row in rows for run in row['runs']]
    return sum(counts) / len(counts) if counts else 1.0


def intervals(runs: list[dict], deff: float) -> dict:
    """Return the success rate and mean reward of a cell's runs, with their intervals."""
    from qrl_nav.results import stats

    successes = sum(r['successes'] for r in runs)
    episodes = sum(r['episodes'] for r in runs)
    low, high = stats.success_interval(successes, episodes, deff)
    reward, reward_low, reward_high = stats.mean_interval([r['reward_mean'] for r in runs])
    return {'seed_successes': [r['successes'] for r in runs],
            'success_rate': successes / episodes, 'success_ci': [low, high],
            'seed_rewards': [r['reward_mean'] for r in runs],
            'seed_reward_mean': reward, 'reward_ci': [reward_low, reward_high]}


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


def paper_verdicts(row: dict, paper: dict) -> dict:
    """
    Compare a cell (with :func:`with_intervals`' keys) with the paper's, seeds as the unit.

    Success rate: Newcombe's interval of the difference and a score test, both sides with
    the row's design effect (the paper's cell is three seeds of 10 episodes as well).
    Reward: Welch's interval of our seeds' mean against the paper's mean, whose standard
    error is its episode spread over the effective episodes (``reward_design_effect``), on
    its three seeds' 2 degrees of freedom. A verdict is 'above' or 'below' only where the
    interval excludes 0, else 'consistent'.
    """
    from qrl_nav.results import stats

    deff = row['design_effect']
    ours, theirs = (row['successes'], row['episodes']), (paper['successes'], PAPER_EPISODES)
    diff, low, high = stats.difference_interval(ours, theirs, deff)
    result = {'sr_difference': [diff, low, high], 'sr_p': stats.score_test(ours, theirs, deff),
              'verdict': _verdict(low, high)}
    if paper['reward_mean'] is not None and paper['reward_std'] is not None:
        se = paper['reward_std'] * math.sqrt(row['reward_design_effect'] / PAPER_EPISODES)
        r_diff, r_low, r_high, r_p = stats.welch_difference(
            row['seed_rewards'], paper['reward_mean'], se, PAPER_SEEDS - 1)
        result.update(reward_difference=[r_diff, r_low, r_high], reward_p=r_p,
                      reward_verdict=_verdict(r_low, r_high))
    return result


def _verdict(low: float, high: float) -> str | None:
    if math.isnan(low) or math.isnan(high):
        return None
    return 'above' if low > 0 else 'below' if high < 0 else 'consistent'


def beside_paper(rows: list[dict], paper: dict[tuple[str, str], dict]) -> list[dict]:
    """Add the paper's values (``paper``; None for a cell the paper has not) and verdicts."""
    joined = []
    for row in rows:
        cell = paper.get((row['model'], row['maze']))
        theirs = None if cell is None else {key: cell[key] for key in STAT_KEYS}
        point = None if cell is None else versus_paper(row, cell)
        verdicts = {} if cell is None else paper_verdicts(row, cell)
        joined.append({**row, 'paper': theirs, 'vs_paper': point, **verdicts})
    return joined


def _mean_std(mean: float | None, std: float | None) -> str:
    if mean is None:
        return 'nan'
    return f'{mean:.2f} +- {"nan" if std is None else f"{std:.2f}"}'


def _interval(low: float, high: float, digits: int = 2) -> str:
    if math.isnan(low) or math.isnan(high):
        return '[-]'
    return f'[{low:.{digits}f}, {high:.{digits}f}]'


def _seeds(seeds: list[int]) -> str:
    """Write seeds compactly: 1-3 or 1-20, else the list."""
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f'{seeds[0]}-{seeds[-1]}'
    return ','.join(map(str, seeds))


def markdown(rows: list[dict]) -> str:
    """
    Table 1 as Markdown, each success rate and reward with its 95 % interval over seeds.

    Rows from :func:`beside_paper` get the paper's columns and the verdicts; a table with
    tail-averaged runs gets their success rate as a last column.
    """
    with_paper = bool(rows) and 'paper' in rows[0]
    with_tail = any(row.get('tail') for row in rows)
    header = ['model', 'maze', 'seeds', 'SR [95 % CI]', 'reward [95 % CI]',
              'steps (successful)']
    if with_paper:
        header = ['model', 'maze', 'seeds', 'SR [95 % CI]', 'paper SR', 'SR vs paper',
                  'reward [95 % CI]', 'paper reward', 'reward vs paper', 'steps (successful)',
                  'paper steps']
    if with_tail:
        header.append('SR, tail-averaged actor [95 % CI] (seeds)')
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for row in rows:
        success = f'{row["successes"]}/{row["episodes"]} {_interval(*row["success_ci"])}'
        reward = f'{row["seed_reward_mean"]:.2f} {_interval(*row["reward_ci"])}'
        steps = _mean_std(row['steps_mean'], row['steps_std'])
        cells = [row['model'], row['maze'], _seeds(row['seeds']), success, reward, steps]
        if with_paper:
            paper = row['paper']
            theirs = ['-', '-', '-'] if paper is None else [
                f'{paper["successes"]}/{PAPER_EPISODES}',
                _mean_std(paper['reward_mean'], paper['reward_std']),
                _mean_std(paper['steps_mean'], paper['steps_std'])]
            cells = [row['model'], row['maze'], _seeds(row['seeds']), success, theirs[0],
                     row.get('verdict') or '-', reward, theirs[1],
                     row.get('reward_verdict') or '-', steps, theirs[2]]
        if with_tail:
            tail = row.get('tail')
            cells.append('-' if not tail else
                         f'{tail["successes"]}/{tail["episodes"]} '
                         f'{_interval(*tail["success_ci"])} ({_seeds(tail["seeds"])})')
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _csv_row(row: dict) -> dict:
    flat = {}
    for key, value in row.items():
        if key == 'paper':
            flat.update({f'paper_{k}': (value or {}).get(k) for k in STAT_KEYS})
        elif key == 'tail':
            flat.update({f'tail_{k}': (value or {}).get(k)
                         for k in ('seeds', 'successes', 'episodes', 'success_ci')})
        else:
            flat[key] = value
    return {key: ' '.join(map(str, value)) if isinstance(value, list) else value
            for key, value in flat.items()}


def run_table(args: argparse.Namespace) -> int:
    run_dirs, skipped = find_runs(args.runs, require='eval.json')
    if skipped:
        print(f'skipped {len(skipped)} run(s) without eval.json (unfinished): '
              f'{", ".join(p.name for p in skipped)}', file=sys.stderr)
    if not run_dirs:
        raise ConfigError(f'{" ".join(args.runs)}: no finished run (eval.json) to tabulate')
    warn_short_sweeps(run_dirs)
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
    rows = with_intervals(table_rows(run_dirs))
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
                       help="beside the paper's Table 1, with a verdict (above / below / "
                            'consistent) where the 95 %% interval over seeds says so')
    table.add_argument('--json', action='store_true',
                       help='a JSON list, one object per (model, maze)')
    table.add_argument('--csv', metavar='FILE.csv', help='also write the table as CSV')
    table.add_argument('--steadiness', action='store_true',
                       help=f'instead: per cell, how the checkpoint actors from '
                            f'{LATE_STEP:,} steps on scored (checkpoint_evals.csv), beside '
                            "each seed's final actor")
    table.set_defaults(func=run_table)
