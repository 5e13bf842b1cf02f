# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The statistics of tables and claims, checked against simulation and brute force."""

from itertools import combinations
import json
import math

import numpy as np
import pytest
import yaml

from qrl_nav.cli import main
from qrl_nav.results import stats
from qrl_nav.results.claims import (
    MAZES,
    evaluate_claims,
    improvement_probability,
    load_claims,
    sentence,
)
from qrl_nav.results.runs import short_sweeps
from qrl_nav.sweep.state import write_state

EPISODES = 10


def beta_binomial_cells(rng, p: float, rho: float, seeds: int, cells: int) -> np.ndarray:
    """(cells, seeds) success counts: each run's rate ~ Beta with mean p and ICC rho."""
    scale = 1 / rho - 1
    rates = rng.beta(p * scale, (1 - p) * scale, size=(cells, seeds))
    return rng.binomial(EPISODES, rates)


@pytest.mark.parametrize('seeds', [3, 20])
@pytest.mark.parametrize('p', [0.2, 0.5, 0.9])
def test_success_interval_covers_near_95_percent_on_beta_binomial_cells(seeds, p):
    """With rho estimated from a table of 39 cells, as `qrl-nav table` estimates it."""
    rng = np.random.default_rng(seeds * 100 + int(p * 10))
    rho, draws, covered = 0.5, 400, 0
    for _ in range(draws):
        means = rng.uniform(0.05, 0.95, 38)  # the rest of the table: other cells
        table = [beta_binomial_cells(rng, mean, rho, seeds, 1)[0] for mean in means]
        cell = beta_binomial_cells(rng, p, rho, seeds, 1)[0]
        table.append(cell)
        rho_hat = stats.pooled_icc([stats.success_runs(runs, [EPISODES] * seeds)
                                    for runs in table])
        deff = stats.design_effect(rho_hat, EPISODES)
        low, high = stats.success_interval(int(cell.sum()), seeds * EPISODES, deff)
        covered += low <= p <= high
    assert 0.91 <= covered / draws <= 0.99, covered / draws


def test_pooled_icc_recovers_the_simulated_correlation():
    rng = np.random.default_rng(7)
    for rho in (0.1, 0.5, 0.8):
        table = [beta_binomial_cells(rng, p, rho, 5, 1)[0] for p in rng.uniform(0.1, 0.9, 400)]
        estimate = stats.pooled_icc([stats.success_runs(runs, [EPISODES] * 5) for runs in table])
        assert abs(estimate - rho) < 0.06, (rho, estimate)
    assert stats.pooled_icc([stats.success_runs([10, 10, 0], [10] * 3)]) == 1.0
    assert stats.pooled_icc([stats.success_runs([5], [10])]) == 0.0  # one run: no estimate


def test_jeffreys_interval_is_the_beta_quantiles_with_the_boundary_fix():
    from scipy.stats import beta
    low, high = stats.jeffreys_interval(3, 10)
    assert math.isclose(low, beta.ppf(0.025, 3.5, 7.5)) and math.isclose(high, beta.ppf(
        0.975, 3.5, 7.5))
    assert stats.jeffreys_interval(0, 10)[0] == 0.0 and stats.jeffreys_interval(10, 10)[1] == 1.0
    # a design effect of 10 turns 30/30 into 3 effective trials: far from certain
    assert stats.success_interval(30, 30, 10.0)[0] < 0.6


def brute_force_p(a, b, alternative):
    """
    Enumerate every split of the pooled values into groups the sizes of a and b.

    Two-sided is twice the smaller one-sided p (scipy's convention, which permutation_p
    documents): with unequal groups the null distribution of a difference of means is not
    symmetric, so it differs from counting |T| >= |t|.
    """
    if alternative == 'two-sided':
        return min(1.0, 2 * min(brute_force_p(a, b, 'greater'), brute_force_p(a, b, 'less')))
    pooled = list(a) + list(b)
    observed = np.mean(a) - np.mean(b)
    extreme = []
    for chosen in combinations(range(len(pooled)), len(a)):
        first = [pooled[i] for i in chosen]
        second = [pooled[i] for i in range(len(pooled)) if i not in chosen]
        stat = np.mean(first) - np.mean(second)
        extreme.append(stat >= observed - 1e-12 if alternative == 'greater' else
                       stat <= observed + 1e-12)
    return sum(extreme) / len(extreme)


@pytest.mark.parametrize('alternative', ['greater', 'less', 'two-sided'])
def test_permutation_p_is_the_enumeration_of_every_split(alternative):
    rng = np.random.default_rng(3)
    for _ in range(5):
        a, b = rng.integers(0, 11, 4) / 10, rng.integers(0, 11, 5) / 10
        want = brute_force_p(a, b, alternative)
        assert math.isclose(stats.permutation_p(a, b, alternative), want), (a, b)
    # three seeds a side: 20 splits, so the smallest one-sided p is 1/20
    assert stats.permutation_p([1, 1, 1], [0, 0, 0], 'greater') == pytest.approx(0.05)


def test_holm_and_power():
    assert stats.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert stats.seeds_for_power(0.2, 0.2) == 16  # 2 (1.96 + 0.84)^2
    assert stats.seeds_for_power(0.0, 0.2) is None


def test_probability_of_improvement_is_rliables():
    from rliable import metrics
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = rng.integers(0, 11, (rng.integers(2, 6), 3)) / 10
        y = rng.integers(0, 11, (rng.integers(2, 6), 3)) / 10
        assert improvement_probability(x, y) == pytest.approx(
            metrics.probability_of_improvement(x, y), abs=1e-12)


def scores(values: dict[str, list[float]]) -> dict:
    """Seed scores of each model: the same value on every maze, for every metric."""
    return {model: {seed: {maze: {'success_rate': v, 'reward': v} for maze in MAZES}
                    for seed, v in enumerate(seeds, 1)}
            for model, seeds in values.items()}


def claims_of(kind: str, pairs: list) -> dict:
    return {'alpha': 0.05, 'margin': 0.2, 'claims': [
        {'id': 'x', 'text': 'x', 'kind': kind, 'metric': 'success_rate', 'pairs': pairs}]}


def test_better_claims_in_each_direction_and_unresolved():
    rng = np.random.default_rng(0)
    low = list(np.clip(0.3 + rng.normal(0, 0.1, 20), 0, 1))
    high = list(np.clip(0.8 + rng.normal(0, 0.1, 20), 0, 1))
    data = scores({'q_4_3': low, 'q_8_5': high, 'c_7_7': low[:3], 'c_16_16': high[:3]})
    assert evaluate_claims(data, claims_of('better', [['q_4_3', 'q_8_5']]))[0]['verdict'] == \
        'supported'
    assert evaluate_claims(data, claims_of('better', [['q_8_5', 'q_4_3']]))[0]['verdict'] == \
        'contradicted'
    # three seeds a side cannot reach p < 0.05 two ways at once, nor after Holm
    result = evaluate_claims(data, claims_of('better', [['c_7_7', 'c_16_16'],
                                                        ['q_4_3', 'q_8_5']]))[0]
    assert result['verdict'] == 'not resolved'
    assert [pair['verdict'] for pair in result['pairs']] == ['not resolved', 'supported']
    assert result['pairs'][1]['effect'] == pytest.approx(np.mean(high) - np.mean(low))


def test_a_holm_p_of_exactly_alpha_is_not_significant():
    """3 seeds against 9, wholly apart: p = 1/220; Holm over 11 pairs makes it 11/220 = 0.05."""
    values = {'c_7_7': [0.0] * 3, 'q_8_5': [1.0] * 9}
    others = ['q_4_3', 'q_4_5', 'q_8_3', 'h_4_3', 'h_4_5', 'h_8_3', 'h_8_5', 'c_10_10',
              'c_12_12', 'c_16_16']
    values |= {model: [0.5] * 3 for model in others}
    pairs = [['c_7_7', 'q_8_5']] + [[model, model] for model in others]  # p = 1 each
    result = evaluate_claims(scores(values), claims_of('better', pairs), improvement=False)[0]
    assert result['pairs'][0]['p'] == pytest.approx(0.05)
    assert result['pairs'][0]['verdict'] == 'not resolved'
    # one pair fewer: 10/220 < 0.05 is significant
    result = evaluate_claims(scores(values), claims_of('better', pairs[:-1]),
                             improvement=False)[0]
    assert result['pairs'][0]['verdict'] == 'supported'
    assert stats.below(0.0499) and not stats.below(0.05) and not stats.below(11 * (1 / 220))


def test_comparable_claims_supported_contradicted_unresolved():
    rng = np.random.default_rng(1)
    base = list(np.clip(0.7 + rng.normal(0, 0.05, 20), 0, 1))
    near = list(np.clip(0.72 + rng.normal(0, 0.05, 20), 0, 1))
    far = list(np.clip(0.2 + rng.normal(0, 0.05, 20), 0, 1))
    data = scores({'q_8_3': near, 'c_256_256': base, 'q_8_5': far, 'c_16_16': base[:3],
                   'q_4_3': near[:3]})
    verdict = {pair: evaluate_claims(data, claims_of('comparable', [list(pair)]))[0]['verdict']
               for pair in [('q_8_3', 'c_256_256'), ('q_8_5', 'c_256_256'),
                            ('q_4_3', 'c_16_16')]}
    assert verdict == {('q_8_3', 'c_256_256'): 'supported',
                       ('q_8_5', 'c_256_256'): 'contradicted',
                       ('q_4_3', 'c_16_16'): 'not resolved'}
    missing = evaluate_claims(data, claims_of('comparable', [['h_8_5', 'c_256_256']]))[0]
    assert missing['verdict'] == 'no data'


def test_a_claims_sentence_prints_a_p_that_reads_as_its_verdict():
    """A Holm-adjusted p of 0.0496 is below 0.05; two digits would print it as 0.05."""
    pair = {'models': ['c_10_10', 'q_8_5'], 'seeds': [3, 9], 'effect': 0.47,
            'ci': [0.33, 0.59], 'p': 0.0496, 'verdict': 'supported'}
    claim = {'id': 'c1', 'text': 'q_8_5 has the best reward', 'kind': 'better',
             'metric': 'reward', 'margin': None, 'verdict': 'supported', 'pairs': [pair]}
    text = sentence(claim)
    assert 'q_8_5 - c_10_10 = +0.47 [+0.33, +0.59], p = 0.0496, n = 3 and 9 seeds: supported' \
        in text, text
    assert text.startswith('c1. q_8_5 has the best reward: **supported**')


def test_the_papers_claims_file_is_valid_and_bad_ones_are_named(tmp_path):
    claims = load_claims()
    assert {claim['id'] for claim in claims['claims']} >= {'a1', 'a2', 'a3', 'b1', 'b2', 'c1'}
    bad = tmp_path / 'bad.yaml'
    for claim, message in [({'kind': 'worse'}, "kind 'worse' is not one of"),
                           ({'metric': 'steps'}, "metric 'steps' is not one of"),
                           ({'pairs': [['q_8_5']]}, 'pairs must be [model, model]'),
                           ({'pairs': [['q_8_5', 'x_1']]}, "'x_1' is not a model of the paper's")]:
        bad.write_text(yaml.safe_dump({'claims': [{'id': 'z', 'kind': 'better',
                                                   'metric': 'reward',
                                                   'pairs': [['q_8_5', 'c_7_7']], **claim}]}))
        with pytest.raises(Exception, match=message.replace('[', r'\[').replace(']', r'\]')):
            load_claims(bad)


def fake_run(root, model: str, maze: str, seed: int, successes: int, tail: int | None = None):
    run = root / f'{model}_{maze}_s{seed}'
    run.mkdir(parents=True)
    (run / 'config.yaml').write_text(yaml.safe_dump({'model': model, 'maze': maze,
                                                     'seed': seed}))
    result = {'successes': successes, 'episodes': 10, 'reward_mean': float(successes),
              'reward_std': 0.5, 'steps_mean': 20.0 if successes else None,
              'steps_std': 1.0 if successes else None}
    (run / 'eval.json').write_text(json.dumps(result))
    if tail is not None:
        (run / 'eval_tail.json').write_text(json.dumps({**result, 'successes': tail,
                                                        'steps_mean': 21.0, 'steps_std': 1.0}))


def test_table_json_keeps_its_keys_and_adds_intervals_and_verdicts(tmp_path, capsys):
    for seed, (ours, tail) in enumerate([(10, 10), (0, 10), (10, 9)], 1):
        fake_run(tmp_path, 'q_8_5', '3x3', seed, ours, tail)
        fake_run(tmp_path, 'q_4_3', '3x3', seed, 10)  # the paper: 0/30
    assert main(['table', str(tmp_path), '--paper', '--json']) == 0
    rows = {row['model']: row for row in json.loads(capsys.readouterr().out)}
    for key in ('model', 'maze', 'seeds', 'successes', 'episodes', 'reward_mean',
                'reward_std', 'steps_mean', 'steps_std', 'paper', 'vs_paper'):
        assert key in rows['q_8_5']
    assert rows['q_8_5']['vs_paper'] == 'below'  # 20/30 against 30/30, point estimates
    assert rows['q_8_5']['verdict'] == 'consistent'  # not once the seed is the unit
    assert rows['q_4_3']['verdict'] == 'above'  # 30/30 against 0/30 is beyond doubt
    low, high = rows['q_8_5']['success_ci']
    assert low < 20 / 30 < high and rows['q_8_5']['seed_successes'] == [10, 0, 10]
    # one pooled correlation for the table, and its design effect on 10-episode runs
    rho = rows['q_8_5']['icc']
    assert rho == 1 and rows['q_4_3']['icc'] == rho  # every run 0/10 or 10/10
    assert rows['q_8_5']['design_effect'] == pytest.approx(1 + 9 * rho)
    assert rows['q_8_5']['tail']['successes'] == 29 and rows['q_4_3']['tail'] is None
    assert main(['table', str(tmp_path), '--paper']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert 'SR vs paper' in lines[0] and 'tail-averaged actor' in lines[0]
    q_8_5 = next(line for line in lines if line.startswith('| q_8_5'))
    assert '| 20/30 [' in q_8_5 and '| consistent |' in q_8_5 and '29/30 [' in q_8_5


def test_claims_json_gives_every_claim_its_verdict_effect_interval_p_and_seeds(tmp_path,
                                                                              capsys):
    """`qrl-nav claims DIR --json` over runs of two models; the rest of the claims: no data."""
    for seed in range(1, 7):
        for maze in MAZES:
            fake_run(tmp_path, 'q_8_3', maze, seed, 10 if seed % 3 else 9, tail=10)
            fake_run(tmp_path, 'c_256_256', maze, seed, 10, tail=10)
    fake_run(tmp_path, 'q_8_5', '3x3', 1, 10)  # one maze only: not a seed of the claims
    assert main(['claims', str(tmp_path), '--json']) == 0
    found = json.loads(capsys.readouterr().out)
    assert found['actor'] == 'final' and found['alpha'] == 0.05
    assert [claim['id'] for claim in found['claims']] == [
        claim['id'] for claim in load_claims()['claims']]
    a1 = found['claims'][0]
    assert a1['id'] == 'a1' and a1['verdict'] == 'supported'  # within 0.2 on 6 seeds each
    (pair,) = a1['pairs']
    assert pair['models'] == ['q_8_3', 'c_256_256'] and pair['seeds'] == [6, 6]
    assert pair['effect'] == pytest.approx(-1 / 30) and pair['p'] < 0.05
    low, high = pair['ci']
    assert low <= pair['effect'] <= high
    point, low, high = pair['probability_of_improvement']
    assert low <= point <= high and point > 0.5  # c_256_256 ties or beats q_8_3
    a2 = found['claims'][1]
    assert a2['verdict'] == 'no data' and a2['pairs'][0]['seeds'] == [0, 6]
    assert found['short_sweeps'] == []  # no sweep.json: no plan to fall short of
    assert set(found['aggregates']) == {'q_8_3', 'c_256_256'}
    assert found['aggregates']['c_256_256']['iqm'] == [1.0, 1.0, 1.0]
    assert main(['claims', str(tmp_path), '--actor', 'tail']) == 0
    text = capsys.readouterr().out
    assert text.startswith('a1. q_8_3 is comparable to c_256_256') and 'n = 6 seeds each' in text


def test_a_sweep_short_of_its_plan_makes_table_and_claims_say_interim(tmp_path, capsys):
    """A sweep.json planning more runs than have finished: both commands say so; whole: not."""
    sweep = tmp_path / 'claims'
    planned = {f'q_8_3_{maze}_s{seed}': {} for maze in MAZES for seed in (1, 2, 3)}
    for name in list(planned)[:8]:
        model, maze, seed = name.rsplit('_', 2)
        fake_run(sweep, model, maze, int(seed[1:]), 10)
    write_state(sweep, {'runs': planned})  # as the driver writes it
    assert main(['claims', str(sweep), '--json']) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)['short_sweeps'] == [
        {'sweep': str(sweep), 'finished': 8, 'planned': 9}]
    assert 'interim: These verdicts read 8 of the 9 runs' in err  # --json warns too
    assert main(['claims', str(sweep)]) == 0
    assert f'interim: These verdicts read 8 of the 9 runs {sweep} plans' in \
        capsys.readouterr().err
    # A directory holding the sweep, and a run named twice: the same sweep, the same 8 runs.
    first = sweep / '..' / 'claims' / list(planned)[0]  # spelt otherwise: the same run
    assert main(['table', str(tmp_path), str(first), '--json']) == 0
    out, err = capsys.readouterr()
    assert f'interim: These verdicts read 8 of the 9 runs {sweep} plans:' in err
    assert sum(len(row['seeds']) for row in json.loads(out)) == 8  # each run pooled once
    assert short_sweeps([sweep / list(planned)[1], first]) == [
        {'sweep': str(sweep), 'finished': 2, 'planned': 9}]  # one sweep, however spelt
    model, maze, seed = list(planned)[8].rsplit('_', 2)
    fake_run(sweep, model, maze, int(seed[1:]), 10)
    assert main(['claims', str(sweep)]) == 0
    assert 'interim' not in capsys.readouterr().err

