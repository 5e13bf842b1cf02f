# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
``qrl-nav plot``: training curves of runs, or the paper's Figures 3 and 4 from a sweep.

A curve is a run's episode return, a trailing mean over ``window`` episodes, against the
environment step at which each episode ended; t1 (green) and t2 (red) are the paper's
thresholds (:data:`qrl_nav.mdp.reward.THRESHOLDS`). With ``--paper`` the seeds of each
(model, maze) become one line, their mean on a common step grid, with a band of +- one
standard deviation over seeds, grouped as the paper groups them:

- Figure 3 (:data:`FIGURE3_GROUPS`): one row per circuit size, the quantum, hybrid and
  classical models of similar weight count (the groups of the paper's section 5.2:
  {q_4_3, h_4_3, c_7_7}, {q_4_5, h_4_5, c_10_10}, {q_8_3, h_8_3, c_12_12},
  {q_8_5, h_8_5, c_16_16}), one column per maze.
- Figure 4 (:data:`FIGURE4_MODELS`): the best quantum (q_8_5) and hybrid (h_4_5)
  models of the paper's section 5.1 against c_256_256, one panel per maze.

Beside them, from the same runs: every model's success rate with its 95 % interval over
seeds next to the paper's point (``success_rates.png``), and rliable's probability of
improvement for the pairs of the paper's success-rate claims (``improvement.png``).
"""

import argparse
from pathlib import Path
import sys

import numpy as np

from qrl_nav.errors import ConfigError
from qrl_nav.learner.config import TrainConfig
from qrl_nav.results.runs import find_runs, read_episodes

FIGURE3_GROUPS = (('q_4_3', 'h_4_3', 'c_7_7'), ('q_4_5', 'h_4_5', 'c_10_10'),
                  ('q_8_3', 'h_8_3', 'c_12_12'), ('q_8_5', 'h_8_5', 'c_16_16'))
FIGURE4_MODELS = ('q_8_5', 'h_4_5', 'c_256_256')
MAZES = ('3x3', '4x4', '5x5')
FAMILY_COLOURS = {'q': 'tab:blue', 'h': 'tab:orange', 'c': 'tab:green'}
GRID_POINTS = 241
"""Points of the common step grid the seeds are averaged on (every 500 steps of 120k)."""


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def smoothed_curve(run_dir: str | Path, window: int) -> tuple[np.ndarray, np.ndarray]:
    """
    Return a run's curve: steps of episode ends and the trailing mean of `window` returns.

    :param run_dir: a run directory with episodes.csv
    :param window: episodes per mean (fewer if the run has fewer)
    :return: (steps, smoothed returns), both of length episodes - window + 1
    """
    episodes = read_episodes(run_dir)
    window = max(1, min(window, len(episodes['return'])))
    smoothed = np.convolve(episodes['return'], np.ones(window) / window, mode='valid')
    return episodes['global_step'][window - 1:], smoothed


def seed_band(run_dirs: list[Path], window: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Average the smoothed curves of several seeds on a common step grid.

    Each seed is interpolated linearly between its own first and last points; the grid
    keeps the steps every seed covers, so the mean never jumps where a seed's curve ends
    (a shorter, unfinished seed ends the line).

    :return: (grid steps, mean, standard deviation over seeds; 0 for one seed)
    """
    curves = [smoothed_curve(run_dir, window) for run_dir in run_dirs]
    curves = [(steps, values) for steps, values in curves if len(steps)]
    if not curves:
        raise ConfigError(f'{", ".join(map(str, run_dirs))}: no episodes to plot')
    grid = np.linspace(0.0, max(steps[-1] for steps, _ in curves), GRID_POINTS)
    # (seeds, grid): each seed's curve on the grid, nan where it has no data
    values = np.full((len(curves), GRID_POINTS), np.nan)
    for row, (steps, smoothed) in zip(values, curves):
        inside = (grid >= steps[0]) & (grid <= steps[-1])
        row[inside] = np.interp(grid[inside], steps, smoothed)
    keep = ~np.isnan(values).any(axis=0)
    return grid[keep], values[:, keep].mean(axis=0), values[:, keep].std(axis=0)


def _threshold_lines(ax, maze: str, label: bool = True) -> None:
    from qrl_nav.mdp.reward import THRESHOLDS

    if maze in THRESHOLDS:
        t1, t2 = THRESHOLDS[maze]
        ax.axhline(t1, color='green', linestyle='--', linewidth=1,
                   label=f't1 {maze} ({t1})' if label else None)
        ax.axhline(t2, color='red', linestyle='--', linewidth=1,
                   label=f't2 {maze} ({t2})' if label else None)


def plot_runs(run_dirs: list[Path], out: str | Path, window: int) -> None:
    """Draw each run's curve in one figure, with t1 and t2 of its maze."""
    from qrl_nav.learner.config import TrainConfig

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    mazes = set()
    for run_dir in run_dirs:
        config = TrainConfig.from_yaml(Path(run_dir) / 'config.yaml')
        mazes.add(config.maze)
        steps, smoothed = smoothed_curve(run_dir, window)
        ax.plot(steps, smoothed, label=f'{config.model} seed {config.seed}')
    for maze in sorted(mazes):
        _threshold_lines(ax, maze)
    ax.set_xlabel('environment step')
    ax.set_ylabel(f'episode return (mean of {window})')
    ax.set_title('training curves, maze ' + ', '.join(sorted(mazes)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='lower right')
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def runs_by_cell(run_dirs: list[Path]) -> dict[tuple[str, str], list[Path]]:
    """Group run directories by (model, maze) from their config.yaml."""
    from qrl_nav.learner.config import TrainConfig

    cells: dict[tuple[str, str], list[Path]] = {}
    for run_dir in run_dirs:
        config = TrainConfig.from_yaml(Path(run_dir) / 'config.yaml')
        cells.setdefault((config.model, config.maze), []).append(run_dir)
    return cells


def _panel(ax, cells: dict, models: tuple[str, ...], maze: str, window: int) -> None:
    """One maze's panel: each model's mean over seeds with its band, t1 and t2."""
    from matplotlib.ticker import FuncFormatter

    for model in models:
        runs = cells.get((model, maze))
        if not runs:
            continue
        grid, mean, std = seed_band(runs, window)
        colour = FAMILY_COLOURS.get(model[0])
        seeds = f'{len(runs)} seed' + ('s' if len(runs) > 1 else '')
        ax.plot(grid, mean, color=colour, linewidth=1.2, label=f'{model} ({seeds})')
        ax.fill_between(grid, mean - std, mean + std, color=colour, alpha=0.2, linewidth=0)
    _threshold_lines(ax, maze, label=False)
    ax.set_title(f'{" / ".join(models)}, {maze}', fontsize=9)
    ax.grid(alpha=0.3)
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f'{x / 1000:g}k' if x else '0'))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc='lower right')
    else:
        ax.text(0.5, 0.5, 'no runs', transform=ax.transAxes, ha='center', color='grey')


def _figure(cells: dict, rows: tuple[tuple[str, ...], ...], window: int, title: str,
            out: Path) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(len(rows), len(MAZES), figsize=(4.2 * len(MAZES), 3.0 * len(rows)),
                             squeeze=False, sharex='col')
    for models, row in zip(rows, axes):
        for maze, ax in zip(MAZES, row):
            _panel(ax, cells, models, maze, window)
    drawn = [ax.get_xlim()[1] for ax in axes.flat if ax.get_legend_handles_labels()[0]]
    for ax in axes.flat:  # an empty panel spans the runs' steps, or the paper's 120k
        if not ax.get_legend_handles_labels()[0]:
            ax.set_xlim(0, max(drawn, default=TrainConfig.steps))
    for ax in axes[-1]:
        ax.set_xlabel('environment step')
    for ax in axes[:, 0]:
        ax.set_ylabel(f'return (mean of {window})')
    fig.suptitle(f'{title}: mean over seeds +- std; t1 green, t2 red', fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def paper_figures(run_dirs: list[Path], out_dir: str | Path, window: int) -> list[Path]:
    """
    Draw the paper's Figures 3 and 4 from the runs found (missing cells stay empty).

    :param run_dirs: runs of any models and mazes (others than the figures' are ignored)
    :param out_dir: where ``figure3.png`` and ``figure4.png`` go
    :param window: smoothing window (episodes)
    :return: the files written
    :raises ConfigError: if no run belongs to either figure
    """
    cells = runs_by_cell(run_dirs)
    figure_models = {model for group in FIGURE3_GROUPS for model in group} | \
        set(FIGURE4_MODELS)
    if not any(model in figure_models and maze in MAZES for model, maze in cells):
        raise ConfigError(f"no run of the figures' models {sorted(figure_models)} on "
                          f'{list(MAZES)} among {len(run_dirs)} run(s)')
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [out_dir / 'figure3.png', out_dir / 'figure4.png']
    _figure(cells, FIGURE3_GROUPS, window, 'Figure 3: models of similar size', written[0])
    _figure(cells, (FIGURE4_MODELS,), window, 'Figure 4: best circuits against c_256_256',
            written[1])
    return written


def success_figure(rows: list[dict], out: str | Path) -> None:
    """
    Each model's success rate with its 95 % interval over seeds, per maze, beside the paper's.

    :param rows: :func:`qrl_nav.results.table.beside_paper` rows (with intervals)
    """
    plt = _pyplot()
    models = [model for group in FIGURE3_GROUPS for model in group] + ['c_256_256']
    fig, axes = plt.subplots(1, len(MAZES), figsize=(15, 4.5), sharey=True)
    for ax, maze in zip(axes, MAZES):
        cells = {row['model']: row for row in rows if row['maze'] == maze}
        for index, model in enumerate(models):
            row = cells.get(model)
            if row is None:
                continue
            rate, (low, high) = row['success_rate'], row['success_ci']
            colour = FAMILY_COLOURS[model[0]]
            ax.errorbar(index, rate, yerr=[[rate - low], [high - rate]], fmt='o',
                        color=colour, capsize=3, label='ours (95 % CI)' if index == 0 else None)
            if row.get('paper'):
                ax.plot(index + 0.25, row['paper']['successes'] / 30, 'x', color='black',
                        label='paper' if index == 0 else None)
        ax.set_xticks(range(len(models)), models, rotation=70, fontsize=8)
        ax.set_title(maze)
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel('success rate')
    axes[0].legend(loc='lower left', fontsize=8)
    fig.suptitle('Table 1: success rate with its interval over seeds, beside the paper')
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def improvement_figure(claims: list[dict], out: str | Path) -> bool:
    """
    Rliable's probability-of-improvement plot of the claims' pairs (success-rate claims).

    :param claims: :func:`qrl_nav.results.claims.evaluate_claims`' result
    :return: whether a pair had the data for a figure
    """
    from rliable import plot_utils

    points, intervals = {}, {}
    for claim in claims:
        for pair in claim['pairs']:
            estimate = pair.get('probability_of_improvement')
            if claim['metric'] != 'success_rate' or not estimate:
                continue
            first, second = pair['models']
            key = f'{second},{first}'  # the estimate is P(second model > first model)
            points[key] = estimate[0]
            intervals[key] = np.array(estimate[1:])
    if not points:
        return False
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 0.45 * len(points) + 1))
    plot_utils.plot_probability_of_improvement(points, intervals, ax=ax)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return True


def interval_figures(run_dirs: list[Path], out_dir: str | Path) -> list[Path]:
    """Draw ``success_rates.png`` and ``improvement.png`` (the claims' pairs) from the runs."""
    from qrl_nav.results.claims import evaluate_claims, load_claims, seed_scores
    from qrl_nav.results.table import beside_paper, paper_table, table_rows, with_intervals

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [out_dir / 'success_rates.png']
    success_figure(beside_paper(with_intervals(table_rows(run_dirs)), paper_table()),
                   written[0])
    claims = evaluate_claims(seed_scores(run_dirs), load_claims())
    if improvement_figure(claims, out_dir / 'improvement.png'):
        written.append(out_dir / 'improvement.png')
    return written


def run_plot(args: argparse.Namespace) -> int:
    run_dirs, _ = find_runs(args.runs, require='episodes.csv')
    if not run_dirs:
        raise ConfigError(f'{" ".join(args.runs)}: no run with episodes.csv to plot')
    if args.paper:
        run_dirs, unfinished = find_runs(args.runs, require='eval.json')
        if unfinished:
            print(f'left out {len(unfinished)} unfinished run(s) (no eval.json): '
                  f'{", ".join(p.name for p in unfinished)}', file=sys.stderr)
        for path in [*paper_figures(run_dirs, args.out, args.window),
                     *interval_figures(run_dirs, args.out)]:
            print(f'wrote {path}')
        return 0
    plot_runs(run_dirs, args.out, args.window)
    print(f'wrote {args.out}')
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    plot = subparsers.add_parser(
        'plot', help='training curves of runs, with t1 and t2',
        description='Curves of the runs given (DIR: a run, a sweep or a directory holding '
                    "runs) in FILE.png, or with --paper the paper's Figures 3 and 4 in the "
                    'directory --out.')
    plot.add_argument('runs', nargs='+', metavar='DIR')
    plot.add_argument('--out', required=True, metavar='FILE.png|DIR',
                      help='the figure, or with --paper the directory of figure3.png, '
                           'figure4.png, success_rates.png and improvement.png')
    plot.add_argument('--window', type=int, default=20, help='smoothing window (episodes)')
    plot.add_argument('--paper', action='store_true',
                      help="the paper's Figures 3 and 4 (seeds averaged with a band, models "
                           "of similar size together), Table 1's success rates with their "
                           "intervals and rliable's probability of improvement of the claims")
    plot.set_defaults(func=run_plot)
