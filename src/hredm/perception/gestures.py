"""Head nods (yes) and shakes (no) of a tracked face (Section IV.C.2), from its head pose or its motion.

Two signals, one rule. With landmarks (the learned detector) the signal is the head's pitch and yaw in degrees
(:mod:`hredm.perception.pose`), sampled whenever the detector sees the face; a nod is an oscillation of pitch, a
shake one of yaw, and moving the head without turning it is neither. Without landmarks (Haar) it is the head's
position, the running sum of its optical-flow motion, and a nod is an up-and-down movement.

Within a sliding window, a *swing* is a move of at least the hysteresis in one direction followed by a move back of
the same size (zig-zag extrema): ``min_angle`` degrees for pose, ``min_amplitude`` × the face height for motion. A nod
is at least ``min_reversals`` pitch (vertical) swings while the pitch range is at least the dominance × the yaw
(horizontal) one; a shake is the same the other way round. Stillness has no swings; a slow drift has no reversal;
both give nothing. After a gesture the history is cleared, so one gesture gives one event.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass

import numpy as np

from hredm.perception.pose import HeadPose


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
        dominance: How much larger the gesture's axis range must be than the other axis's (motion).
        min_angle: Smallest swing of pitch or yaw, in degrees (pose).
        pose_dominance: As ``dominance``, for pose (turning the head sideways moves the fitted pitch a little).
        min_motion: A gesture read from pose must also have moved the face, by optical flow, at least this fraction
            of its height along the gesture's axis within the window: a turning head moves its features, while
            landmark noise on a still head (turned, small, at the frame's edge) moves nothing.
    """

    window: float = 1.5
    min_amplitude: float = 0.04
    min_reversals: int = 2
    dominance: float = 1.8
    min_angle: float = 5.0
    pose_dominance: float = 1.5
    min_motion: float = 0.03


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
        self._moves: dict[int, deque[tuple[float, float, float]]] = {}

    def reset(self, track_id: int | None = None) -> None:
        """Forget one track's motion, or every track's."""
        for store in (self._history, self._position, self._moves):
            if track_id is None:
                store.clear()
            else:
                store.pop(track_id, None)

    def retain(self, track_ids: set[int]) -> None:
        """Forget the tracks that ended (their histories would otherwise pile up over a long session)."""
        for store in (self._history, self._position, self._moves):
            for track_id in [t for t in store if t not in track_ids]:
                del store[track_id]

    def update(
        self, track_id: int, motion: tuple[float, float], face_height: float, timestamp: float
    ) -> GestureEvent | None:
        """Add one frame of optical-flow motion; returns an event when a gesture completes."""
        x, y = self._position.get(track_id, (0.0, 0.0))
        x, y = x + motion[0], y + motion[1]
        self._position[track_id] = (x, y)
        hysteresis = self.config.min_amplitude * face_height
        return self._add(track_id, x, y, timestamp, hysteresis, self.config.dominance)

    def record_motion(self, track_id: int, motion: tuple[float, float], timestamp: float) -> None:
        """Add one frame of optical-flow motion of a face whose gestures come from pose (the corroboration)."""
        moves = self._moves.setdefault(track_id, deque())
        x, y = moves[-1][1:] if moves and timestamp >= moves[-1][0] else (0.0, 0.0)
        if moves and timestamp < moves[-1][0]:
            moves.clear()
        moves.append((timestamp, x + motion[0], y + motion[1]))
        while moves[0][0] < timestamp - self.config.window:
            moves.popleft()

    def update_pose(
        self, track_id: int, pose: HeadPose, timestamp: float, face_height: float | None = None
    ) -> GestureEvent | None:
        """Add one head pose (a frame where the detector saw the face); returns an event when a gesture completes.

        With ``face_height``, a gesture also needs the face's recorded optical-flow motion (:meth:`record_motion`)
        to span ``min_motion`` of it along the gesture's axis. (A median of the last three poses against landmark
        noise was tried: sampled every third frame, it flattened a 2 Hz nod below the threshold.)
        """
        event = self._add(
            track_id, pose.yaw, pose.pitch, timestamp, self.config.min_angle, self.config.pose_dominance, clear=False
        )
        if event is None or (face_height is not None and not self._moved(track_id, event.gesture, face_height)):
            return None
        self.reset(track_id)
        return event

    def _moved(self, track_id: int, gesture: Gesture, face_height: float) -> bool:
        moves = np.array(self._moves.get(track_id, ()))
        if len(moves) < 2:
            return False
        axis = 2 if gesture is Gesture.NOD else 1
        return float(np.ptp(moves[:, axis])) >= self.config.min_motion * face_height

    def _add(
        self,
        track_id: int,
        x: float,
        y: float,
        timestamp: float,
        hysteresis: float,
        dominance: float,
        clear: bool = True,
    ) -> GestureEvent | None:
        history = self._history.setdefault(track_id, deque())
        if history and timestamp < history[-1][0]:  # the clock went back (a new stream): the past is another one's
            history.clear()
        history.append((timestamp, x, y))
        while history and history[0][0] < timestamp - self.config.window:
            history.popleft()
        event = self._classify(track_id, np.array(history), hysteresis, dominance, timestamp)
        if event is not None and clear:
            self.reset(track_id)
        return event

    def _classify(
        self, track_id: int, samples: np.ndarray, hysteresis: float, dominance: float, timestamp: float
    ) -> GestureEvent | None:
        if len(samples) < 4:
            return None
        xs, ys = samples[:, 1], samples[:, 2]
        spans = {Gesture.SHAKE: float(np.ptp(xs)), Gesture.NOD: float(np.ptp(ys))}
        for gesture, values, other in (
            (Gesture.NOD, ys, spans[Gesture.SHAKE]),
            (Gesture.SHAKE, xs, spans[Gesture.NOD]),
        ):
            span = spans[gesture]
            if span < 2 * hysteresis or span < dominance * other:
                continue
            swings = turning_points(values, hysteresis)
            if swings >= self.config.min_reversals:
                share = span / (span + other + 1e-9)
                confidence = min(1.0, swings / (self.config.min_reversals + 1)) * share
                return GestureEvent(gesture, track_id, confidence, timestamp, swings)
        return None
