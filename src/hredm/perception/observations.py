"""Emotion over time: a smoothed, honest estimate per tracked face, ``uncertain`` rather than a guess."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from hredm.emotions import EMOTIONS, Emotion
from hredm.perception.boxes import Box


@dataclass(frozen=True)
class EmotionObservation:
    """The estimate for one face at one update.

    Attributes:
        track_id: The face's track (``None`` when there is no face at all).
        box: Where the face is, in frame pixels (``None`` without a face).
        probabilities: Smoothed probabilities over the five emotions (Table 4's order).
        emotion: The emotion, or ``None`` when the estimate is uncertain.
        confidence: The smoothed probability of the most likely emotion (0 without a face).
        timestamp: Seconds, as the frame's.
        state: ``"confident"``; or ``"uncertain"`` (low confidence, no face, face lost) with ``reason`` saying why.
    """

    track_id: int | None
    box: Box | None
    probabilities: dict[str, float]
    emotion: Emotion | None
    confidence: float
    timestamp: float
    state: str
    reason: str = ""

    @property
    def certain(self) -> bool:
        return self.state == "confident"

    @property
    def ros4hri(self) -> str | None:
        """The ROS4HRI expression string (``"happy"`` ...), or ``None`` when uncertain."""
        return self.emotion.ros4hri if self.emotion is not None else None

    @classmethod
    def no_face(cls, timestamp: float, reason: str = "no face") -> EmotionObservation:
        return cls(None, None, {e.label: 0.0 for e in EMOTIONS}, None, 0.0, timestamp, "uncertain", reason)

    def to_dict(self) -> dict[str, object]:
        return {
            "track_id": self.track_id,
            "box": self.box.as_list() if self.box else None,
            "emotion": self.emotion.label if self.emotion is not None else None,
            "expression": self.ros4hri,
            "state": self.state,
            "reason": self.reason,
            "confidence": round(self.confidence, 4),
            "probabilities": {k: round(v, 4) for k, v in self.probabilities.items()},
            "timestamp": round(self.timestamp, 3),
        }


class EmotionSmoother:
    """Averages each track's probabilities over its last ``window`` updates.

    Args:
        window: Updates averaged (1: no smoothing).
        threshold: Below this smoothed confidence the state is ``uncertain``.
    """

    def __init__(self, window: int = 5, threshold: float = 0.45) -> None:
        self.window, self.threshold = max(1, window), threshold
        self._history: dict[int, deque[np.ndarray]] = {}

    def reset(self, track_id: int | None = None) -> None:
        if track_id is None:
            self._history.clear()
        else:
            self._history.pop(track_id, None)

    def update(self, track_id: int, box: Box, probabilities: np.ndarray, timestamp: float) -> EmotionObservation:
        """Add one recognition of a visible face and return the smoothed estimate."""
        history = self._history.setdefault(track_id, deque(maxlen=self.window))
        history.append(np.asarray(probabilities, dtype=float))
        return self._estimate(track_id, box, timestamp)

    def current(self, track_id: int, box: Box, timestamp: float) -> EmotionObservation | None:
        """The smoothed estimate without a new recognition (``None`` if the track has none yet)."""
        return self._estimate(track_id, box, timestamp) if self._history.get(track_id) else None

    def _estimate(self, track_id: int, box: Box, timestamp: float) -> EmotionObservation:
        mean = np.mean(self._history[track_id], axis=0)
        best = int(np.argmax(mean))
        confident = mean[best] >= self.threshold
        return EmotionObservation(
            track_id,
            box,
            {e.label: float(mean[e]) for e in EMOTIONS},
            Emotion(best) if confident else None,
            float(mean[best]),
            timestamp,
            "confident" if confident else "uncertain",
            "" if confident else f"confidence {mean[best]:.2f} below {self.threshold:.2f}",
        )

    def lost(self, track_id: int, box: Box, timestamp: float) -> EmotionObservation:
        """The estimate for a tracked face the detector does not see right now: uncertain, never a guess."""
        self.reset(track_id)
        return EmotionObservation(
            track_id, box, {e.label: 0.0 for e in EMOTIONS}, None, 0.0, timestamp, "uncertain", "face lost"
        )
