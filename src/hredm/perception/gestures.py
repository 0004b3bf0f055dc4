"""Head nods (yes) and shakes (no) from the optical-flow motion of a tracked face (Section IV.C.2).

The head's position is the running sum of its per-frame motion. Within a sliding window, a *swing* is a move of at
least ``min_amplitude`` × the face height in one direction followed by a move back of the same size (zig-zag
extrema with that hysteresis). A nod is at least ``min_reversals`` vertical swings while the vertical range is at
least ``dominance`` × the horizontal one; a shake is the same horizontally. Stillness has no swings; a slow drift
has no reversal; both give nothing. After a gesture the history is cleared, so one gesture gives one event.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass

import numpy as np


class Gesture(enum.Enum):
    """A head gesture and the answer it stands for."""

    NOD = "nod"
    SHAKE = "shake"

    @property
    def answer(self) -> bool:
        """``True`` (yes) for a nod, ``False`` (no) for a shake."""
        return self is Gesture.NOD


@dataclass(frozen=True)
class GestureEvent:
    """A gesture that ended in this frame."""

    gesture: Gesture
    track_id: int
    confidence: float
    timestamp: float
    swings: int

    def to_dict(self) -> dict[str, object]:
        return {
            "gesture": self.gesture.value,
            "answer": "yes" if self.gesture.answer else "no",
            "track_id": self.track_id,
            "confidence": round(self.confidence, 3),
            "swings": self.swings,
            "timestamp": round(self.timestamp, 3),
        }


@dataclass(frozen=True)
class GestureConfig:
    """Thresholds of the detector (see the module docstring).

    Attributes:
        window: Seconds of motion considered.
        min_amplitude: Smallest swing, as a fraction of the face height (0.04: 4 px on a 100 px face).
        min_reversals: Swings a gesture needs (2: down-up-down or left-right-left... counted as turning points).
        dominance: How much larger the gesture's axis range must be than the other axis's.
    """

    window: float = 1.5
    min_amplitude: float = 0.04
    min_reversals: int = 2
    dominance: float = 1.8


def turning_points(values: np.ndarray, hysteresis: float) -> int:
    """Number of reversals of a 1-D trajectory, ignoring wiggles smaller than ``hysteresis``."""
    if len(values) < 3 or hysteresis <= 0:
        return 0
    direction, low, high, reversals = 0, values[0], values[0], 0
    extreme = values[0]
    for value in values[1:]:
        if direction == 0:  # no move of ``hysteresis`` yet: wait for the first one
            low, high = min(low, value), max(high, value)
            if value - low >= hysteresis:
                direction, extreme = 1, value
            elif high - value >= hysteresis:
                direction, extreme = -1, value
        elif direction * (value - extreme) > 0:  # still moving the same way
            extreme = value
        elif abs(value - extreme) >= hysteresis:  # moved back far enough: a turning point
            reversals += 1
            direction, extreme = -direction, value
    return reversals


class HeadGestureDetector:
    """Finds nods and shakes per track from :class:`~hredm.perception.tracking.Track` motion."""

    def __init__(self, config: GestureConfig | None = None) -> None:
        self.config = config or GestureConfig()
        self._history: dict[int, deque[tuple[float, float, float]]] = {}
        self._position: dict[int, tuple[float, float]] = {}

    def reset(self, track_id: int | None = None) -> None:
        """Forget one track's motion, or every track's."""
        for store in (self._history, self._position):
            if track_id is None:
                store.clear()
            else:
                store.pop(track_id, None)

    def update(
        self, track_id: int, motion: tuple[float, float], face_height: float, timestamp: float
    ) -> GestureEvent | None:
        """Add one frame of motion; returns an event when a gesture completes."""
        x, y = self._position.get(track_id, (0.0, 0.0))
        x, y = x + motion[0], y + motion[1]
        self._position[track_id] = (x, y)
        history = self._history.setdefault(track_id, deque())
        history.append((timestamp, x, y))
        while history and history[0][0] < timestamp - self.config.window:
            history.popleft()
        event = self._classify(track_id, np.array(history), face_height, timestamp)
        if event is not None:
            self.reset(track_id)
        return event

    def _classify(
        self, track_id: int, samples: np.ndarray, face_height: float, timestamp: float
    ) -> GestureEvent | None:
        if len(samples) < 4:
            return None
        hysteresis = self.config.min_amplitude * face_height
        xs, ys = samples[:, 1], samples[:, 2]
        spans = {Gesture.SHAKE: float(np.ptp(xs)), Gesture.NOD: float(np.ptp(ys))}
        for gesture, values, other in (
            (Gesture.NOD, ys, spans[Gesture.SHAKE]),
            (Gesture.SHAKE, xs, spans[Gesture.NOD]),
        ):
            span = spans[gesture]
            if span < 2 * hysteresis or span < self.config.dominance * other:
                continue
            swings = turning_points(values, hysteresis)
            if swings >= self.config.min_reversals:
                dominance = span / (span + other + 1e-9)
                confidence = min(1.0, swings / (self.config.min_reversals + 1)) * dominance
                return GestureEvent(gesture, track_id, confidence, timestamp, swings)
        return None
