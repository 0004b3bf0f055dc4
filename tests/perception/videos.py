"""Videos made from a real face photograph (scikit-image's astronaut), moved as a head would move."""

from __future__ import annotations

import functools

import numpy as np

FPS = 30.0


def astronaut_frames(
    motion: str,
    seconds: float = 2.0,
    amplitude: float = 14.0,
    frequency: float = 2.0,
    size: tuple[int, int] = (640, 480),
) -> list[np.ndarray]:
    """RGB frames of the astronaut photo on a 640×480 canvas, moved by ``motion``.

    ``nod`` (up and down), ``shake`` (left and right), ``still``, or ``drift`` (a slow diagonal glide of
    ``amplitude`` pixels over the whole clip).
    """
    import cv2
    from skimage import data

    photo = data.astronaut()
    width, height = size
    frames = []
    for i in range(int(seconds * FPS)):
        t = i / FPS
        wave = amplitude * np.sin(2 * np.pi * frequency * t)
        dx, dy = {
            "nod": (0.0, wave),
            "shake": (wave, 0.0),
            "still": (0.0, 0.0),
            "drift": (amplitude * t / seconds, amplitude * t / seconds),
        }[motion]
        matrix = np.float32([[1, 0, (width - photo.shape[1]) / 2 + dx], [0, 1, dy - 10]])
        frames.append(cv2.warpAffine(photo, matrix, (width, height), borderMode=cv2.BORDER_REFLECT))
    return frames


# Where the astronaut's face lies on the 640×480 canvas of :func:`astronaut_frames` (RetinaFace on the still frame).
FACE_CENTRE, FACE_WIDTH, FACE_HEIGHT = (295.0, 111.0), 93.0, 114.0
NOSE, MOUTH = (291.0, 118.0), (289.0, 138.0)
HEAD_REGION = 0, 240, 190, 400  # top, bottom, left, right: the head and everything its motion touches


@functools.lru_cache(maxsize=16)
def head_frames(
    motion: str,
    seconds: float = 2.0,
    degrees: float = 12.0,
    frequency: float = 2.0,
    roll: float = 0.0,
) -> list[np.ndarray]:
    """RGB frames of the astronaut whose head *turns* in 3D: ``nod`` (pitch), ``shake`` (yaw), ``still``, ``talk``.

    The photo is given a depth: the head an ellipsoid with a nose on it, turning about a pivot behind the face and
    near the neck (a nod also moves the face down, as a real one does), seen by an orthographic camera; the rest of
    the picture stays where it is. ``talk`` keeps the head still and drops the jaw four times a second.
    ``roll`` tilts the whole picture (a head held sideways) by that many degrees about the face. Clips are cached
    (read them, never write into them).
    """
    import cv2

    base = astronaut_frames("still", seconds=1 / FPS)[0]
    height, width = base.shape[:2]
    top, bottom, left, right = HEAD_REGION  # only the head moves: warp that part alone
    yy, xx = np.mgrid[top:bottom, left:right].astype(np.float32)
    cx, cy = FACE_CENTRE
    u, v = (xx - cx) / (0.62 * FACE_WIDTH), (yy - cy) / (0.62 * FACE_HEIGHT)
    inside = np.clip(1 - u**2 - v**2, 0, None)
    depth = 0.6 * FACE_WIDTH * np.sqrt(inside)
    nose = np.exp(-((xx - NOSE[0]) ** 2 + (yy - NOSE[1]) ** 2) / (2 * (0.1 * FACE_WIDTH) ** 2))
    depth += 0.22 * FACE_WIDTH * nose
    head = cv2.GaussianBlur((inside > 0).astype(np.float32), (0, 0), 6)
    pivot_z, pivot_y = -0.35 * FACE_WIDTH, cy + 0.45 * FACE_HEIGHT
    jaw = np.exp(-((xx - MOUTH[0]) ** 2 / (2 * (0.25 * FACE_WIDTH) ** 2))) * np.clip((yy - MOUTH[1]) / 10, 0, 1)
    jaw *= np.clip(1 - (yy - MOUTH[1]) / (0.5 * FACE_HEIGHT), 0, 1)
    frames = []
    for i in range(int(seconds * FPS)):
        angle = np.radians(degrees) * np.sin(2 * np.pi * frequency * i / FPS)
        dx, dy = np.zeros_like(xx), np.zeros_like(yy)
        if motion == "nod":
            y_rel, z_rel = yy - pivot_y, depth - pivot_z
            dy = head * (y_rel * np.cos(angle) + z_rel * np.sin(angle) - y_rel)
        elif motion == "shake":
            x_rel, z_rel = xx - cx, depth - pivot_z
            dx = head * (x_rel * np.cos(angle) + z_rel * np.sin(angle) - x_rel)
        elif motion == "talk":
            dy = jaw * 0.12 * FACE_HEIGHT * (0.5 - 0.5 * np.cos(2 * np.pi * 4 * i / FPS))
        elif motion != "still":
            raise ValueError(f"unknown head motion {motion!r}")
        dx, dy = dx.astype(np.float32), dy.astype(np.float32)
        map_x, map_y = xx - dx, yy - dy  # a forward displacement, inverted by fixed-point steps
        for _ in range(3):
            map_x = xx - cv2.remap(dx, map_x - left, map_y - top, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            map_y = yy - cv2.remap(dy, map_x - left, map_y - top, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        frame = base.copy()
        frame[top:bottom, left:right] = cv2.remap(base, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        if roll:
            turn = cv2.getRotationMatrix2D(FACE_CENTRE, roll, 1.0)
            frame = cv2.warpAffine(frame, turn, (width, height), borderMode=cv2.BORDER_REFLECT)
        frame.flags.writeable = False
        frames.append(frame)
    return tuple(frames)
