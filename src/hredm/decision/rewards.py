"""The reward of eq. (5): a value for the emotion the user shows after the robot's behavior."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hredm.emotions import EMOTIONS, Emotion
from hredm.errors import ConfigError


@dataclass(frozen=True)
class RewardConfig:
    """Reward per next emotion; the defaults are eq. (5).

    ``r = -1`` for anger (s1), ``+1`` for happiness (s2), ``-0.5`` for sadness (s4), ``-0.1`` otherwise.
    """

    anger: float = -1.0
    happiness: float = 1.0
    neutral: float = -0.1
    sadness: float = -0.5
    surprise: float = -0.1

    def __post_init__(self) -> None:
        for emotion in EMOTIONS:
            value = getattr(self, emotion.label)
            if not np.isfinite(value):
                raise ConfigError(f"reward for {emotion.label} must be a finite number, got {value!r}")

    def __call__(self, next_emotion: Emotion) -> float:
        """The reward for reaching ``next_emotion`` (eq. (5))."""
        return float(getattr(self, Emotion(next_emotion).label))

    def as_array(self) -> np.ndarray:
        """Rewards indexed by emotion, shape ``(5,)``."""
        return np.array([self(e) for e in EMOTIONS], dtype=np.float64)

    def to_dict(self) -> dict[str, float]:
        """``{"anger": -1.0, ...}``, as stored in Q-table files."""
        return {e.label: self(e) for e in EMOTIONS}


PAPER_REWARD = RewardConfig()
"""Eq. (5) exactly."""
