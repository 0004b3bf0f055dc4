"""Reproduce the paper's learned preferences (Figs. 9 and 12) over many seeds."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import asdict, dataclass

import numpy as np

from hredm.catalogs import load_catalog
from hredm.decision.paper import PAPER_FIGURES, paper_best
from hredm.decision.qlearning import QLearningConfig
from hredm.decision.runs import train_qtable
from hredm.decision.users import get_user


@dataclass(frozen=True)
class ReproductionRow:
    """One emotion of one paper user: the paper's preference next to what was learned over the seeds."""

    user: str
    figure: str
    emotion: str
    paper_behavior: str
    paper_q: float
    learned_behavior: str
    match_rate: float
    mean_q_preferred: float
    std_q_preferred: float


PAPER_USERS = {"paper-sim": "simulation", "paper-real": "real"}


def reproduce(
    config: QLearningConfig, seeds: Iterable[int], users: Iterable[str] = PAPER_USERS
) -> list[ReproductionRow]:
    """Train ``config`` once per seed for each paper user and compare the greedy behaviors with the paper's.

    ``learned_behavior`` is the most frequent greedy behavior over seeds; ``match_rate`` the fraction of seeds
    whose greedy behavior is the paper's; ``mean_q_preferred`` the mean Q-value of the paper's entry.
    """
    seeds = list(seeds)
    rows = []
    for user_name in users:
        user = get_user(user_name)
        catalog = load_catalog(user.catalog)
        tables = [train_qtable(catalog, user, config, seed)[0] for seed in seeds]
        for emotion, (paper_behavior, paper_q) in paper_best(catalog.name).items():
            greedy = Counter(table.best_behavior(emotion) for table in tables)
            values = np.array([table.value(emotion, paper_behavior) for table in tables])
            rows.append(
                ReproductionRow(
                    user=user_name,
                    figure=PAPER_FIGURES[catalog.name],
                    emotion=emotion.label,
                    paper_behavior=paper_behavior,
                    paper_q=paper_q,
                    learned_behavior=greedy.most_common(1)[0][0],
                    match_rate=greedy[paper_behavior] / len(seeds),
                    mean_q_preferred=float(values.mean()),
                    std_q_preferred=float(values.std()),
                )
            )
    return rows


def rows_to_dicts(rows: list[ReproductionRow]) -> list[dict[str, object]]:
    return [asdict(row) for row in rows]
