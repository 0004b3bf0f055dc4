"""The statistics of a study's answers: per condition the mean, SD and a bootstrap 95 % interval; between two
conditions a paired Wilcoxon signed-rank test (within-subject) or a Mann–Whitney U test (between-subject), each
with its effect size as a rank-biserial correlation (Kerby 2014), from ``scipy.stats``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hredm.errors import ConfigError


@dataclass(frozen=True)
class Summary:
    n: int
    mean: float
    sd: float
    low: float
    high: float
    """The bootstrap 95 % interval of the mean (percentile method)."""


@dataclass(frozen=True)
class Comparison:
    test: str
    statistic: float
    p: float
    effect: float
    """Rank-biserial correlation, -1 to 1: positive when the first condition scores higher."""
    n: int


def summarise(scores: Sequence[float], seed: int = 0, resamples: int = 10_000) -> Summary:
    """Mean, SD (n - 1) and a seeded bootstrap 95 % interval of the mean.

    Raises:
        ConfigError: For no scores.
    """
    values = np.asarray(scores, dtype=float)
    if values.size == 0:
        raise ConfigError("no scores to summarise")
    means = np.random.default_rng(seed).choice(values, (resamples, values.size), replace=True).mean(axis=1)
    sd = float(values.std(ddof=1)) if values.size > 1 else 0.0
    return Summary(int(values.size), float(values.mean()), sd, *map(float, np.percentile(means, [2.5, 97.5])))


def paired(first: Sequence[float], second: Sequence[float]) -> Comparison:
    """Wilcoxon signed-rank test of each participant's two scores (zero differences dropped, as Wilcoxon's; exact
    for up to 50 differences without ties, the exact conditional test for up to 13 with ties, else the normal
    approximation with the tie and continuity corrections), with the matched-pairs rank-biserial correlation.

    Raises:
        ConfigError: If the lists differ in length, or every difference is zero.
    """
    from scipy.stats import PermutationMethod, rankdata, wilcoxon

    a, b = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ConfigError(f"paired scores need one score per participant in each condition, got {a.size} and {b.size}")
    d = a - b
    d = d[d != 0]
    if d.size == 0:
        raise ConfigError("every participant gave both conditions the same score: nothing to test")
    # Exact for few differences without ties. With tied differences (the rule on a 5-point scale) the exact table
    # does not hold: for up to 13 differences the exact conditional test, every one of the 2**n sign flips of
    # these ranks (scipy's permutation method, enumerated, no randomness); beyond, the normal approximation with
    # the tie and continuity corrections (as R's default). Without the continuity correction the approximation is
    # anti-conservative for the samples of an HRI study (p 0.042 where the exact test says 0.0625).
    if d.size <= 50 and np.unique(np.abs(d)).size == d.size:
        result = wilcoxon(a, b, zero_method="wilcox", method="exact")
    elif d.size <= 13:
        result = wilcoxon(a, b, zero_method="wilcox", method=PermutationMethod(n_resamples=2**13))
    else:
        result = wilcoxon(a, b, zero_method="wilcox", method="approx", correction=True)
    ranks = rankdata(np.abs(d))
    effect = float((ranks[d > 0].sum() - ranks[d < 0].sum()) / ranks.sum())
    return Comparison("Wilcoxon signed-rank", float(result.statistic), float(result.pvalue), effect, int(a.size))


def independent(first: Sequence[float], second: Sequence[float]) -> Comparison:
    """Mann–Whitney U test of two groups' scores (two-sided), with the rank-biserial correlation 2U/(n1 n2) - 1.

    Raises:
        ConfigError: If a group is empty.
    """
    from scipy.stats import mannwhitneyu

    a, b = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if a.size == 0 or b.size == 0:
        raise ConfigError(f"each group needs scores, got {a.size} and {b.size}")
    result = mannwhitneyu(a, b, alternative="two-sided")
    effect = float(2 * result.statistic / (a.size * b.size) - 1)
    return Comparison("Mann-Whitney U", float(result.statistic), float(result.pvalue), effect, int(a.size + b.size))
