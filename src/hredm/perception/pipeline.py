"""The perception layer of Fig. 4: frames in; tracked faces, steady emotions and head gestures out."""

from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from hredm.perception.boxes import Point
from hredm.perception.faces import AlignedFraming, FaceDetector, aligned_crops, face_crop, make_detector, to_gray
from hredm.perception.gestures import GestureConfig, GestureEvent, HeadGestureDetector
from hredm.perception.observations import EmotionObservation, EmotionSmoother
from hredm.perception.pose import head_pose
from hredm.perception.sources import Frame, as_rgb
from hredm.perception.tracking import FaceTracker, Track, select_target
from hredm.recognition.recognizer import EmotionRecognizer

DEFAULT_THRESHOLD = 0.45  # for a model without calibration
RATE_SLACK = 0.75
"""A face is recognised again once this share of ``recognise_interval`` has passed: a camera's frames come with
jitter, and a frame a millisecond early would otherwise wait for the next one (a 30-frame/s camera at 1/15 s:
every second frame, not every second or third)."""


@dataclass(frozen=True)
class PerceptionConfig:
    """Settings of the whole layer; see each part for the meaning of its own.

    Attributes:
        detector: ``retinaface`` (learned, with landmarks: aligned crops and head-pose gestures) or ``haar``
            (OpenCV's cascades: square crops and optical-flow gestures); used when no detector object is given.
        detect_width: Width in pixels of the copy of the frame the detector scans (``None``: the detector's own,
            960 for RetinaFace, 400 for Haar). Narrower is faster and misses more small faces (docs/perception.md).
        detect_every: Detector on every n-th frame, optical flow in between.
        scan_every: The whole frame scanned for new faces on every n-th frame (detectors that can look again near
            known faces; see :class:`~hredm.perception.tracking.FaceTracker`).
        max_missed: Frames a face may be unseen (occlusion) before its track ends.
        recognise_every: Recognise each face on every n-th frame (and on the first frame it is seen); in between
            its estimate stays the smoothed one (an expression lasts far longer than a frame).
        recognise_interval: Recognise each face about once in this many seconds of the stream (again on the first
            frame after :data:`RATE_SLACK` of it; ``0``: on every frame): a camera's rate no longer sets the
            recogniser's cost (the service's camera sessions: 1/15 s).
        smoothing_window: Recognitions averaged per face.
        confidence_threshold: Below it an emotion is ``uncertain``; ``None``: the recogniser's calibrated threshold
            (:attr:`EmotionRecognizer.threshold`, derived from its calibrated probabilities), else 0.45.
        crop_margin: Margin around the face box, as a fraction of its side (negative: inside it), for faces
            without landmarks.
        align: Crop faces with landmarks by their eyes (:func:`~hredm.perception.faces.aligned_crop`), once per zoom of
            ``framing.zooms``, the readings averaged.
        min_pose_eye_distance: Head pose (and so a nod or a shake) is read only from faces whose eyes are at least
            this many pixels apart and whose box lies inside the frame: on smaller faces a pixel of landmark noise is
            two degrees, and landmarks of a face cut by the frame's edge are guesses (a still head at the edge read
            as nodding in the hostile review). 24 px: an adult about 1.6 m from a 640-pixel-wide camera.
    """

    detector: str = "retinaface"
    detect_width: int | None = None
    detect_every: int = 3
    scan_every: int = 15
    max_missed: int = 15
    recognise_every: int = 1
    recognise_interval: float = 0.0
    smoothing_window: int = 5
    confidence_threshold: float | None = None
    crop_margin: float = -0.05
    align: bool = True
    min_pose_eye_distance: float = 24.0
    framing: AlignedFraming = field(default_factory=AlignedFraming)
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
        detector: The face detector (default: the one ``config.detector`` names).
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
        detector = detector or make_detector(self.config.detector, self.config.detect_width)
        self.tracker = FaceTracker(
            detector, self.config.detect_every, self.config.max_missed, scan_every=self.config.scan_every
        )
        threshold = self.config.confidence_threshold
        if threshold is None:
            threshold = self.recognizer.threshold if self.recognizer.threshold is not None else DEFAULT_THRESHOLD
        self.smoother = EmotionSmoother(self.config.smoothing_window, threshold)
        self.gestures = HeadGestureDetector(self.config.gestures)
        self.target_id: int | None = None
        self._recognised: dict[int, float] = {}  # each face's last recognition (stream time)
        self.totals: dict[str, float] = defaultdict(float)
        self.frames = 0

    def reset(self) -> None:
        """Forget every face (the next frame is unrelated to the last)."""
        self.tracker.reset()
        self.smoother.reset()
        self.gestures.reset()
        self.target_id = None
        self._recognised.clear()

    def process(self, frame: Frame) -> PerceptionResult:
        """Run the layer on one frame."""
        timings: dict[str, float] = {}
        clock = time.perf_counter()
        gray = to_gray(as_rgb(frame.image))
        clock = _lap(timings, "convert", clock)
        tracks = self.tracker.update(gray)
        clock = _lap(timings, "detect+track", clock)
        visible = [t for t in tracks if t.visible]
        by_id = {}
        skipped = bool(self.frames % max(1, self.config.recognise_every))
        for track in visible:
            since = frame.timestamp - self._recognised.get(track.id, -math.inf)
            if skipped or 0.0 <= since < RATE_SLACK * self.config.recognise_interval:
                estimate = self.smoother.current(track.id, track.box, frame.timestamp)
                if estimate is not None:
                    by_id[track.id] = estimate
        due = [t for t in visible if t.id not in by_id]
        self._recognised = {t.id: self._recognised[t.id] for t in tracks if t.id in self._recognised}
        self._recognised.update((t.id, frame.timestamp) for t in due)
        crops = [self._crops(gray, t) for t in due]
        readings = self.recognizer.predict([crop for face in crops for crop in face])
        ends = np.cumsum([len(face) for face in crops])
        probabilities = [part.mean(axis=0) for part in np.split(readings, ends[:-1])] if due else []
        clock = _lap(timings, "recognise", clock)
        for track, p in zip(due, probabilities, strict=True):
            by_id[track.id] = self.smoother.update(track.id, track.box, p, frame.timestamp)
        faces = [by_id.get(t.id) or self.smoother.lost(t.id, t.box, frame.timestamp) for t in tracks]
        self.gestures.retain({t.id for t in tracks})
        target_track = select_target(visible, gray.shape, self.target_id)
        events = self._gestures(tracks, target_track, gray.shape, frame.timestamp)
        if target_track is not None:
            self.target_id = target_track.id
            target = by_id[target_track.id]
        else:
            target = EmotionObservation.no_face(frame.timestamp, "face lost" if tracks else "no face")
        _lap(timings, "smooth+gestures", clock)
        for stage, seconds in timings.items():
            self.totals[stage] += seconds
        self.frames += 1
        return PerceptionResult(frame, faces, target, events, timings)

    def _crops(self, gray: np.ndarray, track: Track) -> list[np.ndarray]:
        """The face's crops: one per zoom when it has landmarks (and alignment is on), else one square crop."""
        if self.config.align and track.box.landmarks is not None:
            return aligned_crops(gray, track.box.landmarks, self.config.framing)
        return [face_crop(gray, track.box, self.config.crop_margin)]

    def _gestures(
        self, tracks: list[Track], target: Track | None, shape: tuple[int, ...], timestamp: float
    ) -> list[GestureEvent]:
        """The target's gesture, if one ended. Every live face's motion is recorded, so that the target's history
        has no holes where the target flickered to another face for a frame; only the target answers."""
        events = []
        for track in tracks:
            box = track.box
            if box.landmarks is None:  # optical-flow gestures
                event = self.gestures.update(track.id, track.motion, box.h, timestamp)
            else:
                self.gestures.record_motion(track.id, track.motion, timestamp)
                event = self._pose_gesture(track, box.landmarks, shape, timestamp) if track is target else None
            if event is not None and track is target:
                events.append(event)
        return events

    def _pose_gesture(
        self, track: Track, landmarks: tuple[Point, ...], shape: tuple[int, ...], timestamp: float
    ) -> GestureEvent | None:
        """Pose of a face with landmarks where the detector's usual look saw it this frame."""
        box = track.box
        inside = box.x >= 0 and box.y >= 0 and box.x + box.w <= shape[1] and box.y + box.h <= shape[0]
        (lx, ly), (rx, ry) = landmarks[:2]
        steady = track.detected and track.steady
        if not steady or not inside or np.hypot(rx - lx, ry - ly) < self.config.min_pose_eye_distance:
            return None
        pose = head_pose(landmarks)
        return self.gestures.update_pose(track.id, pose, timestamp, box.h) if pose is not None else None


def _lap(timings: dict[str, float], stage: str, start: float) -> float:
    now = time.perf_counter()
    timings[stage] = now - start
    return now
