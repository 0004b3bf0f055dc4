"""A personalised learner: which behavior does *this* user prefer in each emotion? (beyond the paper)

The model. For each emotion ``e`` the user has one preferred behavior ``k_e`` (unknown). Every proposal is
evidence about it through two signals the paper's loop already gives: the spoken yes/no, and, when executed, the
emotion after. Its likelihoods depend only on whether the proposed behavior is the preferred one
(:class:`Likelihoods`): a preferred behavior is accepted with probability ``accept_preferred`` and makes a
non-happy user happy with ``happy_preferred``; any other with ``accept_other`` and ``happy_other``; from happiness,
a preferred one keeps the user happy with ``keep_preferred``, another with ``keep_other``. With a prior ``π_e``
over ``k_e``, the posterior is ``w_e(k) ∝ π_e(k) · Π_obs L(obs | k)``, which needs only per (emotion, behavior)
counts of the six outcomes (:data:`OUTCOMES`).

Choosing: the behavior most probably preferred, ``argmax_k w_e(k)`` (ties at random). Each proposal is itself the
most informative test of the leading hypothesis, so greedy choice explores where it matters; Thompson sampling is
available and measured worse (docs/personalisation.md).

Parameters come from data, never from the simulator. Without a population prior, ``π_e`` is uniform and the
likelihoods start at a weak default (:data:`DEFAULT_LIKELIHOODS`, only "a preferred behavior is accepted and
helps more often than another") and are re-estimated by EM from the user's own interactions. With a
population prior (:class:`PopulationPrior`), ``π_e`` and the likelihoods are fitted by EM on *other* users'
interaction logs (:func:`fit_prior`), without ever seeing their true preferences. ``forgetting`` < 1 discounts
old evidence so that changing preferences are followed.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from hredm.catalogs import Catalog
from hredm.decision.rewards import PAPER_REWARD, RewardConfig
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError, DataFileError
from hredm.files import atomic_write_text

OUTCOMES = ("accepted", "declined", "happy", "not_happy", "kept_happy", "left_happy")
"""Counted per (emotion, behavior): the answer, then for an executed behavior the emotion after (from a non-happy
emotion: happy or not; from happiness: kept or left)."""
ACCEPTED, DECLINED, HAPPY, NOT_HAPPY, KEPT, LEFT = range(6)
PRIOR_FORMAT, LEARNER_FORMAT, VERSION = "hredm.prior", "hredm.bayes", 1


@dataclass(frozen=True)
class Likelihoods:
    """Probabilities of each signal for the preferred behavior and for any other one."""

    accept_preferred: float
    accept_other: float
    happy_preferred: float
    happy_other: float
    keep_preferred: float
    keep_other: float

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not 0.0 < value < 1.0:
                raise ConfigError(f"likelihood {name} must be strictly between 0 and 1, got {value}")

    def log_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """Log-likelihood of each outcome (:data:`OUTCOMES` order) for the preferred behavior and for another."""
        p = np.array(
            [
                self.accept_preferred,
                1 - self.accept_preferred,
                self.happy_preferred,
                1 - self.happy_preferred,
                self.keep_preferred,
                1 - self.keep_preferred,
            ]
        )
        o = np.array(
            [
                self.accept_other,
                1 - self.accept_other,
                self.happy_other,
                1 - self.happy_other,
                self.keep_other,
                1 - self.keep_other,
            ]
        )
        return np.log(p), np.log(o)


DEFAULT_LIKELIHOODS = Likelihoods(0.75, 0.35, 0.6, 0.1, 0.9, 0.6)
"""The no-prior start: only the direction is assumed (preferred beats other on every signal), weakly."""


def posterior(counts: np.ndarray, preference: np.ndarray, likelihoods: Likelihoods) -> np.ndarray:
    """``w[..., e, k]``: probability that ``k`` is the preferred behavior in ``e``, from counts ``[..., e, b, 6]``."""
    log_p, log_o = likelihoods.log_tables()
    # Only the proposed behavior's own counts differ between hypotheses: log L(k) = const + counts[k]·(log_p - log_o).
    score = np.log(np.clip(preference, 1e-12, None)) + counts @ (log_p - log_o)
    score -= score.max(axis=-1, keepdims=True)
    weights = np.exp(score)
    return weights / weights.sum(axis=-1, keepdims=True)


def estimate_likelihoods(counts: np.ndarray, weights: np.ndarray, pseudo: Likelihoods, strength: float) -> Likelihoods:
    """The M-step: rates of each signal for preferred and other behaviors, weighted by ``weights`` (same shape as
    ``counts[..., 0]``), with ``strength`` pseudo-observations of ``pseudo`` per rate."""
    preferred = (counts * weights[..., None]).reshape(-1, 6).sum(axis=0)
    other = (counts * (1 - weights[..., None])).reshape(-1, 6).sum(axis=0)

    def rate(table: np.ndarray, yes: int, no: int, start: float) -> float:
        value = (table[yes] + strength * start) / (table[yes] + table[no] + strength)
        return float(np.clip(value, 0.01, 0.99))

    return Likelihoods(
        rate(preferred, ACCEPTED, DECLINED, pseudo.accept_preferred),
        rate(other, ACCEPTED, DECLINED, pseudo.accept_other),
        rate(preferred, HAPPY, NOT_HAPPY, pseudo.happy_preferred),
        rate(other, HAPPY, NOT_HAPPY, pseudo.happy_other),
        rate(preferred, KEPT, LEFT, pseudo.keep_preferred),
        rate(other, KEPT, LEFT, pseudo.keep_other),
    )


def outcome_index(emotion: Emotion, accepted: bool, after: Emotion | None) -> list[int]:
    """The outcomes one proposal adds to the counts of its (emotion, behavior)."""
    if not accepted:
        return [DECLINED]
    if after is None:  # executed, but the emotion after was not seen: the answer alone is evidence
        return [ACCEPTED]
    if emotion is GOAL:
        return [ACCEPTED, KEPT if after is GOAL else LEFT]
    return [ACCEPTED, HAPPY if after is GOAL else NOT_HAPPY]


@dataclass
class PopulationPrior:
    """What other users taught: ``preference[e, b]`` (how often ``b`` is preferred in ``e``) and the likelihoods."""

    catalog: str
    behaviors: tuple[str, ...]
    preference: np.ndarray
    likelihoods: Likelihoods
    users: int = 0
    interactions: int = 0
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))

    def check_catalog(self, catalog: Catalog, source: str | Path = "<prior>") -> None:
        if self.catalog != catalog.name or self.behaviors != catalog.ids:
            raise DataFileError(
                source,
                f"prior of catalog {self.catalog!r} {list(self.behaviors)} does not fit"
                f" catalog {catalog.name!r} {list(catalog.ids)}",
            )

    def to_json(self) -> str:
        return (
            json.dumps(
                {
                    "format": PRIOR_FORMAT,
                    "version": VERSION,
                    "catalog": self.catalog,
                    "behaviors": list(self.behaviors),
                    "emotions": [e.label for e in EMOTIONS],
                    "preference": self.preference.round(6).tolist(),
                    "likelihoods": asdict(self.likelihoods),
                    "users": self.users,
                    "interactions": self.interactions,
                    "created": self.created,
                },
                indent=2,
            )
            + "\n"
        )

    def save(self, path: str | Path) -> Path:
        return atomic_write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> PopulationPrior:
        """Read and validate a prior file.

        Raises:
            DataFileError: If it is missing, not JSON, of another format, or inconsistent.
        """
        path = Path(path)
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise DataFileError(path, "prior file not found") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise DataFileError(path, f"not a readable prior JSON file ({exc})") from exc
        return cls.from_document(document, path)

    @classmethod
    def from_document(cls, document: Any, path: str | Path = "<prior>") -> PopulationPrior:
        if not isinstance(document, dict) or document.get("format") != PRIOR_FORMAT:
            raise DataFileError(path, f"field 'format': expected {PRIOR_FORMAT!r}")
        if document.get("version") != VERSION:
            raise DataFileError(path, f"field 'version': expected {VERSION}, got {document.get('version')!r}")
        behaviors = document.get("behaviors")
        if not isinstance(behaviors, list) or len(behaviors) < 2 or not all(isinstance(b, str) for b in behaviors):
            raise DataFileError(path, "field 'behaviors': expected a list of at least 2 behavior ids")
        try:
            preference = np.array(document.get("preference"), dtype=float)
            likelihoods = Likelihoods(**document["likelihoods"])
        except (TypeError, ValueError, KeyError) as exc:
            raise DataFileError(path, f"fields 'preference' and 'likelihoods': {exc}") from None
        except ConfigError as exc:
            raise DataFileError(path, f"field 'likelihoods': {exc}") from None
        if preference.shape != (len(EMOTIONS), len(behaviors)):
            raise DataFileError(
                path, f"field 'preference': expected shape {len(EMOTIONS)}x{len(behaviors)}, got {preference.shape}"
            )
        if (preference < 0).any() or not np.allclose(preference.sum(axis=1), 1.0, atol=1e-3):
            raise DataFileError(path, "field 'preference': every row must be probabilities summing to 1")
        return cls(
            str(document.get("catalog", "")),
            tuple(behaviors),
            preference,
            likelihoods,
            int(document.get("users", 0)),
            int(document.get("interactions", 0)),
            str(document.get("created", "")),
        )


def fit_prior(
    catalog: Catalog,
    counts_by_user: np.ndarray,
    iterations: int = 100,
    smoothing: float = 1.0,
) -> PopulationPrior:
    """Fit the population prior by EM on other users' counts ``[user, emotion, behavior, 6]``.

    Each user's preferred behavior per emotion is latent: the E-step weighs hypotheses by the current prior and
    likelihoods, the M-step re-estimates the preference frequencies (``smoothing`` pseudo-users spread evenly)
    and the likelihoods. No true preference is ever used.

    Raises:
        ConfigError: If there is no interaction to fit on.
    """
    counts = np.asarray(counts_by_user, dtype=float)
    if counts.ndim != 4 or counts.shape[1:] != (len(EMOTIONS), len(catalog), len(OUTCOMES)):
        raise ConfigError(f"counts must have shape users x 5 x {len(catalog)} x 6, got {counts.shape}")
    total = int(counts[..., [ACCEPTED, DECLINED]].sum())
    if total == 0:
        raise ConfigError("no interactions to fit a population prior on")
    preference = np.full((len(EMOTIONS), len(catalog)), 1.0 / len(catalog))
    likelihoods = DEFAULT_LIKELIHOODS
    seen = counts[..., [ACCEPTED, DECLINED]].sum(axis=(-1, -2)) > 0  # [user, emotion]: any evidence at all
    for _ in range(iterations):
        weights = posterior(counts, preference, likelihoods)  # [user, e, k]
        mass = (weights * seen[..., None]).sum(axis=0) + smoothing / len(catalog)
        preference = mass / mass.sum(axis=1, keepdims=True)
        likelihoods = estimate_likelihoods(counts, weights, DEFAULT_LIKELIHOODS, strength=1.0)
    return PopulationPrior(
        catalog.name, catalog.ids, preference, likelihoods, users=int(seen.any(axis=1).sum()), interactions=total
    )


class BayesianLearner:
    """The personalised decision model of one user (see the module's description).

    Args:
        catalog: The behaviors.
        prior: A population prior; ``None`` for the no-prior learner.
        forgetting: Each new observation first multiplies the old counts of its emotion by this (1: remember all).
        refit_every: Re-estimate the likelihoods from the user's own counts (EM) after this many proposals; only
            without a prior (a prior's likelihoods come from many users and are kept).
        strength: Pseudo-observations of the starting likelihoods in that re-estimation.
        reward: Eq. (5), for the expected-value view.
        thompson: Choose by Thompson sampling instead of the most probable behavior (more exploration: measured
            worse on the benchmark, kept for comparison).
    """

    kind = "bayes"

    def __init__(
        self,
        catalog: Catalog,
        prior: PopulationPrior | None = None,
        forgetting: float = 1.0,
        refit_every: int = 1,
        strength: float = 8.0,
        reward: RewardConfig = PAPER_REWARD,
        thompson: bool = False,
    ) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise ConfigError(f"forgetting must be in (0, 1], got {forgetting}")
        if prior is not None:
            prior.check_catalog(catalog)
        self.catalog, self.prior, self.forgetting = catalog, prior, forgetting
        self.refit_every, self.strength, self.reward, self.thompson = refit_every, strength, reward, thompson
        n = len(catalog)
        self.preference = prior.preference.copy() if prior else np.full((len(EMOTIONS), n), 1.0 / n)
        self.likelihoods = prior.likelihoods if prior else DEFAULT_LIKELIHOODS
        self.counts = np.zeros((len(EMOTIONS), n, len(OUTCOMES)))
        self.proposals = 0

    def beliefs(self, emotion: Emotion | None = None) -> np.ndarray:
        """Posterior over the preferred behavior: ``[e, k]``, or ``[k]`` for one emotion."""
        weights = posterior(self.counts, self.preference, self.likelihoods)
        return weights if emotion is None else weights[Emotion(emotion)]

    def choose(self, emotion: Emotion, rng: np.random.Generator, excluded: set[int] | None = None) -> int:
        """The behavior most probably preferred (ties at random), never one in ``excluded``; with
        ``thompson``, one drawn from the posterior instead."""
        weights = self.beliefs(emotion).copy()
        if excluded and len(excluded) < len(weights):
            weights[list(excluded)] = 0.0
        weights /= weights.sum()
        if self.thompson:
            return int(rng.choice(len(weights), p=weights))
        best = np.flatnonzero(weights >= weights.max() - 1e-12)
        return int(best[rng.integers(len(best))])

    def learn(self, emotion: Emotion, action: int, accepted: bool, after: Emotion | None) -> None:
        """Add one proposal's evidence (the answer and, when executed and seen, the emotion after)."""
        emotion = Emotion(emotion)
        if self.forgetting < 1.0:
            self.counts[emotion] *= self.forgetting
        for outcome in outcome_index(emotion, accepted, after):
            self.counts[emotion, action, outcome] += 1
        self.proposals += 1
        if self.prior is None and self.refit_every and self.proposals % self.refit_every == 0:
            for _ in range(3):
                weights = self.beliefs()
                self.likelihoods = estimate_likelihoods(self.counts, weights, DEFAULT_LIKELIHOODS, self.strength)

    def values(self) -> np.ndarray:
        """Expected eq. (5) reward of proposing each behavior in each emotion ``[e, b]`` (the heatmap's view)."""
        t = self.likelihoods
        weights = self.beliefs()
        out = np.zeros_like(weights)
        for e in EMOTIONS:
            stay = self.reward(e)
            if e is GOAL:
                helped_p, helped_o, bad = t.keep_preferred, t.keep_other, self.reward(Emotion.NEUTRAL)
            else:
                helped_p, helped_o, bad = t.happy_preferred, t.happy_other, stay
            good = self.reward(GOAL)
            value_p = t.accept_preferred * (helped_p * good + (1 - helped_p) * bad) + (1 - t.accept_preferred) * stay
            value_o = t.accept_other * (helped_o * good + (1 - helped_o) * bad) + (1 - t.accept_other) * stay
            out[e] = weights[e] * value_p + (1 - weights[e]) * value_o
        return out

    def to_json(self) -> str:
        return json.dumps(
            {
                "format": LEARNER_FORMAT,
                "version": VERSION,
                "catalog": self.catalog.name,
                "behaviors": list(self.catalog.ids),
                "counts": self.counts.round(6).tolist(),
                "preference": self.preference.round(6).tolist(),
                "likelihoods": asdict(self.likelihoods),
                "proposals": self.proposals,
                "forgetting": self.forgetting,
                "has_prior": self.prior is not None,
            }
        )

    @classmethod
    def from_json(cls, text: str, catalog: Catalog, source: str | Path = "<learner>") -> BayesianLearner:
        """Restore a learner saved with :meth:`to_json`.

        Raises:
            DataFileError: If the text is no such learner or belongs to other behaviors.
        """
        try:
            document = json.loads(text)
            if document.get("format") != LEARNER_FORMAT or document.get("version") != VERSION:
                raise DataFileError(source, f"expected a {LEARNER_FORMAT!r} version {VERSION} document")
            if document["behaviors"] != list(catalog.ids):
                raise DataFileError(source, f"learner of {document['behaviors']} does not fit {list(catalog.ids)}")
            prior = None
            if document.get("has_prior"):
                prior = PopulationPrior(
                    catalog.name,
                    catalog.ids,
                    np.array(document["preference"], dtype=float),
                    Likelihoods(**document["likelihoods"]),
                )
            learner = cls(catalog, prior, float(document.get("forgetting", 1.0)))
            learner.counts = np.array(document["counts"], dtype=float).reshape(learner.counts.shape)
            learner.preference = np.array(document["preference"], dtype=float).reshape(learner.preference.shape)
            learner.likelihoods = Likelihoods(**document["likelihoods"])
            learner.proposals = int(document.get("proposals", 0))
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise DataFileError(source, f"not a valid learner state ({exc})") from None
        return learner


def counts_from_log(interactions: Iterable[Any], catalog: Catalog) -> np.ndarray:
    """Per-user outcome counts ``[user, emotion, behavior, 6]`` from logged interactions (objects or rows with
    ``user_id``, ``emotion_before``, ``behavior``, ``accepted``, ``emotion_after``). Interactions of behaviors the
    catalog does not have are skipped."""
    users: dict[str, np.ndarray] = {}
    for record in interactions:
        if record.behavior not in catalog.ids:
            continue
        table = users.setdefault(record.user_id, np.zeros((len(EMOTIONS), len(catalog), len(OUTCOMES))))
        emotion = Emotion.parse(record.emotion_before)
        after = Emotion.parse(record.emotion_after) if record.emotion_after else None
        for outcome in outcome_index(emotion, bool(record.accepted), after if record.accepted else None):
            table[emotion, catalog.index(record.behavior), outcome] += 1
    if not users:
        return np.zeros((0, len(EMOTIONS), len(catalog), len(OUTCOMES)))
    return np.stack(list(users.values()))
