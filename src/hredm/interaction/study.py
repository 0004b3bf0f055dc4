"""The paper's satisfaction study (Section IV.D, Figs. 15-17), with simulated volunteers.

Ten volunteers, blinded, each experience two decision models in the simulated house: HREDM (the Q-table of the
offline training, Section IV.C(1), learning on online with the paper's preset) and random decision-making (a
behavior drawn uniformly, whatever the emotion). hredm adds a third condition, its personalised learner with a
population prior (``bayes``, docs/personalisation.md). Each volunteer makes expressions at will: every episode
starts from a random emotion and lasts until they are happy (at most ``max_proposals`` proposals), through the
whole loop: propose, answer, execute in the house, observe, learn.

Volunteers differ, as the paper stresses ("the willingness tendency of different users under the same emotion
varies greatly"): each prefers Fig. 9's behavior for an emotion with probability 0.6 and another one otherwise.

Satisfaction is a model, not a person: the paper's dissatisfied volunteer complained that "the interaction process
took a long time before the desired behavior was decided", so a volunteer's 5-point rating here is set by the mean
number of proposals per episode until they were happy (:data:`SATISFACTION_BANDS`). The figures say how the
decision models compare under that assumption, not what people would answer.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hredm.catalogs import Catalog, load_catalog
from hredm.decision.benchmark import population_preferences, simulate_user
from hredm.decision.models import BayesModel, DecisionModel, PaperQModel, RandomModel
from hredm.decision.personal import BayesianLearner, PopulationPrior, fit_prior
from hredm.decision.qlearning import get_preset
from hredm.decision.runs import train_qtable
from hredm.decision.users import UserModel, get_user
from hredm.emotions import EMOTIONS, GOAL
from hredm.execution.house import load_house
from hredm.execution.speech import LogSpeaker
from hredm.interaction.channels import SimulatedUser
from hredm.interaction.engine import InteractionEngine, LoopConfig
from hredm.interaction.robots import HouseRobot
from hredm.memory.store import Memory

SATISFACTION_BANDS = ((1.5, 5), (2.5, 4), (4.0, 3), (6.0, 2))
"""(mean proposals per episode up to which, rating): at most 1.5 → 5 "very satisfied", ... more than 6 → 1."""
CONDITIONS = ("hredm", "random", "bayes")


def rate(mean_proposals: float) -> int:
    """The 5-point satisfaction for a mean number of proposals per episode until happiness."""
    for limit, score in SATISFACTION_BANDS:
        if mean_proposals <= limit:
            return score
    return 1


@dataclass
class Volunteer:
    """One volunteer's experience of each condition."""

    index: int
    order: tuple[str, ...]
    proposals: dict[str, list[int]] = field(default_factory=dict)  # per condition, proposals of each episode
    reached: dict[str, int] = field(default_factory=dict)  # per condition, episodes that ended happy

    def mean(self, condition: str) -> float:
        return float(np.mean(self.proposals[condition]))

    def score(self, condition: str) -> int:
        return rate(self.mean(condition))


@dataclass
class StudyResult:
    volunteers: list[Volunteer]
    conditions: tuple[str, ...]

    def mean_score(self, condition: str) -> float:
        return float(np.mean([v.score(condition) for v in self.volunteers]))

    def to_dict(self) -> dict[str, Any]:
        return {
            "conditions": list(self.conditions),
            "mean_score": {c: round(self.mean_score(c), 2) for c in self.conditions},
            "mean_proposals": {
                c: round(float(np.mean([v.mean(c) for v in self.volunteers])), 2) for c in self.conditions
            },
            "volunteers": [
                {
                    "volunteer": v.index + 1,
                    "order": list(v.order),
                    **{
                        c: {"score": v.score(c), "mean_proposals": round(v.mean(c), 2), "episodes_happy": v.reached[c]}
                        for c in self.conditions
                    },
                }
                for v in self.volunteers
            ],
        }


def volunteer_model(catalog: Catalog, seed: int) -> UserModel:
    """A volunteer: the population's individual preferences on the dynamics of the paper's simulated user."""
    preferred = population_preferences(catalog, seed)
    base = get_user("paper-sim")
    user = base.with_preferences({e: (catalog.ids[preferred[e]],) for e in EMOTIONS}, f"volunteer-{seed}")
    return dataclasses.replace(user, p_stay_other=0.6, p_keep_happy_other=0.5)


def population_prior(catalog: Catalog, seed: int, users: int = 300) -> PopulationPrior:
    """The personalised learner's prior: other people's logs (simulated users not among the volunteers)."""
    rng = np.random.default_rng([seed, 99])
    logs = np.stack(
        [
            simulate_user(BayesianLearner(catalog), population_preferences(catalog, 100_000 + i), 60, rng).counts
            for i in range(users)
        ]
    )
    return fit_prior(catalog, logs)


def run_study(
    volunteers: int = 10, episodes: int = 5, max_proposals: int = 20, seed: int = 0, prior_users: int = 300
) -> StudyResult:
    """Every volunteer through every condition, in a random order (they are not told which is which)."""
    catalog, house = load_catalog("simulation"), load_house()
    paper_table, _ = train_qtable(catalog, get_user("paper-sim"), get_preset("paper"), seed)
    prior = population_prior(catalog, seed, prior_users)
    results = []
    with tempfile.TemporaryDirectory(prefix="hredm-study-") as folder:
        memory = Memory(Path(folder) / "study.db")
        for v in range(volunteers):
            order_rng = np.random.default_rng([seed, v])
            volunteer = Volunteer(v, tuple(str(c) for c in order_rng.permutation(CONDITIONS)))
            for condition in volunteer.order:
                model: DecisionModel
                if condition == "hredm":
                    paper = PaperQModel(catalog, get_preset("paper"), np.random.default_rng([seed, v, 1]))
                    paper.agent.q = paper_table.values.copy()
                    model = paper
                elif condition == "random":
                    model = RandomModel(catalog)
                else:
                    model = BayesModel(BayesianLearner(catalog, prior))
                volunteer.proposals[condition], volunteer.reached[condition] = _session(
                    memory,
                    catalog,
                    house,
                    volunteer_model(catalog, seed * 1000 + v),
                    model,
                    episodes,
                    max_proposals,
                    np.random.default_rng([seed, v, 2]),
                )
            results.append(volunteer)
        memory.close()
    return StudyResult(results, CONDITIONS)


def _session(
    memory: Memory,
    catalog: Catalog,
    house: Any,
    user: UserModel,
    model: DecisionModel,
    episodes: int,
    max_proposals: int,
    rng: np.random.Generator,
) -> tuple[list[int], int]:
    person = memory.create_user(user.name)
    channel = SimulatedUser(user, catalog, rng)
    speaker = LogSpeaker()
    engine = InteractionEngine(
        memory,
        person.id,
        catalog,
        channel,
        HouseRobot(house, catalog, speaker),
        speaker,
        config=LoopConfig(preset="paper"),
        rng=rng,
        model=model,
    )
    counts, reached = [], 0
    try:
        for _ in range(episodes):
            records = engine.run(max_proposals, until_happy=True)
            counts.append(len(records))
            reached += bool(records) and records[-1].emotion_after == GOAL.label
    finally:
        engine.close()
    return counts, reached
