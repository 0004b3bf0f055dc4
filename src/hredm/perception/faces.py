"""Faces: boxes with landmarks, pluggable detectors (a learned RetinaFace by default, or OpenCV's Haar cascades),
and FER2013-like crops: aligned by the eyes where landmarks are known, else square around the box."""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Real
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hredm.errors import ConfigError
from hredm.perception.boxes import Box, Point

DETECTORS = ("retinaface", "haar")


class FaceDetector(Protocol):
    """Anything that finds faces in a grayscale frame."""

    def detect(self, gray: np.ndarray) -> list[Box]: ...


@dataclass(frozen=True)
class CascadeStage:
    """One Haar cascade of a detector: OpenCV's ``haarcascade_<name>.xml`` and how to run it.

    Attributes:
        name: ``frontalface_default``, ``frontalface_alt``, ``frontalface_alt2``, ``profileface``, ...
        min_neighbors: Votes a detection needs (higher: fewer false faces, more missed ones).
        scale_factor: Pyramid step (smaller: more sizes tried, slower, more faces and false faces).
        angle: Run on the frame rotated by this many degrees (for tilted heads); boxes come back upright.
        mirror: Run on the mirrored frame (the profile cascade knows one side of the face only).
    """

    name: str
    min_neighbors: int
    scale_factor: float
    angle: float = 0.0
    mirror: bool = False


# Measured on benchmarks/perception_whole_frames.py (docs/perception.md): `frontalface_default` alone finds 76 % of
# the proxy's faces; each later stage runs only when the earlier ones found nothing, so a frame with a face that
# `default` takes costs one cascade.
DEFAULT_STAGES = (
    CascadeStage("frontalface_default", 6, 1.1),
    CascadeStage("frontalface_alt2", 3, 1.05),
    CascadeStage("frontalface_alt2", 3, 1.05, angle=15.0),
    CascadeStage("frontalface_alt2", 3, 1.05, angle=-15.0),
    CascadeStage("profileface", 3, 1.05),
    CascadeStage("profileface", 3, 1.05, mirror=True),
)


class HaarFaceDetector:
    """OpenCV's Haar cascades (shipped inside ``opencv-contrib-python-headless``; nothing downloaded).

    Detection runs on a copy of the frame downscaled to ``detect_width`` pixels wide, for speed; boxes are returned
    in full-frame pixels. The stages are tried in order and the first that finds a face answers, so a usual frame
    costs one cascade and a hard face (turned, tilted) gets further opinions.

    Args:
        detect_width: Width of the downscaled frame (frames narrower than this are used as they are).
        min_face: Smallest face, as a fraction of the downscaled frame's width.
        stages: The cascades, tried in order.
    """

    def __init__(
        self, detect_width: int = 400, min_face: float = 0.06, stages: tuple[CascadeStage, ...] = DEFAULT_STAGES
    ) -> None:
        import cv2

        if not hasattr(cv2, "CascadeClassifier"):
            raise ConfigError("OpenCV's CascadeClassifier is missing: pip install opencv-contrib-python-headless")
        if not stages:
            raise ConfigError("a face detector needs at least one cascade stage")
        if detect_width < 32:
            raise ConfigError(f"detect width must be at least 32 pixels, got {detect_width}")
        loaded: dict[str, object] = {}
        for stage in stages:
            if stage.name in loaded:
                continue
            path = cv2.data.haarcascades + f"haarcascade_{stage.name}.xml"  # type: ignore[attr-defined]
            cascade = cv2.CascadeClassifier(path) if Path(path).is_file() else None
            if cascade is None or cascade.empty():
                raise ConfigError(f"cannot load the Haar cascade {stage.name!r} ({path})")
            loaded[stage.name] = cascade
        self.cascades = [loaded[stage.name] for stage in stages]
        self.detect_width, self.min_face, self.stages = detect_width, min_face, stages

    def detect(self, gray: np.ndarray) -> list[Box]:
        import cv2

        scale = min(1.0, self.detect_width / gray.shape[1])
        small = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else gray
        side = max(16, int(self.min_face * small.shape[1]))
        boxes = np.empty((0, 4))
        for cascade, stage in zip(self.cascades, self.stages, strict=True):
            boxes = _run_stage(cascade, stage, small, side) / scale
            if len(boxes):
                break
        return [Box(float(x), float(y), float(w), float(h)) for x, y, w, h in boxes]


def _run_stage(cascade: Any, stage: CascadeStage, image: np.ndarray, side: int) -> np.ndarray:
    """Boxes ``N×4`` (x, y, w, h) in ``image``'s pixels, undoing the stage's rotation or mirroring."""
    import cv2

    height, width = image.shape[:2]
    view, turn = image, None
    if stage.mirror:
        view = np.ascontiguousarray(image[:, ::-1])
    if stage.angle:
        turn = cv2.getRotationMatrix2D((width / 2, height / 2), stage.angle, 1.0)
        view = cv2.warpAffine(view, turn, (width, height), borderMode=cv2.BORDER_REPLICATE)
    found = cascade.detectMultiScale(
        view, scaleFactor=stage.scale_factor, minNeighbors=stage.min_neighbors, minSize=(side, side)
    )
    boxes = np.asarray(found, dtype=float).reshape(-1, 4)
    if turn is not None and len(boxes):
        centres = np.column_stack([boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2, np.ones(len(boxes))])
        upright = centres @ cv2.invertAffineTransform(turn).T
        boxes[:, 0], boxes[:, 1] = upright[:, 0] - boxes[:, 2] / 2, upright[:, 1] - boxes[:, 3] / 2
    if stage.mirror and len(boxes):
        boxes[:, 0] = width - boxes[:, 0] - boxes[:, 2]
    return boxes


def to_gray(image: np.ndarray) -> np.ndarray:
    """RGB ``H×W×3`` (or gray) to uint8 gray with ITU-R 601 luma (as Pillow's ``L``, which training used)."""
    if image.ndim == 2:
        return image
    import cv2

    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)


def face_crop(gray: np.ndarray, box: Box, margin: float = -0.05) -> np.ndarray:
    """A square crop around ``box`` with ``margin`` of its side on each edge (negative: inside the box).

    The default matches FER2013's framing: on FER2013 faces the Haar box is about as large as the dataset's own
    crop, and crops 0.9 times the box's side classify as well as the original crops (docs/perception.md).

    Outside the frame the border pixels are repeated, so a face at the edge still gives a full square.
    """
    side = max(box.w, box.h) * (1 + 2 * margin)
    cx, cy = box.center
    x0, y0 = round(cx - side / 2), round(cy - side / 2)
    x1, y1 = x0 + round(side), y0 + round(side)
    h, w = gray.shape[:2]
    pad = max(0, -x0, -y0, x1 - w, y1 - h)
    if pad:
        import cv2

        gray = cv2.copyMakeBorder(gray, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
        x0, y0, x1, y1 = x0 + pad, y0 + pad, x1 + pad, y1 + pad
    return gray[y0:y1, x0:x1]


MAX_ZOOMS = 8
"""Most crops per face (each is one more run of the recogniser)."""
MIN_ZOOM, MAX_ZOOM = 0.8, 2.0
"""The range of a zoom: below 0.8 the face is small in its crop and reads far worse (docs/perception.md), and the
crop grows past the frame."""


@dataclass(frozen=True)
class AlignedFraming:
    """Where FER2013 puts a face, as fractions of the crop's side (medians over its validation crops, measured with
    the learned detector by ``benchmarks/fer_framing.py``; docs/perception.md).

    Attributes:
        eye_distance: Distance between the eyes.
        eyes_to_mouth: Distance from the eyes' midpoint to the mouth's.
        eye_x: Horizontal position of the eyes' midpoint.
        eye_y: Vertical position of the eyes' midpoint (from the top).
        max_tilt: The eye line keeps a tilt of up to this many degrees; only what is beyond is rotated away (0:
            eyes always level).
        zooms: The face is cut once per zoom (1: the measured framing; 1.08: the face 8 % larger in its crop)
            and the recogniser's readings of the crops are averaged. FER2013's own framing varies (its eye distance
            spans 0.26–0.44 of the side, 10th–90th percentile), and one fixed framing reads worse than a few
            (docs/perception.md: on the whole-frame proxy 1.0, 1.08 and 1.16 close the gap to the crops).
    """

    eye_distance: float = 0.360
    eyes_to_mouth: float = 0.378
    eye_x: float = 0.503
    eye_y: float = 0.389
    max_tilt: float = 10.0
    zooms: tuple[float, ...] = (1.0, 1.08, 1.16)

    def __post_init__(self) -> None:
        if not 0 <= self.max_tilt <= 90:  # also refuses NaN
            raise ConfigError(f"the kept tilt must be in [0, 90] degrees, got {self.max_tilt}")
        given = self.zooms.tolist() if isinstance(self.zooms, np.ndarray) and self.zooms.ndim == 1 else self.zooms
        zooms = tuple(given) if isinstance(given, tuple | list) else ()
        if not 1 <= len(zooms) <= MAX_ZOOMS or not all(_is_zoom(z) for z in zooms):
            raise ConfigError(
                f"zooms must be 1 to {MAX_ZOOMS} numbers in [{MIN_ZOOM:g}, {MAX_ZOOM:g}], got {_short(self.zooms)}"
            )
        if len({float(z) for z in zooms}) < len(zooms):
            raise ConfigError(
                f"each zoom once (a repeated one costs a crop and changes nothing), got {_short(self.zooms)}"
            )
        object.__setattr__(self, "zooms", tuple(float(z) for z in zooms))


def _is_zoom(value: object) -> bool:
    """A real number (not a bool) in [MIN_ZOOM, MAX_ZOOM]; NaN and numbers too large for a float are not."""
    if not isinstance(value, Real) or isinstance(value, bool):
        return False
    try:
        return MIN_ZOOM <= float(value) <= MAX_ZOOM
    except OverflowError:
        return False


def _short(value: object, limit: int = 60) -> str:
    """``repr(value)`` on one line, cut to ``limit`` characters (an error message must not echo a megabyte)."""
    text = " ".join(repr(value).split())  # one line, whatever the value's repr spans
    return text if len(text) <= limit else text[: limit - 3] + "..."


def parse_zooms(text: str) -> tuple[float, ...]:
    """Zooms written as numbers separated by commas (``"1,1.08,1.16"``), checked as :class:`AlignedFraming` does.

    Raises:
        ConfigError: If an item is not a number, or the zooms are not 1 to :data:`MAX_ZOOMS` distinct numbers in
            [:data:`MIN_ZOOM`, :data:`MAX_ZOOM`].
    """
    try:
        zooms = tuple(float(item) for item in text.split(","))
    except ValueError:
        raise ConfigError(f"zooms are numbers separated by commas (e.g. 1,1.08,1.16), got {_short(text)}") from None
    try:
        return AlignedFraming(zooms=zooms).zooms
    except ConfigError as exc:  # name what was written, not what it was read as
        raise ConfigError(str(exc).rsplit(", got ", 1)[0] + f", got {_short(text)}") from None


def aligned_crops(
    gray: np.ndarray, landmarks: tuple[Point, ...], framing: AlignedFraming | None = None
) -> list[np.ndarray]:
    """One :func:`aligned_crop` per zoom of ``framing.zooms``, in that order."""
    framing = framing or AlignedFraming()
    return [aligned_crop(gray, landmarks, framing, zoom) for zoom in framing.zooms]


def aligned_crop(
    gray: np.ndarray, landmarks: tuple[Point, ...], framing: AlignedFraming | None = None, zoom: float = 1.0
) -> np.ndarray:
    """A square crop with the eyes level (within ``framing.max_tilt``), framed like FER2013, at the frame's own
    resolution.

    FER2013's crops were never levelled: its faces tilt by some degrees, and training rotates them by up to 10° more.
    So a tilt up to ``max_tilt`` is kept and only what is beyond it rotated away: on the whole-frame proxy (all 3,036
    validation faces) 0.720 of the found faces read right with 10°, 0.708 with the eyes always level, 0.716 with
    no rotation at all (docs/perception.md).

    The side follows from the eye distance or, when that is the larger estimate, from the eyes-to-mouth distance (a
    head turned sideways narrows the first, one tilted back shortens the second). ``zoom`` above 1 makes the face
    that much larger in its crop (the side shorter), around the same eye position. Outside the frame the border
    pixels are repeated.

    Raises:
        ConfigError: If the landmarks are not finite, or would make a crop over twice the frame's size.
    """
    import cv2

    framing = framing or AlignedFraming()
    if not all(np.isfinite(v) for point in landmarks for v in point):
        raise ConfigError(f"landmarks must be finite numbers, got {landmarks}")
    (lx, ly), (rx, ry), _, (mlx, mly), (mrx, mry) = landmarks
    cx, cy = (lx + rx) / 2, (ly + ry) / 2
    eyes = float(np.hypot(rx - lx, ry - ly))
    mouth = float(np.hypot((mlx + mrx) / 2 - cx, (mly + mry) / 2 - cy))
    if not _is_zoom(zoom):
        raise ConfigError(f"a zoom must be in [{MIN_ZOOM:g}, {MAX_ZOOM:g}], got {_short(zoom)}")
    face = max(eyes / framing.eye_distance, mouth / framing.eyes_to_mouth)
    if max(face, 8.0) > 2 * max(gray.shape[:2]):  # the landmarks' check, whatever the zoom (below 1: up to 2.5×)
        raise ConfigError(f"landmarks {eyes:.0f} px apart make a crop larger than twice the frame {gray.shape[:2]}")
    side = max(face, 8.0 * zoom) / zoom
    tilt = float(np.degrees(np.arctan2(ry - ly, rx - lx)))
    rotation = tilt - float(np.clip(tilt, -framing.max_tilt, framing.max_tilt))
    matrix = cv2.getRotationMatrix2D((cx, cy), rotation, 1.0)
    matrix[:, 2] += np.array([framing.eye_x * side - cx, framing.eye_y * side - cy])
    size = round(side)
    return cv2.warpAffine(gray, matrix, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def make_detector(name: str = "retinaface", detect_width: int | None = None) -> FaceDetector:
    """A detector by name: ``retinaface`` (learned, with landmarks; the default) or ``haar`` (OpenCV's cascades).

    ``detect_width``: the width of the frame each scans (``None``: its own default, 960 and 400 pixels).

    Raises:
        ConfigError: If the name is not one of :data:`DETECTORS`, or the width is below 32 pixels (by the detector).
    """
    if name not in DETECTORS:
        raise ConfigError(f"unknown face detector {name!r}; expected one of {', '.join(DETECTORS)}")
    if name == "retinaface":
        from hredm.perception.retinaface import RetinaFaceDetector

        return RetinaFaceDetector() if detect_width is None else RetinaFaceDetector(detect_width=detect_width)
    return HaarFaceDetector() if detect_width is None else HaarFaceDetector(detect_width)
