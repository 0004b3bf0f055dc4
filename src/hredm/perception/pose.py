"""Head pose from the eyes and the nose tip: where the nose sits relative to the eyes says how the head is turned.

In the frame of the eye line (roll removed) and in units of the eye distance, the nose tip of a face turned by yaw φ
lies ``d·sin φ`` to the side of the eyes' midpoint and, pitched by θ, ``h·cos θ + d·sin θ`` below it, where ``d`` is
the depth of the nose tip in front of the eyes and ``h`` its drop below them. With an average adult face (eyes 62 mm
apart, nose tip 30 mm in front of and 33 mm below them) that gives, for small angles,

    yaw = asin(side / 0.48),   pitch = asin((drop − 0.53) / 0.48)

(0.48 = 30/62, 0.53 = 33/62). The mouth is left out on purpose: speaking and smiling move its corners, never the eyes
or the nose, so talking does not read as a nod. A person's own face shifts both angles by a constant (their nose is
not the average one), which a gesture, being a back-and-forth change, does not see. Pitch is positive when the head
looks down, yaw when it turns to the image's right, roll when it tilts clockwise on screen.

A perspective-n-point fit of all five points to a 3D face was tried first: it coupled yaw into pitch (a shake of
±12° moved the fitted pitch by ±5°, too much to tell a shake from a nod) because the mouth corners of a smiling face
do not sit where the average face has them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hredm.perception.boxes import Point

NOSE_DEPTH = 30 / 62  # nose tip in front of the eyes, per eye distance
NOSE_DROP = 33 / 62  # nose tip below the eye line, per eye distance


@dataclass(frozen=True)
class HeadPose:
    """Rotation of the head relative to facing the camera, in degrees."""

    pitch: float
    yaw: float
    roll: float


MIN_EYE_DISTANCE = 2.0  # pixels; closer eyes give no pose (the pipeline asks for far more, see PerceptionConfig)


def head_pose(landmarks: tuple[Point, ...]) -> HeadPose | None:
    """The pose of a face from its five landmarks (eyes, nose tip, mouth corners).

    ``None`` for landmarks that say nothing: not finite, or eyes closer than :data:`MIN_EYE_DISTANCE`.
    """
    (lx, ly), (rx, ry), (nx, ny) = landmarks[:3]
    if not all(math.isfinite(v) for v in (lx, ly, rx, ry, nx, ny)):
        return None
    ex, ey = rx - lx, ry - ly
    distance = math.hypot(ex, ey)
    if distance < MIN_EYE_DISTANCE:
        return None
    ux, uy = ex / distance, ey / distance  # along the eye line
    vx, vy = nx - (lx + rx) / 2, ny - (ly + ry) / 2
    side = (vx * ux + vy * uy) / distance
    drop = (vy * ux - vx * uy) / distance
    return HeadPose(
        pitch=_asin_degrees((drop - NOSE_DROP) / NOSE_DEPTH),
        yaw=_asin_degrees(side / NOSE_DEPTH),
        roll=math.degrees(math.atan2(ey, ex)),
    )


def _asin_degrees(value: float) -> float:
    return math.degrees(math.asin(max(-1.0, min(1.0, value))))
