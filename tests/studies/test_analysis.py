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
    # W- = 0. Normal approximation with the tie correction: var = 7*8*15/24 - (5**3 - 5)/48 = 32.5,
    # z = (0 - 14) / sqrt(32.5), p = 2 * Phi(z).
    result = paired(hredm, random)
    expected_p = math.erfc(14 / math.sqrt(32.5) / math.sqrt(2))
    assert result.statistic == 0 and result.effect == 1.0 and result.n == 10
    assert result.p == pytest.approx(expected_p, rel=1e-6)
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
