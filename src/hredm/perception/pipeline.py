"""The perception layer of Fig. 4: frames in; tracked faces, steady emotions and head gestures out."""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass, field

from hredm.perception.faces import FaceDetector, HaarFaceDetector, face_crop, to_gray
from hredm.perception.gestures import GestureConfig, GestureEvent, HeadGestureDetector
from hredm.perception.observations import EmotionObservation, EmotionSmoother
from hredm.perception.sources import Frame, as_rgb
from hredm.perception.tracking import FaceTracker, select_target
from hredm.recognition.recognizer import EmotionRecognizer

DEFAULT_THRESHOLD = 0.45  # for a model without calibration


@dataclass(frozen=True)
class PerceptionConfig:
    """Settings of the whole layer; see each part for the meaning of its own.

    Attributes:
        detect_every: Detector on every n-th frame, optical flow in between.
        max_missed: Frames a face may be unseen (occlusion) before its track ends.
        smoothing_window: Recognitions averaged per face.
        confidence_threshold: Below it an emotion is ``uncertain``; ``None``: the recogniser's calibrated threshold
            (:attr:`EmotionRecognizer.threshold`, derived from its calibrated probabilities), else 0.45.
        crop_margin: Margin around the face box, as a fraction of its side (negative: inside it).
    """

    detect_every: int = 3
    max_missed: int = 15
    smoothing_window: int = 5
    confidence_threshold: float | None = None
    crop_margin: float = -0.05
    gestures: GestureConfig = field(default_factory=GestureConfig)


@dataclass
class PerceptionResult:
    """What one frame tells: every face, the target user's estimate, and gestures that ended."""

    frame: Frame
    faces: list[EmotionObservation]
    target: EmotionObservation
    gestures: list[GestureEvent]
    timings: dict[str, float]

    def to_dict(self) -> dict[str, object]:
        result: dict[str, object] = {
            "source": self.frame.source,
            "index": self.frame.index,
            "timestamp": round(self.frame.timestamp, 3),
            "faces": [face.to_dict() for face in self.faces],
            "target": self.target.to_dict(),
        }
        if self.gestures:
            result["gesture"] = self.gestures[0].to_dict()
        return result


class PerceptionPipeline:
    """Detect, track, crop, recognise and smooth; read head gestures of the target.

    Args:
        recognizer: The emotion recogniser (the shipped model by default).
        detector: The face detector (OpenCV's Haar cascade by default).
        config: Thresholds and rates.
    """

    def __init__(
        self,
        recognizer: EmotionRecognizer | None = None,
        detector: FaceDetector | None = None,
        config: PerceptionConfig | None = None,
    ) -> None:
        self.config = config or PerceptionConfig()
        self.recognizer = recognizer or EmotionRecognizer()
        self.tracker = FaceTracker(detector or HaarFaceDetector(), self.config.detect_every, self.config.max_missed)
        threshold = self.config.confidence_threshold
        if threshold is None:
            threshold = self.recognizer.threshold if self.recognizer.threshold is not None else DEFAULT_THRESHOLD
        self.smoother = EmotionSmoother(self.config.smoothing_window, threshold)
        self.gestures = HeadGestureDetector(self.config.gestures)
        self.target_id: int | None = None
        self.totals: dict[str, float] = defaultdict(float)
        self.frames = 0

    def reset(self) -> None:
        """Forget every face (the next frame is unrelated to the last)."""
        self.tracker.reset()
        self.smoother.reset()
        self.gestures.reset()
        self.target_id = None

    def process(self, frame: Frame) -> PerceptionResult:
        """Run the layer on one frame."""
        timings: dict[str, float] = {}
        clock = time.perf_counter()
        gray = to_gray(as_rgb(frame.image))
        clock = _lap(timings, "convert", clock)
        tracks = self.tracker.update(gray)
        clock = _lap(timings, "detect+track", clock)
        visible = [t for t in tracks if t.visible]
        crops = [face_crop(gray, t.box, self.config.crop_margin) for t in visible]
        probabilities = self.recognizer.predict(crops)
        clock = _lap(timings, "recognise", clock)
        by_id = {
            t.id: self.smoother.update(t.id, t.box, p, frame.timestamp)
            for t, p in zip(visible, probabilities, strict=True)
        }
        faces = [by_id.get(t.id) or self.smoother.lost(t.id, t.box, frame.timestamp) for t in tracks]
        target_track = select_target(visible, gray.shape, self.target_id)
        events = []
        if target_track is not None:
            self.target_id = target_track.id
            event = self.gestures.update(target_track.id, target_track.motion, target_track.box.h, frame.timestamp)
            events = [event] if event else []
            target = by_id[target_track.id]
        else:
            target = EmotionObservation.no_face(frame.timestamp, "face lost" if tracks else "no face")
        _lap(timings, "smooth+gestures", clock)
        for stage, seconds in timings.items():
            self.totals[stage] += seconds
        self.frames += 1
        return PerceptionResult(frame, faces, target, events, timings)


def _lap(timings: dict[str, float], stage: str, start: float) -> float:
    now = time.perf_counter()
    timings[stage] = now - start
    return now
