"""The conditions a study can compare: each one a decision model that a participant's session uses for the whole
condition, made fresh when the condition starts (so one condition's learning never carries into the next).

* ``hredm``: the paper's system, the Q-table of the offline training against the paper's simulated user
  (Section IV.C(1), Algorithm 2 with the paper's preset, seed 0) learning on online (Algorithm 2's update).
* ``random``: the paper's control: a behavior drawn uniformly, whatever the emotion.
* ``bayes``: hredm's personalised learner, from the service's population prior (uninformed without one).
* any other registered learner (:data:`hredm.decision.models.LEARNERS`, e.g. ``paper_q``: the paper's
  Q-learning from an empty table), fresh.
"""

from __future__ import annotations

import threading

import numpy as np

from hredm.catalogs import Catalog
from hredm.decision.models import LEARNERS, DecisionModel, PaperQModel, RandomModel, new_model
from hredm.decision.personal import PopulationPrior
from hredm.decision.qlearning import QLearningConfig, get_preset
from hredm.decision.qtable import QTable
from hredm.errors import ConfigError

BUILT_IN = {
    "hredm": "the paper's offline Q-table, learning online",
    "random": "a behavior drawn uniformly (the paper's control)",
}


def condition_names() -> list[str]:
    """Every condition a study may name: the built-in ones, then every registered learner."""
    return [*BUILT_IN, *(name for name in LEARNERS if name not in BUILT_IN)]


def check_conditions(conditions: list[str]) -> None:
    """Raises:
    ConfigError: For fewer than one or more than six conditions, a repeated one, or one hredm does not know.
    """
    if not 1 <= len(conditions) <= 6:
        raise ConfigError(f"a study compares 1 to 6 conditions, got {len(conditions)}")
    if len(set(conditions)) != len(conditions):
        raise ConfigError(f"conditions must be distinct, got {conditions}")
    for name in conditions:
        if name not in condition_names():
            raise ConfigError(f"unknown condition {name[:40]!r}; expected one of {', '.join(condition_names())}")


_TABLES: dict[tuple[str, tuple[str, ...]], QTable] = {}
_TABLES_LOCK = threading.Lock()


def paper_table(catalog: Catalog) -> QTable:
    """The offline table of the paper's training (0.4 s), once per catalog and process."""
    from hredm.decision.runs import train_qtable
    from hredm.decision.users import get_user

    key = (catalog.name, tuple(catalog.ids))
    with _TABLES_LOCK:
        if key not in _TABLES:
            _TABLES[key], _ = train_qtable(catalog, get_user("paper-sim"), get_preset("paper"), 0)
        return _TABLES[key]


def condition_model(
    name: str,
    catalog: Catalog,
    learning: QLearningConfig,
    rng: np.random.Generator,
    prior: PopulationPrior | None = None,
) -> DecisionModel:
    """A fresh decision model for condition ``name``.

    Raises:
        ConfigError: For an unknown condition.
    """
    check_conditions([name])
    if name == "hredm":
        model = PaperQModel(catalog, learning, rng)
        model.agent.q = paper_table(catalog).values.copy()
        return model
    if name == "random":
        return RandomModel(catalog)
    return new_model(name, catalog, learning, rng, prior)
