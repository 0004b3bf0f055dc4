"""The personalisation benchmark (fixed protocol, so results compare across versions).

Population: catalog ``simulation``; each user's preferred behavior per emotion is Fig. 9's with probability 0.6,
else one of the other six uniformly. A proposal of the preferred behavior is accepted with probability 0.9, any
other with 0.3; a declined one executes nothing and the emotion stays. An executed preferred behavior makes the
user happy with probability 0.8, else the emotion stays; an executed other behavior turns a happy user neutral
with probability 0.5, and otherwise leaves a non-happy emotion unchanged with probability 0.6, else moves it to
one of anger, neutral, sadness, surprise uniformly. After happiness the next interaction starts from a uniformly
random emotion. Each user gets a fixed number of proposals (60).

Learners: ``random`` (the paper's control), ``paper_q`` (Algorithm 2 online, preset ``paper``), ``bayes`` (the
personalised learner without a prior) and ``bayes_prior`` (with a population prior fitted, for each user, only on
the logged interactions of users in other folds, as a service would have logged them). For reference,
``bayes_oracle`` is the same learner *told* the protocol's likelihoods and population frequencies: the ceiling of
this model, not a learner anyone could deploy.

The service's rule that a declined behavior is not proposed again at once is not part of this protocol: the
learners choose freely (with the rule, every decline of the preferred behavior forces one other proposal).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from hredm.catalogs import Catalog, load_catalog
from hredm.decision.paper import paper_best
from hredm.decision.personal import (
    OUTCOMES,
    BayesianLearner,
    Likelihoods,
    PopulationPrior,
    fit_prior,
    outcome_index,
)
from hredm.decision.qlearning import QLearningAgent, get_preset
from hredm.decision.rewards import PAPER_REWARD
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError

P_MODE, ACCEPT_PREFERRED, ACCEPT_OTHER, HAPPY_PREFERRED, HAPPY_TO_NEUTRAL, STAY_OTHER = 0.6, 0.9, 0.3, 0.8, 0.5, 0.6
LEARNERS = ("random", "paper_q", "bayes", "bayes_prior", "bayes_oracle")
FOLDS = 5
_MOVES = (Emotion.ANGER, Emotion.NEUTRAL, Emotion.SADNESS, Emotion.SURPRISE)


class Learner(Protocol):
    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: set[int] | None = None) -> int: ...

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> None: ...


class RandomLearner:
    def __init__(self, catalog: Catalog) -> None:
        self.n = len(catalog)

    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: set[int] | None = None) -> int:
        return int(rng.integers(self.n))

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> None:
        pass


class PaperQLearner:
    """Algorithm 2 run online with the paper's preset; a decline is learned as "the emotion stayed"."""

    def __init__(self, catalog: Catalog, rng: np.random.Generator) -> None:
        self.agent = QLearningAgent(len(EMOTIONS), len(catalog), get_preset("paper"), rng)

    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: set[int] | None = None) -> int:
        return self.agent.act(int(emotion))

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> None:
        nxt = after if (accepted and after is not None) else emotion
        self.agent.update(int(emotion), action, PAPER_REWARD(nxt), int(nxt), nxt is GOAL)


def population_preferences(catalog: Catalog, seed: int) -> np.ndarray:
    """One user's preferred behavior index per emotion (the protocol's population)."""
    rng = np.random.default_rng(seed)
    modes = {e: catalog.index(b) for e, (b, _) in paper_best(catalog.name).items()}
    preferred = np.empty(len(EMOTIONS), dtype=int)
    for e in EMOTIONS:
        if rng.random() < P_MODE:
            preferred[e] = modes[e]
        else:
            others = [b for b in range(len(catalog)) if b != modes[e]]
            preferred[e] = others[int(rng.integers(len(others)))]
    return preferred


@dataclass
class UserRun:
    """One user's proposals: which were not preferred, which declined, the rewards, and the log as counts."""

    nonpreferred: np.ndarray
    declined: np.ndarray
    rewards: np.ndarray
    counts: np.ndarray


def simulate_user(learner: Learner, preferred: np.ndarray, proposals: int, rng: np.random.Generator) -> UserRun:
    """Play the protocol for one user and one learner."""
    n = 7  # the protocol's catalog, `simulation`
    nonpreferred, declined = np.zeros(proposals, bool), np.zeros(proposals, bool)
    rewards = np.zeros(proposals)
    counts = np.zeros((len(EMOTIONS), n, len(OUTCOMES)))
    emotion = Emotion(int(rng.integers(len(EMOTIONS))))
    for t in range(proposals):
        action = learner.choose(emotion, rng)
        is_preferred = action == preferred[emotion]
        nonpreferred[t] = not is_preferred
        accepted = rng.random() < (ACCEPT_PREFERRED if is_preferred else ACCEPT_OTHER)
        after: Emotion = emotion
        if not accepted:
            declined[t] = True
        else:
            if is_preferred:
                after = GOAL if rng.random() < HAPPY_PREFERRED else emotion
            elif emotion is GOAL:
                after = Emotion.NEUTRAL if rng.random() < HAPPY_TO_NEUTRAL else GOAL
            elif rng.random() >= STAY_OTHER:
                after = _MOVES[int(rng.integers(len(_MOVES)))]
        rewards[t] = PAPER_REWARD(after)
        learner.learn(emotion, action, bool(accepted), after if accepted else None)
        for outcome in outcome_index(emotion, bool(accepted), after if accepted else None):
            counts[emotion, action, outcome] += 1
        emotion = Emotion(int(rng.integers(len(EMOTIONS)))) if after is GOAL else after
    return UserRun(nonpreferred, declined, rewards, counts)


@dataclass
class LearnerResult:
    """Averages over users."""

    name: str
    runs: list[UserRun] = field(repr=False)

    def cumulative_nonpreferred(self) -> np.ndarray:
        return np.mean([np.cumsum(r.nonpreferred) for r in self.runs], axis=0)

    def to_dict(self) -> dict[str, float]:
        cumulative = self.cumulative_nonpreferred()
        proposals = len(cumulative)

        def at(k: int) -> float:
            return round(float(cumulative[min(k, proposals) - 1]), 2)

        late = slice(min(40, proposals - 1), min(60, proposals))
        return {
            "nonpreferred_at_20": at(20),
            "nonpreferred_at_40": at(40),
            "nonpreferred_at_60": at(60),
            "late_rate": round(float(np.mean([r.nonpreferred[late].mean() for r in self.runs])), 4),
            "declines": round(float(np.mean([r.declined.sum() for r in self.runs])), 2),
            "mean_reward": round(float(np.mean([r.rewards.mean() for r in self.runs])), 4),
        }


def run_benchmark(
    users: int = 500, proposals: int = 60, seed: int = 0, progress: Callable[[str], None] | None = None
) -> dict[str, LearnerResult]:
    """Every learner on the same users (seeds ``seed`` … ``seed + users - 1``) and the same random streams."""
    if users < FOLDS:
        raise ConfigError(f"--users must be at least {FOLDS} (the prior is fitted on other folds), got {users}")
    if proposals < 1:
        raise ConfigError(f"--proposals must be at least 1, got {proposals}")
    catalog = load_catalog("simulation")
    population = [population_preferences(catalog, seed + i) for i in range(users)]

    def stream(i: int) -> np.random.Generator:
        return np.random.default_rng([seed + i, 7])  # the same interaction randomness for every learner

    factories: dict[str, Callable[[int], Learner]] = {
        "random": lambda i: RandomLearner(catalog),
        "paper_q": lambda i: PaperQLearner(catalog, np.random.default_rng([seed + i, 11])),
        "bayes": lambda i: BayesianLearner(catalog),
    }
    results: dict[str, LearnerResult] = {}
    for name, make in factories.items():
        if progress:
            progress(name)
        results[name] = LearnerResult(
            name, [simulate_user(make(i), population[i], proposals, stream(i)) for i in range(users)]
        )
    # The prior of a user comes only from the logs of users in other folds (the no-prior learner's interactions,
    # as a service would have logged them): never their own, never anyone's true preferences.
    if progress:
        progress("bayes_prior")
    logs = np.stack([r.counts for r in results["bayes"].runs])
    priors, folds = fold_priors(catalog, logs)
    results["bayes_prior"] = LearnerResult(
        "bayes_prior",
        [
            simulate_user(BayesianLearner(catalog, priors[folds[i]]), population[i], proposals, stream(i))
            for i in range(users)
        ],
    )
    # For reference only: the same learner *told* the protocol (its true likelihoods and population frequencies).
    oracle = oracle_prior(catalog)
    results["bayes_oracle"] = LearnerResult(
        "bayes_oracle",
        [simulate_user(BayesianLearner(catalog, oracle), population[i], proposals, stream(i)) for i in range(users)],
    )
    return results


def fold_priors(catalog: Catalog, logs: np.ndarray) -> tuple[list[PopulationPrior], np.ndarray]:
    """One prior per fold, each fitted on the logs ``[user, ...]`` of the users of the *other* folds; and the
    fold of each user (``user % FOLDS``)."""
    folds = np.arange(len(logs)) % FOLDS
    return [fit_prior(catalog, logs[folds != f]) for f in range(FOLDS)], folds


def oracle_prior(catalog: Catalog) -> PopulationPrior:
    """The protocol's truth as a prior (a reference the real learners are never given)."""
    preference = np.full((len(EMOTIONS), len(catalog)), (1 - P_MODE) / (len(catalog) - 1))
    for e, (behavior, _) in paper_best(catalog.name).items():
        preference[e, catalog.index(behavior)] = P_MODE
    truth = Likelihoods(ACCEPT_PREFERRED, ACCEPT_OTHER, HAPPY_PREFERRED, 0.01, 0.99, 1 - HAPPY_TO_NEUTRAL)
    return PopulationPrior(catalog.name, catalog.ids, preference, truth)


def report(results: dict[str, LearnerResult]) -> dict[str, dict[str, Any]]:
    return {name: result.to_dict() for name, result in results.items()}
