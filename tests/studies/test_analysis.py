"""The study's statistics on hand-made answers, against values worked out by hand."""

import math

import pytest

from hredm.errors import ConfigError
from hredm.studies.analysis import independent, paired, summarise


def test_a_summary_has_the_mean_sd_and_a_seeded_bootstrap_interval():
    summary = summarise([1, 2, 3, 4, 5], seed=0)
    assert summary.n == 5 and summary.mean == 3 and summary.sd == pytest.approx(math.sqrt(2.5))
    assert 1 <= summary.low < 3 < summary.high <= 5
    assert summary == summarise([1, 2, 3, 4, 5], seed=0)
    with pytest.raises(ConfigError, match="no scores"):
        summarise([])


def test_the_paired_test_matches_the_hand_computed_wilcoxon():
    hredm = [5, 4, 4, 3, 5, 4, 2, 5, 4, 3]
    random = [3, 3, 4, 2, 2, 3, 2, 4, 3, 3]
    # Differences 2,1,0,1,3,1,0,1,1,0: seven non-zero, all positive; |d| ranks 3,3,3,3,3 (five ties), 6, 7.
    # W- = 0, and with ties the exact conditional test: of the 2**7 sign patterns of these ranks only all-positive
    # and all-negative reach a W as extreme, p = 2 / 128.
    result = paired(hredm, random)
    assert result.statistic == 0 and result.effect == 1.0 and result.n == 10
    assert result.p == pytest.approx(2 / 128)
    # Beyond 13 differences with ties: the normal approximation with the tie and continuity corrections. Fourteen
    # positive differences, seven 1s (ranks 1-7, 4 each) and seven 2s (ranks 8-14, 11 each): mean 14*15/4 = 52.5,
    # var = 14*15*29/24 - 2*(7**3 - 7)/48 = 239.75, z = (|0 - 52.5| - 0.5) / sqrt(239.75).
    many = paired([3] * 7 + [4] * 7, [2] * 14)
    assert many.p == pytest.approx(math.erfc(52 / math.sqrt(239.75) / math.sqrt(2)), rel=1e-6)
    untied = paired([6, 7, 8, 9, 10], [5, 5, 5, 5, 5])  # differences 1-5, no ties: exact, p = 2 / 2**5
    assert untied.p == pytest.approx(0.0625) and untied.effect == 1.0
    with pytest.raises(ConfigError, match="one score per participant"):
        paired([1, 2], [1])
    with pytest.raises(ConfigError, match="the same score"):
        paired([3, 4], [3, 4])


def test_the_independent_test_matches_mann_whitney_by_hand():
    result = independent([1, 2, 3], [4, 5, 6])
    # U of the first group is 0 (every score below the other group's); exact p = 2 / C(6, 3) = 0.1.
    assert result.statistic == 0 and result.effect == -1.0 and result.p == pytest.approx(0.1)
    with pytest.raises(ConfigError, match="each group needs scores"):
        independent([], [1])
