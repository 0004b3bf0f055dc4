"""Face boxes and points in frame pixels: the types every detector gives and every later stage reads (below the
detectors, so that no detector module and ``faces.py`` import each other)."""

from __future__ import annotations

from dataclasses import dataclass, replace

Point = tuple[float, float]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in pixels of the full frame, with the face's five landmarks where the detector gives them.

    Attributes:
        landmarks: The eye on the image's left, the eye on its right, the nose tip, the mouth corner on the left and
            the one on the right (RetinaFace's five points), in frame pixels; ``None`` for detectors without them.
        score: The detector's confidence (``None`` where it has none).
    """

    x: float
    y: float
    w: float
    h: float
    landmarks: tuple[Point, Point, Point, Point, Point] | None = None
    score: float | None = None

    @property
    def center(self) -> tuple[float, float]:
        return self.x + self.w / 2, self.y + self.h / 2

    @property
    def area(self) -> float:
        return self.w * self.h

    def intersection(self, other: Box) -> float:
        """The area the two boxes share."""
        ix = max(0.0, min(self.x + self.w, other.x + other.w) - max(self.x, other.x))
        iy = max(0.0, min(self.y + self.h, other.y + other.h) - max(self.y, other.y))
        return ix * iy

    def iou(self, other: Box) -> float:
        """Intersection over union."""
        inter = self.intersection(other)
        union = self.area + other.area - inter
        return inter / union if union > 0 else 0.0

    def shifted(self, dx: float, dy: float) -> Box:
        """The box (and its landmarks) moved by ``(dx, dy)``."""
        marks = None if self.landmarks is None else tuple((x + dx, y + dy) for x, y in self.landmarks)
        return replace(self, x=self.x + dx, y=self.y + dy, landmarks=marks)  # type: ignore[arg-type]

    def as_list(self) -> list[int]:
        """``[x, y, w, h]`` rounded, as in JSON output."""
        return [round(self.x), round(self.y), round(self.w), round(self.h)]
