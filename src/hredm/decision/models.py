"""Decision models a user can have, behind one interface: the paper's Q-learning and the personalised learner.

Both choose a behavior for an emotion, learn from a proposal's answer and outcome, show a Q-table-like view
(expected value per emotion and behavior, for the console's heatmap) and serialise to one JSON document that the
memory stores with its ``kind``.
"""

from __future__ import annotations

import json
from typing import Protocol

import numpy as np

from hredm.catalogs import Catalog
from hredm.decision.personal import LEARNER_FORMAT, BayesianLearner, PopulationPrior
from hredm.decision.qlearning import QLearningAgent, QLearningConfig
from hredm.decision.qtable import FORMAT as QTABLE_FORMAT
from hredm.decision.qtable import QTable
from hredm.decision.rewards import PAPER_REWARD, RewardConfig
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError, DataFileError

KINDS = ("paper_q", "bayes")


class DecisionModel(Protocol):
    kind: str
    catalog: Catalog

    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: int | None = None) -> int: ...

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> float | None: ...

    def values(self) -> np.ndarray: ...

    def to_document(self) -> str: ...


class PaperQModel:
    """Algorithm 2 online: greedy with probability ε (Algorithm 1); eq. (5) on the emotion after; a declined
    proposal is learned as "the emotion stayed"."""

    kind = "paper_q"

    def __init__(
        self, catalog: Catalog, config: QLearningConfig, rng: np.random.Generator, reward: RewardConfig = PAPER_REWARD
    ) -> None:
        self.catalog, self.config, self.reward = catalog, config, reward
        self.agent = QLearningAgent(len(EMOTIONS), len(catalog), config, rng)

    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: int | None = None) -> int:
        if rng.random() < self.config.epsilon:
            values = self.agent.q[emotion].copy()
            if excluded is not None:
                values[excluded] = -np.inf
            return int(np.argmax(values))
        allowed = [a for a in range(len(self.catalog)) if a != excluded]
        return int(rng.choice(allowed))

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> float | None:
        reached = after if accepted else emotion
        if reached is None:  # executed, but the emotion after was not seen: nothing to learn from
            return None
        reward = self.reward(reached)
        self.agent.update(int(emotion), action, reward, int(reached), accepted and reached is GOAL)
        return reward

    def values(self) -> np.ndarray:
        return self.agent.q

    def to_document(self) -> str:
        return QTable.from_array(self.catalog, self.agent.q, hyperparameters=self.config.to_dict()).to_json()


class BayesModel:
    """The personalised learner (:class:`~hredm.decision.personal.BayesianLearner`) as a decision model."""

    kind = "bayes"

    def __init__(self, learner: BayesianLearner, reward: RewardConfig = PAPER_REWARD) -> None:
        self.learner, self.catalog, self.reward = learner, learner.catalog, reward

    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: int | None = None) -> int:
        return self.learner.choose(emotion, rng, {excluded} if excluded is not None else None)

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> float | None:
        self.learner.learn(emotion, action, accepted, after)
        reached = after if accepted else emotion
        return None if reached is None else self.reward(reached)

    def values(self) -> np.ndarray:
        return self.learner.values()

    def to_document(self) -> str:
        return self.learner.to_json()


class RandomModel:
    """The paper's control condition: a behavior drawn uniformly, whatever the emotion; it learns nothing."""

    kind = "random"

    def __init__(self, catalog: Catalog) -> None:
        self.catalog = catalog

    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: int | None = None) -> int:
        return int(rng.integers(len(self.catalog)))

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> float | None:
        reached = after if accepted else emotion
        return None if reached is None else PAPER_REWARD(reached)

    def values(self) -> np.ndarray:
        return np.zeros((len(EMOTIONS), len(self.catalog)))

    def to_document(self) -> str:
        return json.dumps({"format": "hredm.random", "version": 1, "behaviors": list(self.catalog.ids)})


def new_model(
    kind: str,
    catalog: Catalog,
    config: QLearningConfig,
    rng: np.random.Generator,
    prior: PopulationPrior | None = None,
) -> DecisionModel:
    """A fresh model of ``kind``; a ``bayes`` one starts from ``prior`` when given.

    Raises:
        ConfigError: For an unknown kind.
    """
    if kind == "paper_q":
        return PaperQModel(catalog, config, rng)
    if kind == "bayes":
        return BayesModel(BayesianLearner(catalog, prior))
    raise ConfigError(f"unknown learner {kind!r}; expected one of {', '.join(KINDS)}")


def load_model(
    document: str, catalog: Catalog, config: QLearningConfig, rng: np.random.Generator, source: str = "<model>"
) -> DecisionModel:
    """A model restored from its stored document (a Q-table JSON or a learner state).

    Raises:
        DataFileError: If the document is neither, or belongs to another catalog.
    """
    try:
        kind = json.loads(document).get("format")
    except (json.JSONDecodeError, AttributeError):
        raise DataFileError(source, "not a stored decision model") from None
    if kind == QTABLE_FORMAT:
        table = QTable.from_json(document, source)
        table.check_catalog(catalog, source)
        model = PaperQModel(catalog, config, rng)
        model.agent.q = table.values.copy()
        return model
    if kind == LEARNER_FORMAT:
        return BayesModel(BayesianLearner.from_json(document, catalog, source))
    raise DataFileError(source, f"unknown model format {kind!r}")


def values_table(model: DecisionModel) -> QTable:
    """The model's Q-table-like view as a :class:`QTable` (for the API, the console and exports)."""
    return QTable.from_array(model.catalog, model.values(), hyperparameters={"learner": model.kind})
