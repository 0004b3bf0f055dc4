"""Simulated users: how a person's emotion responds to each behavior, and whether they accept a proposal.

The model (documented in docs/decision.md) is a Markov chain over the five emotions, one transition matrix per
behavior, built from a few readable parameters:

* ``preferences[e]`` ranks the behaviors the user likes when feeling ``e`` (the first is *the* preferred one).
* A behavior of rank ``k`` (``k < len(p_happy_by_rank)``) makes a user who is not happy happy with probability
  ``p_happy_by_rank[k]``; otherwise the emotion stays.
* Any other behavior leaves the emotion unchanged with probability ``p_stay_other``; otherwise the user moves to
  one of the other non-happy emotions, uniformly. It never makes the user happy.
* A happy user stays happy after a ranked behavior with probability ``p_happy_by_rank[k]`` and after any other
  behavior with probability ``p_keep_happy_other``; otherwise they turn neutral.
* ``transitions[e][b]`` (optional) gives the next-emotion distribution of behavior ``b`` in emotion ``e``
  outright, replacing the rules above for that pair: any chain can be written down.
* A spoken proposal is accepted with probability ``accept_preferred`` for a ranked behavior and
  ``accept_other`` for any other (used by the interaction loop and personalisation, not by Algorithm 2).

Two presets reproduce the paper's users: ``paper-sim`` has Fig. 9's preferences, ``paper-real`` Fig. 12's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hredm.catalogs import Catalog
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError, DataFileError


def _check_probability(name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise ConfigError(f"{name} must be a probability in [0, 1], got {value!r}")


@dataclass(frozen=True)
class UserModel:
    """A simulated user; see the module docstring for the meaning of each parameter.

    Args:
        name: Preset name or a free label.
        catalog: Name of the behavior catalog whose ids ``preferences`` uses.
        preferences: Per emotion, the ranked behavior ids the user likes (first = preferred).
        p_happy_by_rank: Probability that the behavior of each rank makes the user happy.
        p_stay_other: Probability that an unranked behavior leaves a non-happy emotion unchanged.
        p_keep_happy_other: Probability that an unranked behavior keeps a happy user happy.
        accept_preferred: Probability of accepting a proposal of a ranked behavior.
        accept_other: Probability of accepting any other proposal.
        transitions: Explicit next-emotion distributions for some (emotion, behavior) pairs.
    """

    name: str
    catalog: str
    preferences: Mapping[Emotion, tuple[str, ...]]
    p_happy_by_rank: tuple[float, ...] = (0.8,)
    p_stay_other: float = 0.7
    p_keep_happy_other: float = 0.0
    accept_preferred: float = 0.9
    accept_other: float = 0.3
    transitions: Mapping[Emotion, Mapping[str, Mapping[Emotion, float]]] = field(default_factory=dict)
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        missing = [e.label for e in EMOTIONS if not self.preferences.get(e)]
        if missing:
            raise ConfigError(f"user {self.name!r}: no preferred behavior for {', '.join(missing)}")
        if not self.p_happy_by_rank:
            raise ConfigError(f"user {self.name!r}: p_happy_by_rank must name at least one probability")
        for rank, p in enumerate(self.p_happy_by_rank):
            _check_probability(f"p_happy_by_rank[{rank}]", p)
        for name in ("p_stay_other", "p_keep_happy_other", "accept_preferred", "accept_other"):
            _check_probability(name, getattr(self, name))
        for emotion, by_behavior in self.transitions.items():
            for behavior_id, distribution in by_behavior.items():
                where = f"transitions.{Emotion(emotion).label}.{behavior_id}"
                for next_emotion, p in distribution.items():
                    _check_probability(f"{where}.{Emotion(next_emotion).label}", p)
                if abs(sum(distribution.values()) - 1.0) > 1e-6:
                    raise ConfigError(f"{where} must sum to 1, got {sum(distribution.values()):.6g}")

    def preferred(self, emotion: Emotion) -> str:
        """The id of the behavior this user prefers when feeling ``emotion``."""
        return self.preferences[Emotion(emotion)][0]

    def check_catalog(self, catalog: Catalog) -> None:
        """Raise :class:`ConfigError` unless every behavior id the user names is a behavior of ``catalog``."""
        if catalog.name != self.catalog:
            raise ConfigError(f"user {self.name!r} is defined for catalog {self.catalog!r}, not {catalog.name!r}")
        named = [(e, b) for e, ranked in self.preferences.items() for b in ranked]
        named += [(e, b) for e, by_behavior in self.transitions.items() for b in by_behavior]
        for emotion, behavior_id in named:
            if behavior_id not in catalog.ids:
                raise ConfigError(
                    f"user {self.name!r}: behavior {behavior_id!r} named for {emotion.label} "
                    f"is not in catalog {catalog.name!r}"
                )

    def rank(self, emotion: Emotion, behavior_id: str) -> int | None:
        """The rank of a behavior among the user's liked ones for ``emotion`` (0 = preferred), or ``None``."""
        ranked = self.preferences[Emotion(emotion)][: len(self.p_happy_by_rank)]
        return ranked.index(behavior_id) if behavior_id in ranked else None

    def transition_matrix(self, catalog: Catalog) -> np.ndarray:
        """``P[s, a, s']``: probability of emotion ``s'`` after behavior ``a`` in emotion ``s``.

        Shape ``(5, len(catalog), 5)``; every ``P[s, a]`` sums to one.
        """
        self.check_catalog(catalog)
        n = len(EMOTIONS)
        matrix = np.zeros((n, len(catalog), n))
        for s in EMOTIONS:
            for a, behavior_id in enumerate(catalog.ids):
                matrix[s, a] = self._next_emotion_distribution(s, behavior_id)
        return matrix

    def acceptance(self, catalog: Catalog) -> np.ndarray:
        """``A[s, a]``: probability the user accepts a spoken proposal of behavior ``a`` in emotion ``s``."""
        self.check_catalog(catalog)
        table = np.full((len(EMOTIONS), len(catalog)), self.accept_other)
        for s in EMOTIONS:
            for a, behavior_id in enumerate(catalog.ids):
                if self.rank(s, behavior_id) is not None:
                    table[s, a] = self.accept_preferred
        return table

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description, stored in Q-table files."""
        return {
            "name": self.name,
            "catalog": self.catalog,
            "preferences": {e.label: list(self.preferences[e]) for e in EMOTIONS},
            "p_happy_by_rank": list(self.p_happy_by_rank),
            "p_stay_other": self.p_stay_other,
            "p_keep_happy_other": self.p_keep_happy_other,
            "accept_preferred": self.accept_preferred,
            "accept_other": self.accept_other,
            "transitions": {
                Emotion(e).label: {b: {Emotion(n).label: p for n, p in d.items()} for b, d in by_behavior.items()}
                for e, by_behavior in self.transitions.items()
            },
        }

    def with_preferences(self, preferences: Mapping[Emotion, tuple[str, ...]], name: str) -> UserModel:
        """A copy with other preferences (for populations of users)."""
        return replace(self, preferences=dict(preferences), name=name)

    def _next_emotion_distribution(self, emotion: Emotion, behavior_id: str) -> np.ndarray:
        dist = np.zeros(len(EMOTIONS))
        explicit = self.transitions.get(emotion, {}).get(behavior_id)
        if explicit is not None:
            for next_emotion, p in explicit.items():
                dist[Emotion(next_emotion)] = p
            return dist
        rank = self.rank(emotion, behavior_id)
        if emotion == GOAL:
            keep = self.p_keep_happy_other if rank is None else self.p_happy_by_rank[rank]
            dist[GOAL] = keep
            dist[Emotion.NEUTRAL] += 1.0 - keep
        elif rank is not None:
            dist[GOAL] = self.p_happy_by_rank[rank]
            dist[emotion] += 1.0 - self.p_happy_by_rank[rank]
        else:
            others = [e for e in EMOTIONS if e not in (GOAL, emotion)]
            dist[emotion] = self.p_stay_other
            dist[others] += (1.0 - self.p_stay_other) / len(others)
        return dist


def _preferences(**by_emotion: str) -> dict[Emotion, tuple[str, ...]]:
    return {Emotion.parse(name): (behavior_id,) for name, behavior_id in by_emotion.items()}


USER_PRESETS: dict[str, UserModel] = {
    "paper-sim": UserModel(
        name="paper-sim",
        catalog="simulation",
        preferences=_preferences(
            anger="cleaning_personal_hygiene",
            happiness="active_social_interaction",
            neutral="eating",
            sadness="psychological_counseling",
            surprise="rehabilitation",
        ),
        description="The simulation user of experiment 2(a): Fig. 9's preferences.",
    ),
    "paper-real": UserModel(
        name="paper-real",
        catalog="real",
        preferences=_preferences(
            anger="staying_away_temporarily",
            happiness="going_out_for_a_walk",
            neutral="eating_snacks",
            sadness="comforting",
            surprise="drinking_water",
        ),
        description="The real-robot user of experiment 2(b): Fig. 12's preferences.",
    ),
}


def get_user(name: str) -> UserModel:
    """A user preset by name.

    Raises:
        ConfigError: If no preset has that name.
    """
    try:
        return USER_PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown user {name!r}; expected one of {', '.join(USER_PRESETS)}") from None


def load_user(name_or_path: str) -> UserModel:
    """A user preset by name, or a user model file (YAML or JSON with the fields of :class:`UserModel`).

    Raises:
        ConfigError: If the name is no preset and no such file exists.
        DataFileError: If the file is malformed; the message names the file and the field.
    """
    if name_or_path in USER_PRESETS:
        return USER_PRESETS[name_or_path]
    path = Path(name_or_path)
    if not path.is_file():
        raise ConfigError(
            f"unknown user {name_or_path!r}; expected one of {', '.join(USER_PRESETS)} or a user model file"
        )
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise DataFileError(path, f"not a readable user model file ({exc})") from exc
    return user_from_dict(data, path)


def user_from_dict(data: Any, path: str | Path = "<user model>") -> UserModel:
    """Build a :class:`UserModel` from :meth:`UserModel.to_dict`'s form, validating every field."""
    if not isinstance(data, dict):
        raise DataFileError(path, "expected a mapping with 'name', 'catalog' and 'preferences'")
    for key in ("name", "catalog"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise DataFileError(path, f"field '{key}': expected a non-empty string")
    raw = data.get("preferences")
    if not isinstance(raw, dict):
        raise DataFileError(path, "field 'preferences': expected a mapping from emotion to behavior ids")
    preferences: dict[Emotion, tuple[str, ...]] = {}
    for key, value in raw.items():
        try:
            emotion = Emotion.parse(str(key))
        except ConfigError as exc:
            raise DataFileError(path, f"field 'preferences': {exc}") from None
        ranked = [value] if isinstance(value, str) else value
        if not isinstance(ranked, list) or not ranked or not all(isinstance(b, str) for b in ranked):
            raise DataFileError(path, f"field 'preferences.{key}': expected a behavior id or a list of them")
        preferences[emotion] = tuple(ranked)
    numbers = {}
    for key in ("p_stay_other", "p_keep_happy_other", "accept_preferred", "accept_other"):
        if key in data:
            if not isinstance(data[key], int | float):
                raise DataFileError(path, f"field '{key}': expected a number, got {data[key]!r}")
            numbers[key] = float(data[key])
    ranks = data.get("p_happy_by_rank", [0.8])
    if not isinstance(ranks, list) or not all(isinstance(p, int | float) for p in ranks):
        raise DataFileError(path, "field 'p_happy_by_rank': expected a list of probabilities")
    transitions = _parse_transitions(path, data.get("transitions") or {})
    try:
        return UserModel(
            name=data["name"],
            transitions=transitions,
            catalog=data["catalog"],
            preferences=preferences,
            p_happy_by_rank=tuple(float(p) for p in ranks),
            **numbers,  # type: ignore[arg-type]
        )
    except ConfigError as exc:
        raise DataFileError(path, str(exc)) from None


def _parse_transitions(path: str | Path, raw: Any) -> dict[Emotion, dict[str, dict[Emotion, float]]]:
    """``{emotion: {behavior_id: {next_emotion: probability}}}`` with emotion names parsed."""
    if not isinstance(raw, dict):
        raise DataFileError(path, "field 'transitions': expected {emotion: {behavior: {next emotion: probability}}}")
    parsed: dict[Emotion, dict[str, dict[Emotion, float]]] = {}
    try:
        for emotion, by_behavior in raw.items():
            if not isinstance(by_behavior, dict):
                raise DataFileError(path, f"field 'transitions.{emotion}': expected a mapping of behaviors")
            parsed[Emotion.parse(str(emotion))] = {}
            for behavior_id, distribution in by_behavior.items():
                where = f"transitions.{emotion}.{behavior_id}"
                if not isinstance(distribution, dict) or not all(
                    isinstance(p, int | float) for p in distribution.values()
                ):
                    raise DataFileError(path, f"field '{where}': expected {{next emotion: probability}}")
                parsed[Emotion.parse(str(emotion))][str(behavior_id)] = {
                    Emotion.parse(str(n)): float(p) for n, p in distribution.items()
                }
    except ConfigError as exc:
        raise DataFileError(path, f"field 'transitions': {exc}") from None
    return parsed
