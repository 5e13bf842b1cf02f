# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Statistics with the seed as the unit: intervals for Table 1's cells, tests for the claims.

A run (one seed) is tested on ``m`` = 10 episodes that start within +-0.05 m of each other,
so its episodes are far from independent: a run mostly succeeds or fails as a whole. With
``rho`` the intra-run correlation of test outcomes, a cell of ``n`` seeds holds about
``n m / D`` independent trials, ``D = 1 + (m - 1) rho`` (Kish's design effect): the success
count of a cell is beta-binomial, not binomial.

What each figure uses, and why:

- ``rho``: the one-way ANOVA estimator, pooled over every cell of a table. Three seeds
  cannot estimate it per cell, and the protocol (so the clustering) is the same in each.
- A cell's success rate: the Jeffreys interval on the effective counts ``(k / D, n m / D)``,
  with the boundary fix of Brown, Cai & DasGupta (2001). On simulated beta-binomial cells
  of 3 and 20 seeds it covers near 95 % (tested), where Wilson's dips to 0.90.
- A cell against the paper's: the paper's cell is three seeds of 10 episodes too, so it is
  a sample, not an exact 30/30. Newcombe's hybrid interval of the difference, each side's
  bounds as above with the same ``rho``; a pooled score test gives ``p``.
- A cell's reward: the t interval over the seeds' mean rewards (the seed is the unit);
  against the paper, Welch's interval with the paper's standard error from its episode
  spread and the pooled reward ``rho``, on its 3 - 1 degrees of freedom.
- A model against a model: per seed, the mean over mazes; a two-sample permutation test
  over seeds, exact up to :data:`EXACT_LIMIT` splits (with 3 seeds a side its smallest
  two-sided p is 0.10), and a bootstrap interval of the difference. No normality assumed.
- "Comparable": two one-sided permutation tests (TOST) against a margin; equivalence is a
  claim of its own, not a failed difference test.
- Several comparisons in one claim: Holm's step-down correction of their p-values.
"""

from collections.abc import Sequence
import math

import numpy as np

CONFIDENCE = 0.95
ALPHA = 0.05
EXACT_LIMIT = 200_000
"""Two-sample splits up to which a permutation test enumerates them all."""
RESAMPLES = 20_000
"""Random permutations or bootstrap resamples past the exact limit."""


def pooled_icc(cells: Sequence[Sequence[tuple[float, float, float]]]) -> float:
    """
    Estimate the intra-run correlation of test outcomes, pooled over cells.

    Each cell has its own mean; within a cell, runs (seeds) are the clusters. The one-way
    ANOVA estimator ``(MSB - MSW) / (MSB + (m0 - 1) MSW)``, its sums of squares and degrees
    of freedom added over cells, clipped to [0, 1]. For successes a run is
    ``(k / m, p (1 - p), m)``; for rewards ``(mean, std ** 2, m)``.

    :param cells: per cell, per run, (mean, variance over its episodes (ddof 0), episodes)
    :return: rho; 0.0 where no cell has two runs or nothing varies
    """
    ssb = ssw = df_between = df_within = 0.0
    sizes = []
    for runs in cells:
        if len(runs) < 2:
            continue
        mean, variance, m = (np.array(column, float) for column in zip(*runs))
        cell_mean = float(np.sum(m * mean) / m.sum())
        ssb += float(np.sum(m * (mean - cell_mean) ** 2))
        ssw += float(np.sum(m * variance))
        df_between += len(runs) - 1
        df_within += float(m.sum()) - len(runs)
        sizes.extend(m)
    if not df_between or not df_within:
        return 0.0
    msb, msw = ssb / df_between, ssw / df_within
    m0 = float(np.mean(sizes))
    if msb + (m0 - 1) * msw <= 0:
        return 0.0
    return float(min(1.0, max(0.0, (msb - msw) / (msb + (m0 - 1) * msw))))


def success_runs(successes: Sequence[int], episodes: Sequence[int]) -> list[tuple]:
    """Return runs as :func:`pooled_icc` takes them, from their success counts."""
    return [(k / m, (k / m) * (1 - k / m), m) for k, m in zip(successes, episodes)]


def design_effect(rho: float, episodes_per_run: float) -> float:
    """Kish's design effect ``1 + (m - 1) rho`` of clusters of m episodes."""
    return 1.0 + (episodes_per_run - 1.0) * rho


def jeffreys_interval(successes: float, trials: float,
                      confidence: float = CONFIDENCE) -> tuple[float, float]:
    """
    Return the Jeffreys interval of a proportion: Beta(k + 1/2, n - k + 1/2) quantiles.

    Takes effective (non-integer) counts. As Brown, Cai & DasGupta recommend, the lower
    bound is 0 at k = 0 and the upper bound 1 at k = n.
    """
    from scipy.stats import beta

    if trials <= 0:
        return 0.0, 1.0
    tail = (1 - confidence) / 2
    low = 0.0 if successes <= 0 else float(beta.ppf(tail, successes + 0.5,
                                                     trials - successes + 0.5))
    high = 1.0 if successes >= trials else float(beta.ppf(1 - tail, successes + 0.5,
                                                          trials - successes + 0.5))
    return low, high


def success_interval(successes: int, episodes: int, deff: float,
                     confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Return a cell's success-rate interval: Jeffreys on the effective ``k / D, N / D``."""
    return jeffreys_interval(successes / deff, episodes / deff, confidence)


def difference_interval(ours: tuple[int, int], theirs: tuple[int, int], deff: float,
                        confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """
    Return Newcombe's hybrid interval of ``p_ours - p_theirs``.

    Each side's bounds come from :func:`success_interval`.

    :param ours: (successes, episodes)
    :param theirs: (successes, episodes)
    :return: (difference, low, high)
    """
    p1, p2 = ours[0] / ours[1], theirs[0] / theirs[1]
    l1, u1 = success_interval(*ours, deff, confidence)
    l2, u2 = success_interval(*theirs, deff, confidence)
    diff = p1 - p2
    low = diff - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    high = diff + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return diff, low, high


def score_test(ours: tuple[int, int], theirs: tuple[int, int], deff: float) -> float:
    """Two-sided p of the pooled score test of two proportions on effective counts."""
    from scipy.stats import norm

    n1, n2 = ours[1] / deff, theirs[1] / deff
    p1, p2 = ours[0] / ours[1], theirs[0] / theirs[1]
    pooled = (ours[0] + theirs[0]) / (ours[1] + theirs[1])
    variance = pooled * (1 - pooled) * (1 / n1 + 1 / n2)
    if variance == 0:
        return 1.0
    return float(2 * norm.sf(abs(p1 - p2) / math.sqrt(variance)))


def welch_difference(ours: Sequence[float], paper_mean: float, paper_se: float,
                     paper_df: float, confidence: float = CONFIDENCE
                     ) -> tuple[float, float, float, float]:
    """
    ``mean(ours) - paper_mean`` with a Welch interval and two-sided p.

    :param ours: per-seed values (the seed is the unit)
    :param paper_se: the paper's standard error of its mean
    :param paper_df: its degrees of freedom (seeds - 1)
    :return: (difference, low, high, p); fewer than two seeds: nan bounds and p
    """
    from scipy.stats import t

    ours = np.asarray(ours, float)
    diff = float(ours.mean() - paper_mean)
    if len(ours) < 2:
        return diff, math.nan, math.nan, math.nan
    v1, v2 = ours.var(ddof=1) / len(ours), paper_se ** 2
    se = math.sqrt(v1 + v2)
    if se == 0:
        return diff, diff, diff, 1.0 if diff == 0 else 0.0
    df = (v1 + v2) ** 2 / (v1 ** 2 / (len(ours) - 1) + v2 ** 2 / paper_df)
    half = float(t.ppf(1 - (1 - confidence) / 2, df)) * se
    return diff, diff - half, diff + half, float(2 * t.sf(abs(diff) / se, df))


def mean_interval(values: Sequence[float],
                  confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """Return the mean of per-seed values and its t interval; one seed: nan bounds."""
    from scipy.stats import t

    values = np.asarray(values, float)
    mean = float(values.mean())
    if len(values) < 2:
        return mean, math.nan, math.nan
    half = float(t.ppf(1 - (1 - confidence) / 2, len(values) - 1)
                 * values.std(ddof=1) / math.sqrt(len(values)))
    return mean, mean - half, mean + half


def permutation_p(a: Sequence[float], b: Sequence[float], alternative: str = 'greater',
                  shift: float = 0.0, seed: int = 0) -> float:
    """
    Return p of the two-sample permutation test of ``mean(a) - mean(b) - shift``.

    Exact (every split of the pooled values) up to :data:`EXACT_LIMIT` splits, else
    :data:`RESAMPLES` random permutations (scipy's estimate, which counts the observed one).

    :param alternative: 'greater' (a above b + shift), 'less' or 'two-sided' (twice the
        smaller one-sided p, scipy's convention)
    :param shift: subtracted from a first (a location-shift null, for equivalence tests)
    """
    from scipy.stats import permutation_test

    a = np.asarray(a, float) - shift
    b = np.asarray(b, float)
    splits = math.comb(len(a) + len(b), len(a))
    result = permutation_test(
        (a, b), lambda x, y, axis: np.mean(x, axis=axis) - np.mean(y, axis=axis),
        permutation_type='independent', alternative=alternative, vectorized=True,
        n_resamples=splits if splits <= EXACT_LIMIT else RESAMPLES,
        random_state=np.random.default_rng(seed))
    return float(result.pvalue)


def bootstrap_difference(a: Sequence[float], b: Sequence[float],
                         confidence: float = CONFIDENCE, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``mean(a) - mean(b)``, seeds resampled per side."""
    rng = np.random.default_rng(seed)
    a, b = np.asarray(a, float), np.asarray(b, float)
    # (RESAMPLES, n) indices per side -> (RESAMPLES,) differences of the means
    diffs = (a[rng.integers(0, len(a), (RESAMPLES, len(a)))].mean(1)
             - b[rng.integers(0, len(b), (RESAMPLES, len(b)))].mean(1))
    tail = (1 - confidence) / 2
    return float(np.quantile(diffs, tail)), float(np.quantile(diffs, 1 - tail))


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-adjusted p-values (statsmodels' multipletests), in the given order."""
    from statsmodels.stats.multitest import multipletests

    if not len(pvalues):
        return []
    return [float(p) for p in multipletests(list(pvalues), method='holm')[1]]


def below(p: float, alpha: float = ALPHA) -> bool:
    """
    Return whether p is below alpha by more than floating-point error.

    Exact permutation p-values are rationals, and Holm multiplies them: 11 x 1/220 is 0.05
    exactly, but 0.049999999999999996 in floats, which ``p < 0.05`` would call significant.
    """
    return p < alpha * (1 - 1e-9)


def seeds_for_power(sd: float, difference: float, alpha: float = ALPHA,
                    power: float = 0.8) -> int | None:
    """Return seeds per model for a two-sided test to detect ``difference`` (normal approx.)."""
    from scipy.stats import norm

    if not sd or not math.isfinite(sd):
        return None
    z = norm.ppf(1 - alpha / 2) + norm.ppf(power)
    return math.ceil(2 * (z * sd / difference) ** 2)
