"""Faces: boxes, a pluggable detector (OpenCV's Haar cascade by default) and FER2013-like crops."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hredm.errors import ConfigError


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in pixels of the full frame."""

    x: float
    y: float
    w: float
    h: float

    @property
    def center(self) -> tuple[float, float]:
        return self.x + self.w / 2, self.y + self.h / 2

    @property
    def area(self) -> float:
        return self.w * self.h

    def iou(self, other: Box) -> float:
        """Intersection over union."""
        ix = max(0.0, min(self.x + self.w, other.x + other.w) - max(self.x, other.x))
        iy = max(0.0, min(self.y + self.h, other.y + other.h) - max(self.y, other.y))
        inter = ix * iy
        union = self.area + other.area - inter
        return inter / union if union > 0 else 0.0

    def shifted(self, dx: float, dy: float) -> Box:
        return Box(self.x + dx, self.y + dy, self.w, self.h)

    def as_list(self) -> list[int]:
        """``[x, y, w, h]`` rounded, as in JSON output."""
        return [round(self.x), round(self.y), round(self.w), round(self.h)]


class FaceDetector(Protocol):
    """Anything that finds faces in a grayscale frame."""

    def detect(self, gray: np.ndarray) -> list[Box]: ...


class HaarFaceDetector:
    """OpenCV's frontal-face Haar cascade (shipped inside ``opencv-contrib-python-headless``; nothing downloaded).

    Detection runs on a copy of the frame downscaled to ``detect_width`` pixels wide, for speed; boxes are returned
    in full-frame pixels.

    Args:
        detect_width: Width of the downscaled frame (frames narrower than this are used as they are).
        scale_factor: Cascade pyramid step.
        min_neighbors: Cascade votes a detection needs (higher: fewer false faces).
        min_face: Smallest face, as a fraction of the downscaled frame's width.
    """

    def __init__(
        self, detect_width: int = 400, scale_factor: float = 1.1, min_neighbors: int = 6, min_face: float = 0.06
    ) -> None:
        import cv2

        if not hasattr(cv2, "CascadeClassifier"):
            raise ConfigError("OpenCV's CascadeClassifier is missing: pip install opencv-contrib-python-headless")
        path = cv2.data.haarcascades + "haarcascade_frontalface_default.xml"  # type: ignore[attr-defined]
        self.cascade = cv2.CascadeClassifier(path)
        if self.cascade.empty():
            raise ConfigError(f"cannot load the Haar cascade {path}")
        self.detect_width, self.scale_factor = detect_width, scale_factor
        self.min_neighbors, self.min_face = min_neighbors, min_face

    def detect(self, gray: np.ndarray) -> list[Box]:
        import cv2

        scale = min(1.0, self.detect_width / gray.shape[1])
        small = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else gray
        side = max(16, int(self.min_face * small.shape[1]))
        found = self.cascade.detectMultiScale(
            small, scaleFactor=self.scale_factor, minNeighbors=self.min_neighbors, minSize=(side, side)
        )
        boxes = np.asarray(found, dtype=float).reshape(-1, 4) / scale
        return [Box(float(x), float(y), float(w), float(h)) for x, y, w, h in boxes]


def to_gray(image: np.ndarray) -> np.ndarray:
    """RGB ``H×W×3`` (or gray) to uint8 gray with ITU-R 601 luma (as Pillow's ``L``, which training used)."""
    if image.ndim == 2:
        return image
    import cv2

    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)


def face_crop(gray: np.ndarray, box: Box, margin: float = 0.1) -> np.ndarray:
    """A square crop around ``box`` with ``margin`` of its side on each edge, FER2013-like.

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
