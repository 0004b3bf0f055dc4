"""Decision models a user can have, behind one interface: the paper's Q-learning and the personalised learner.

Both choose a behavior for an emotion, learn from a proposal's answer and outcome, show a Q-table-like view
(expected value per emotion and behavior, for the console's heatmap) and serialise to one JSON document that the
memory stores with its ``kind``. Every kind is a :class:`LearnerKind` in one registry, :data:`LEARNERS`: the memory,
the API and the engine know learners only through it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hredm.catalogs import Catalog
from hredm.decision.personal import LEARNER_FORMAT, BayesianLearner, PopulationPrior
from hredm.decision.qlearning import QLearningAgent, QLearningConfig, get_preset
from hredm.decision.qtable import FORMAT as QTABLE_FORMAT
from hredm.decision.qtable import QTable
from hredm.decision.rewards import PAPER_REWARD, RewardConfig
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError, DataFileError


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
    """The paper's control condition: a behavior drawn uniformly, whatever the emotion (other than the one just
    declined); it learns nothing."""

    kind = "random"

    def __init__(self, catalog: Catalog) -> None:
        self.catalog = catalog

    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: int | None = None) -> int:
        # Uniform over the behaviors, but never the one just declined in this emotion (the engine's rule for every
        # model: a random one that broke it would give itself away in a blinded study).
        allowed = [a for a in range(len(self.catalog)) if a != excluded]
        return int(rng.choice(allowed))

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> float | None:
        reached = after if accepted else emotion
        return None if reached is None else PAPER_REWARD(reached)

    def values(self) -> np.ndarray:
        return np.zeros((len(EMOTIONS), len(self.catalog)))

    def to_document(self) -> str:
        return json.dumps({"format": "hredm.random", "version": 1, "behaviors": list(self.catalog.ids)})


@dataclass(frozen=True)
class LearnerKind:
    """One kind of decision model a user can have: how a fresh one is made and how a stored one is read back.

    Attributes:
        name: The kind's name, as users, the API and the memory know it.
        format: The ``format`` field of its stored JSON document.
        create: A fresh model (catalog, Q-learning settings, random generator, population prior or ``None``).
        restore: A model from its document (document, catalog, Q-learning settings, generator, source name);
            raises :class:`DataFileError` for a document it cannot read.
        table: The stored document's Q-table-like view (document, catalog, source name); default: the restored
            model's :func:`values_table`.
    """

    name: str
    format: str
    create: Callable[[Catalog, QLearningConfig, np.random.Generator, PopulationPrior | None], DecisionModel]
    restore: Callable[[str, Catalog, QLearningConfig, np.random.Generator, str], DecisionModel]
    table: Callable[[str, Catalog, str], QTable] | None = None


LEARNERS: dict[str, LearnerKind] = {}
"""Every kind of decision model, by name: adding a learner is one :func:`register` call."""


def register(kind: LearnerKind) -> LearnerKind:
    """Make ``kind`` available to users, the API and the memory.

    Raises:
        ConfigError: If a kind of that name or document format is registered already.
    """
    if kind.name in LEARNERS or any(k.format == kind.format for k in LEARNERS.values()):
        raise ConfigError(f"a learner named {kind.name!r} or storing {kind.format!r} is registered already")
    LEARNERS[kind.name] = kind
    return kind


def learner_kind(name: str) -> LearnerKind:
    """The registered kind ``name``.

    Raises:
        ConfigError: For an unknown kind.
    """
    if name not in LEARNERS:
        raise ConfigError(f"unknown learner {name!r}; expected one of {', '.join(LEARNERS)}")
    return LEARNERS[name]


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
    return learner_kind(kind).create(catalog, config, rng, prior)


def _kind_of(document: str, source: str) -> LearnerKind:
    try:
        stored = json.loads(document).get("format")
    except (json.JSONDecodeError, AttributeError):
        raise DataFileError(source, "not a stored decision model") from None
    for kind in LEARNERS.values():
        if kind.format == stored:
            return kind
    raise DataFileError(source, f"unknown model format {stored!r}")


def load_model(
    document: str, catalog: Catalog, config: QLearningConfig, rng: np.random.Generator, source: str = "<model>"
) -> DecisionModel:
    """A model restored from its stored document (a Q-table JSON or a learner state).

    Raises:
        DataFileError: If no registered kind reads the document, or it belongs to another catalog.
    """
    return _kind_of(document, source).restore(document, catalog, config, rng, source)


def stored_table(document: str, catalog: Catalog, source: str = "<model>") -> QTable:
    """A stored document's Q-table-like view, whatever its kind (for the API, the console and exports).

    Raises:
        DataFileError: As :func:`load_model`.
    """
    kind = _kind_of(document, source)
    if kind.table is not None:
        return kind.table(document, catalog, source)
    return values_table(kind.restore(document, catalog, get_preset("online"), np.random.default_rng(0), source))


@dataclass(frozen=True)
class ModelDocument:
    """A model as the memory stores it: its kind, catalog name and JSON document."""

    kind: str
    catalog: str
    document: str


def encode_model(model: DecisionModel | QTable) -> ModelDocument:
    """A decision model (or a bare Q-table, which is a ``paper_q`` model's state) as the memory stores it."""
    if isinstance(model, QTable):
        return ModelDocument(PaperQModel.kind, model.catalog, model.to_json())
    return ModelDocument(model.kind, model.catalog.name, model.to_document())


def _restore_paper_q(
    document: str, catalog: Catalog, config: QLearningConfig, rng: np.random.Generator, source: str
) -> DecisionModel:
    model = PaperQModel(catalog, config, rng)
    model.agent.q = _paper_q_table(document, catalog, source).values.copy()
    return model


def _paper_q_table(document: str, catalog: Catalog, source: str) -> QTable:
    table = QTable.from_json(document, source)
    table.check_catalog(catalog, source)
    return table


register(
    LearnerKind(
        "paper_q",
        QTABLE_FORMAT,
        create=lambda catalog, config, rng, prior: PaperQModel(catalog, config, rng),
        restore=_restore_paper_q,
        table=_paper_q_table,  # the stored table itself, with its hyperparameters
    )
)
register(
    LearnerKind(
        "bayes",
        LEARNER_FORMAT,
        create=lambda catalog, config, rng, prior: BayesModel(BayesianLearner(catalog, prior)),
        restore=lambda document, catalog, config, rng, source: BayesModel(
            BayesianLearner.from_json(document, catalog, source)
        ),
    )
)
KINDS = tuple(LEARNERS)
"""The names of the built-in kinds (a learner registered later is in :data:`LEARNERS`)."""


def values_table(model: DecisionModel) -> QTable:
    """The model's Q-table-like view as a :class:`QTable` (for the API, the console and exports)."""
    return QTable.from_array(model.catalog, model.values(), hyperparameters={"learner": model.kind})
