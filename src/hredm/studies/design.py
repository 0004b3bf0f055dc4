"""Who meets which condition when: counterbalanced orders (within-subject), balanced groups (between-subject), and
the neutral labels that keep participants and consoles blind to the conditions.

Within-subject orders come from a balanced Latin square (Williams 1949): every condition takes every position
equally often and, for an even number of conditions, follows every other condition exactly once (for an odd
number the square and its mirror together balance that). Participants take the rows in a seeded random order,
cycling, so any number of them stays as balanced as it can.
"""

from __future__ import annotations

import string
from collections.abc import Sequence

import numpy as np

from hredm.errors import ConfigError


def latin_square(n: int) -> list[list[int]]:
    """A balanced Latin square of ``n`` conditions (``2n`` rows for odd ``n``: the square and its mirror).

    Raises:
        ConfigError: If ``n`` is not 1 to 26.
    """
    if not 1 <= n <= 26:
        raise ConfigError(f"a study has 1 to 26 conditions, got {n}")
    first = [0]
    for k in range(1, n):  # 0, 1, n-1, 2, n-2, ...
        first.append((k + 1) // 2 if k % 2 else n - k // 2)
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2:
        rows += [row[::-1] for row in rows]
    return rows


def _checked(participants: int, conditions: Sequence[str]) -> None:
    if participants < 1:
        raise ConfigError(f"a study needs at least one participant, got {participants}")
    if len(set(conditions)) != len(conditions) or not conditions:
        raise ConfigError(f"conditions must be distinct and at least one, got {list(conditions)}")


def within_orders(participants: int, conditions: Sequence[str], seed: int) -> list[list[str]]:
    """The order in which each participant meets every condition (within-subject design)."""
    _checked(participants, conditions)
    rows = latin_square(len(conditions))
    shuffled = np.random.default_rng(seed).permutation(len(rows))
    return [[conditions[c] for c in rows[shuffled[i % len(rows)]]] for i in range(participants)]


def between_groups(participants: int, conditions: Sequence[str], seed: int) -> list[str]:
    """The one condition each participant meets (between-subject design): group sizes differ by at most one,
    and who is in which group is a seeded random permutation."""
    _checked(participants, conditions)
    balanced = [conditions[i % len(conditions)] for i in range(participants)]
    return [balanced[i] for i in np.random.default_rng(seed).permutation(participants)]


def blind_labels(conditions: Sequence[str], seed: int) -> dict[str, str]:
    """Condition → neutral label (A, B, C, …), assigned in a seeded random order so that A is not always the
    first condition listed."""
    if len(set(conditions)) != len(conditions) or not 1 <= len(conditions) <= 26:
        raise ConfigError(f"conditions must be 1 to 26 distinct names, got {list(conditions)}")
    order = np.random.default_rng(seed).permutation(len(conditions))  # order[k]: the condition labelled k
    labels = {conditions[i]: string.ascii_uppercase[k] for k, i in enumerate(order)}
    return {condition: labels[condition] for condition in conditions}


def within_order(index: int, conditions: Sequence[str], seed: int) -> list[str]:
    """The order of the participant enrolled ``index``-th (0-based): row ``index`` of :func:`within_orders`, for
    enrolment one at a time without knowing how many will come."""
    return within_orders(index + 1, conditions, seed)[index]


def between_group(index: int, conditions: Sequence[str], seed: int) -> str:
    """The condition of the participant enrolled ``index``-th (0-based) in a between-subject study, by seeded
    block randomisation: each block of ``len(conditions)`` participants meets every condition once, in a random
    order, so the group sizes differ by at most one whenever enrolment stops."""
    _checked(index + 1, conditions)
    block, place = divmod(index, len(conditions))
    return conditions[int(np.random.default_rng([seed, block]).permutation(len(conditions))[place])]
