# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
``qrl-nav claims``: a verdict for each of the paper's claims, the seed being the unit.

The claims are data (``paper_claims.yaml``: models, direction, metric, margin). For each
pair of models a claim compares, every seed with a finished run on all three mazes gives
one score (the mean over mazes of its success rate, or of its reward over the maze's t1),
and the two models' seed scores are compared by permutation tests (:mod:`.stats`):

- ``better`` (the pair's second model is better): supported when the one-sided p is
  below alpha after Holm's correction over the claim's pairs; contradicted when the
  opposite one-sided p is.
- ``comparable`` within ``margin``: supported when both one-sided tests against the margin
  reject (TOST); contradicted when a one-sided test puts the difference beyond it.

Anything else is "not resolved", with the seeds a 0.2 difference needs at 80 % power.
Beside each pair: rliable's probability of improvement (the chance that a run of the
second model beats one of the first on a maze) with its stratified bootstrap interval, and
per model rliable's mean and interquartile mean of the success rate over mazes and seeds.
"""

import argparse
import json
from pathlib import Path
import warnings

import numpy as np
import yaml

from qrl_nav.errors import ConfigError
from qrl_nav.mdp.reward import THRESHOLDS
from qrl_nav.results import stats
from qrl_nav.results.runs import find_runs, warn_short_sweeps
from qrl_nav.results.table import cells, final_evaluation, tail_evaluation

CLAIMS_FILE = Path(__file__).with_name('paper_claims.yaml')
MAZES = tuple(THRESHOLDS)
METRICS = ('success_rate', 'reward')
KINDS = ('better', 'comparable')
POWER_DIFFERENCE = 0.2
BOOTSTRAP_REPS = 2000
"""rliable's stratified bootstrap resamples (its default, 50,000, takes minutes)."""


def load_claims(path: str | Path = CLAIMS_FILE) -> dict:
    """
    Read and check a claims file.

    :raises ConfigError: naming the file, the claim and what is wrong
    """
    from qrl_nav.results.table import paper_table

    models = sorted({model for model, _ in paper_table()})
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ConfigError(f'{path}: cannot read claims ({error})') from None
    if not isinstance(data, dict) or not isinstance(data.get('claims'), list):
        raise ConfigError(f'{path}: expected a mapping with a list under claims')
    for claim in data['claims']:
        where = f'{path}: claim {claim.get("id")!r}'
        if claim.get('kind') not in KINDS:
            raise ConfigError(f'{where}: kind {claim.get("kind")!r} is not one of {list(KINDS)}')
        if claim.get('metric') not in METRICS:
            raise ConfigError(f'{where}: metric {claim.get("metric")!r} is not one of '
                              f'{list(METRICS)}')
        for pair in claim.get('pairs') or [None]:
            if not isinstance(pair, list) or len(pair) != 2:
                raise ConfigError(f'{where}: pairs must be [model, model], got {pair!r}')
            for model in pair:
                if model not in models:
                    raise ConfigError(f"{where}: {model!r} is not a model of the paper's "
                                      f'Table 1: {models}')
    return {'alpha': float(data.get('alpha', stats.ALPHA)),
            'margin': float(data.get('margin', POWER_DIFFERENCE)), 'claims': data['claims']}


def run_value(evaluation: dict, metric: str, maze: str) -> float:
    """Return one run's score: its success rate, or its mean reward over the maze's t1."""
    if metric == 'success_rate':
        return evaluation['successes'] / evaluation['episodes']
    return evaluation['reward_mean'] / THRESHOLDS[maze][0]


def seed_scores(run_dirs: list[Path], actor: str = 'final') -> dict:
    """
    Per model and seed, the runs' scores on each maze.

    :param actor: 'final' (eval.json) or 'tail' (eval_tail.json; runs without it are left out)
    :return: {model: {seed: {maze: {metric: value}}}}, only seeds with every maze of
        :data:`MAZES`
    """
    read = final_evaluation if actor == 'final' else tail_evaluation
    scores: dict = {}
    for (model, maze), runs in cells(run_dirs).items():
        label = Path(maze).stem.removeprefix('maze_')
        if label not in MAZES:
            continue
        for config, run in runs:
            evaluation = read(run)
            if evaluation is not None:
                scores.setdefault(model, {}).setdefault(config.seed, {})[label] = {
                    metric: run_value(evaluation, metric, label) for metric in METRICS}
    return {model: {seed: by_maze for seed, by_maze in sorted(seeds.items())
                    if set(by_maze) == set(MAZES)}
            for model, seeds in sorted(scores.items())}


def score_matrix(scores: dict, model: str, metric: str) -> np.ndarray:
    """Return a model's (seeds, mazes) matrix of a metric, seeds in order."""
    seeds = scores.get(model, {})
    return np.array([[seeds[seed][maze][metric] for maze in MAZES] for seed in seeds])


def improvement_probability(x: np.ndarray, y: np.ndarray) -> float:
    """
    Return P(X > Y) + P(X = Y) / 2, averaged over tasks: rliable's probability of improvement.

    rliable computes it through scipy's Mann-Whitney U, about 2 ms a call; this counts the
    pairs directly (equal to rliable's, tested), so that its bootstrap takes seconds.

    :param x: (runs, tasks) scores of one algorithm
    :param y: (runs, tasks) scores of the other
    """
    # (runs_x, 1, tasks) against (1, runs_y, tasks) -> (runs_x, runs_y, tasks)
    greater = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    ties = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(greater + ties / 2))


def probability_of_improvement(worse: np.ndarray, better: np.ndarray,
                               seed: int = 0) -> list[float] | None:
    """
    Return P(better > worse) with rliable's stratified bootstrap interval.

    The interval's bootstrap needs as many runs on each side: both keep their first
    ``min(n_a, n_b)`` seeds for it.
    """
    from rliable import library

    n = min(len(worse), len(better))
    if n < 2:
        return None
    point = improvement_probability(better, worse)
    with warnings.catch_warnings():  # rliable 1.2 hands arch a RandomState, which it warns of
        warnings.simplefilter('ignore', FutureWarning)
        _, interval = library.get_interval_estimates(
            {'pair': [better[:n], worse[:n]]}, improvement_probability,
            reps=BOOTSTRAP_REPS, random_state=np.random.RandomState(seed))
    low, high = np.ravel(interval['pair'])
    return [point, float(low), float(high)]


def aggregates(scores: dict, seed: int = 0) -> dict:
    """Per model: rliable's mean and IQM of the success rate over mazes and seeds."""
    from rliable import library, metrics

    result = {}
    for model in scores:
        matrix = score_matrix(scores, model, 'success_rate')
        if len(matrix) < 2:
            continue
        with warnings.catch_warnings():  # as in probability_of_improvement
            warnings.simplefilter('ignore', FutureWarning)
            points, intervals = library.get_interval_estimates(
                {model: matrix},
                lambda m: np.array([metrics.aggregate_mean(m), metrics.aggregate_iqm(m)]),
                reps=BOOTSTRAP_REPS, random_state=np.random.RandomState(seed))
        (mean, iqm), bounds = points[model], intervals[model]
        result[model] = {'seeds': len(matrix), 'mean': [float(mean), *map(float, bounds[:, 0])],
                         'iqm': [float(iqm), *map(float, bounds[:, 1])]}
    return result


def compare(first: np.ndarray, second: np.ndarray, kind: str, margin: float) -> dict:
    """
    Compare two models' per-seed scores (each the mean over mazes).

    :return: the difference ``second - first`` (better) or ``first - second`` (comparable),
        its bootstrap interval, and the raw p of supporting and of contradicting the claim
    """
    if kind == 'better':
        a, b = second, first
        p_support = stats.permutation_p(a, b, 'greater')
        p_contradict = stats.permutation_p(a, b, 'less')
    else:
        a, b = first, second
        p_support = max(stats.permutation_p(a, b, 'greater', shift=-margin),
                        stats.permutation_p(a, b, 'less', shift=margin))
        p_contradict = min(1.0, 2 * min(stats.permutation_p(a, b, 'less', shift=-margin),
                                        stats.permutation_p(a, b, 'greater', shift=margin)))
    low, high = stats.bootstrap_difference(a, b)
    pooled_sd = float(np.sqrt((np.var(a, ddof=1) + np.var(b, ddof=1)) / 2))
    return {'effect': float(np.mean(a) - np.mean(b)), 'ci': [low, high],
            'p_support': p_support, 'p_contradict': p_contradict,
            'seeds_for_power': stats.seeds_for_power(pooled_sd, POWER_DIFFERENCE)}


def evaluate_claims(scores: dict, claims: dict, improvement: bool = True) -> list[dict]:
    """
    Give every claim, and every pair in it, its verdict (see the module docstring).

    :param improvement: also each pair's probability of improvement with its bootstrap
        interval (most of the time this takes; the verdicts do not use it)
    """
    alpha, margin, results = claims['alpha'], claims['margin'], []
    for claim in claims['claims']:
        pairs = []
        for first, second in claim['pairs']:
            a = score_matrix(scores, first, claim['metric'])
            b = score_matrix(scores, second, claim['metric'])
            pair = {'models': [first, second], 'seeds': [len(a), len(b)]}
            if len(a) < 2 or len(b) < 2:
                pair.update(verdict='no data', effect=None, ci=None, p=None)
                pairs.append(pair)
                continue
            pair.update(compare(a.mean(1), b.mean(1), claim['kind'], margin))
            # P(a run of the second model beats one of the first, on a maze)
            if improvement:
                pair['probability_of_improvement'] = probability_of_improvement(a, b)
            pairs.append(pair)
        tested = [pair for pair in pairs if pair.get('verdict') != 'no data']
        support = stats.holm([pair['p_support'] for pair in tested])
        contradict = stats.holm([pair['p_contradict'] for pair in tested])
        for pair, p_yes, p_no in zip(tested, support, contradict):
            pair['p'] = p_yes
            pair['p_against'] = p_no
            pair['verdict'] = ('supported' if stats.below(p_yes, alpha) else
                               'contradicted' if stats.below(p_no, alpha) else 'not resolved')
        verdicts = [pair['verdict'] for pair in pairs]
        verdict = ('no data' if all(v == 'no data' for v in verdicts) else
                   'contradicted' if 'contradicted' in verdicts else
                   'supported' if all(v == 'supported' for v in verdicts) else 'not resolved')
        results.append({'id': claim['id'], 'text': claim['text'], 'kind': claim['kind'],
                        'metric': claim['metric'], 'margin': margin if claim['kind'] ==
                        'comparable' else None, 'verdict': verdict, 'pairs': pairs})
    return results


def sentence(claim: dict) -> str:
    """Return one plain sentence a reader can quote for a claim."""
    metric = ('success rate' if claim['metric'] == 'success_rate' else
              "reward as a fraction of the maze's t1")
    test = (f'two one-sided tests against +-{claim["margin"]:g}' if claim['kind'] ==
            'comparable' else 'one-sided permutation test')
    holm = ', Holm-corrected' if len(claim['pairs']) > 1 else ''
    parts = []
    for pair in claim['pairs']:
        first, second = pair['models']
        if pair['effect'] is None:
            parts.append(f'{first} vs {second}: no data')
            continue
        effect = (f'{second} - {first}' if claim['kind'] == 'better' else f'{first} - {second}')
        a, b = pair['seeds']
        seeds = f'{a} seeds each' if a == b else f'{a} and {b} seeds'
        parts.append(f'{effect} = {pair["effect"]:+.2f} [{pair["ci"][0]:+.2f}, '
                     f'{pair["ci"][1]:+.2f}], p = {pair["p"]:.3g}, n = {seeds}: '
                     f'{pair["verdict"]}')
    return (f'{claim["id"]}. {claim["text"]}: **{claim["verdict"]}** ({metric}, the mean '
            f'over mazes; {test}{holm}; ' + '; '.join(parts) + ')')


def run_claims(args: argparse.Namespace) -> int:
    run_dirs, _ = find_runs(args.runs, require='eval.json')
    if not run_dirs:
        raise ConfigError(f'{" ".join(args.runs)}: no finished run (eval.json)')
    claims = load_claims(args.claims)
    scores = seed_scores(run_dirs, args.actor)
    results = evaluate_claims(scores, claims)
    short = warn_short_sweeps(run_dirs)
    if args.json:
        print(json.dumps({'actor': args.actor, 'alpha': claims['alpha'],
                          'claims': results, 'aggregates': aggregates(scores),
                          'short_sweeps': short}))
        return 0
    for claim in results:
        print(sentence(claim))
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'claims', help="a verdict for each of the paper's claims, seeds as the unit",
        description="Test the paper's claims (qrl_nav/results/paper_claims.yaml) on the "
                    'finished runs below the DIRs, seeds pooled over all of them.')
    parser.add_argument('runs', nargs='+', metavar='DIR')
    parser.add_argument('--claims', default=str(CLAIMS_FILE), metavar='FILE.yaml',
                        help="the claims (default: the paper's)")
    parser.add_argument('--actor', choices=('final', 'tail'), default='final',
                        help="test the final actors (the paper's protocol) or the "
                             'tail-averaged ones (eval_tail.json)')
    parser.add_argument('--json', action='store_true',
                        help='print the verdicts, the aggregates and the sweeps short of '
                             'their planned runs (short_sweeps) as JSON')
    parser.set_defaults(func=run_claims)
