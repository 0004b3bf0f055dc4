"""Counterbalancing, balanced assignment and blinding labels, each seeded."""

from collections import Counter
from itertools import pairwise

import pytest

from hredm.errors import ConfigError
from hredm.studies.design import between_groups, blind_labels, latin_square, within_orders


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_the_latin_square_balances_positions_and_what_follows_what(n):
    rows = latin_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    assert all(sorted(row) == list(range(n)) for row in rows)  # every row is an order of all conditions
    for position in range(n):  # each condition equally often in each position
        assert len(set(Counter(row[position] for row in rows).values())) == 1
    follows = Counter(pair for row in rows for pair in pairwise(row))
    assert len(follows) == n * (n - 1) and len(set(follows.values())) == 1  # each ordered pair equally often


def test_participants_take_the_rows_in_a_seeded_order():
    conditions = ["hredm", "random", "bayes", "paper"]
    orders = within_orders(8, conditions, seed=3)
    for position in range(4):
        assert Counter(order[position] for order in orders) == dict.fromkeys(conditions, 2)
    assert orders == within_orders(8, conditions, seed=3)
    assert orders != within_orders(8, conditions, seed=4)


def test_between_subject_groups_are_balanced_and_seeded():
    groups = between_groups(10, ["hredm", "random", "bayes"], seed=1)
    assert sorted(Counter(groups).values()) == [3, 3, 4]
    assert groups == between_groups(10, ["hredm", "random", "bayes"], seed=1)
    assert groups != between_groups(10, ["hredm", "random", "bayes"], seed=2)


def test_blind_labels_are_neutral_letters_in_a_seeded_order():
    labels = blind_labels(["hredm", "random", "bayes"], seed=0)
    assert sorted(labels.values()) == ["A", "B", "C"]
    assert list(labels) == ["hredm", "random", "bayes"]
    assert {blind_labels(["hredm", "random"], seed=s)["hredm"] for s in range(10)} == {"A", "B"}  # not always A


def test_bad_designs_are_clear_errors():
    with pytest.raises(ConfigError, match="distinct"):
        within_orders(4, ["a", "a"], 0)
    with pytest.raises(ConfigError, match="at least one participant"):
        between_groups(0, ["a", "b"], 0)
    with pytest.raises(ConfigError, match="1 to 26 conditions"):
        latin_square(0)
