"""Videos made from a real face photograph (scikit-image's astronaut), moved as a head would move."""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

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


EYES = ((266.5, 91.2), (311.2, 93.0))  # RetinaFace's eye landmarks on the still frame

MOTIONS = ("nod", "shake", "still", "talk", "sway", "breathe", "blink", "look around", "turn to a sound")
"""Head motions of :func:`head_frames`: the gestures, and the motion of a head that is not gesturing."""


def _ramp(t: np.ndarray, start: float, length: float) -> np.ndarray:
    """0 before ``start``, 1 after ``start + length``, a smooth (cosine) step between."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip((t - start) / length, 0.0, 1.0))


def _hold(t: np.ndarray, start: float, move: float, held: float) -> np.ndarray:
    """A move there in ``move`` seconds from ``start``, ``held`` seconds there, and back in ``move`` seconds."""
    return _ramp(t, start, move) - _ramp(t, start + move + held, move)


def _trajectory(motion: str, t: np.ndarray, degrees: float, frequency: float) -> dict[str, np.ndarray]:
    """Per frame: pitch and yaw (degrees), jaw drop and eye closure (0-1), and the whole picture's shift and roll."""
    zero = np.zeros_like(t)
    wave = degrees * np.sin(2 * np.pi * frequency * t)
    parts = {"pitch": zero, "yaw": zero, "jaw": zero, "eyes": zero, "dx": zero, "dy": zero, "roll": zero}
    if motion == "nod":
        parts["pitch"] = wave
    elif motion == "shake":
        parts["yaw"] = wave
    elif motion == "talk":  # the jaw drops four times a second
        parts["jaw"] = 0.5 - 0.5 * np.cos(2 * np.pi * 4 * t)
    elif motion == "sway":  # the body sways from side to side, the head with it (3 s a sway)
        parts["dx"] = 8.0 * np.sin(2 * np.pi * t / 3.0)
        parts["roll"] = 2.0 * np.sin(2 * np.pi * t / 3.0 + 0.6)
        parts["pitch"] = 1.5 * np.sin(2 * np.pi * t / 2.3)
    elif motion == "breathe":  # shoulders and head rise a little with each breath (4 s a breath)
        parts["dy"] = 2.5 * np.sin(2 * np.pi * t / 4.0)
        parts["pitch"] = 1.5 * np.sin(2 * np.pi * t / 4.0 + 1.0)
    elif motion == "blink":  # a blink of a sixth of a second every 0.7 s (far more often than people blink)
        parts["eyes"] = np.clip(1.0 - np.abs((t % 0.7) - 0.35) / 0.085, 0.0, 1.0)
    elif motion == "look around":  # turn aside, look there, come back; then look down and back up
        parts["yaw"] = 20.0 * _hold(t, 0.3, 0.4, 0.8)
        parts["pitch"] = 12.0 * _hold(t, 2.2, 0.4, 0.6)
    elif motion == "turn to a sound":  # a quick partial turn (1.3 s), then back, as to a sound in the room
        parts["yaw"] = 25.0 * _hold(t, 0.3, 0.3, 0.7)
    elif motion != "still":
        raise ValueError(f"unknown head motion {motion!r}")
    return parts


@functools.lru_cache(maxsize=32)
def head_frames(
    motion: str,
    seconds: float = 2.0,
    degrees: float = 12.0,
    frequency: float = 2.0,
    roll: float = 0.0,
    lead: float = 0.0,
    noise: float = 0.0,
) -> tuple[np.ndarray, ...]:
    """RGB frames of the astronaut whose head *turns* in 3D, moved by one of :data:`MOTIONS`.

    The photo is given a depth: the head an ellipsoid with a nose on it, turning about a pivot behind the face and
    near the neck (a nod also moves the face down, as a real one does), seen by an orthographic camera; the rest of
    the picture stays where it is. ``nod`` (pitch) and ``shake`` (yaw) swing by ``degrees`` at ``frequency``;
    ``talk`` keeps the head still and drops the jaw four times a second; ``sway``, ``breathe``, ``blink``, ``look
    around`` and ``turn to a sound`` are what a head does when it is not gesturing (see :func:`_trajectory`).
    ``lead`` seconds of stillness come first (time for the detector to learn the head's own noise). ``roll`` tilts
    the whole picture (a head held sideways) by that many degrees about the face. ``noise``: a camera's noise, normal
    with this standard deviation in grey levels, new in every frame (seeded: the same clip every time). Clips are
    cached (read them, never write into them).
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
    lids = sum(np.exp(-((xx - ex) ** 2 / (2 * 9.0**2) + (yy - ey) ** 2 / (2 * 3.5**2))) for ex, ey in EYES)
    lid = base[top:bottom, left:right].astype(np.float32)
    lid = np.roll(lid, 6, axis=0)  # the lid: the skin just above the eye, brought down over it
    n_lead = round(lead * FPS)
    t = np.arange(round(seconds * FPS)) / FPS
    parts = {k: np.concatenate([np.zeros(n_lead), p]) for k, p in _trajectory(motion, t, degrees, frequency).items()}
    frames = []
    rng = np.random.default_rng(0)
    for i in range(n_lead + len(t)):
        pitch, yaw = np.radians(parts["pitch"][i]), np.radians(parts["yaw"][i])
        y_rel, x_rel, z_rel = yy - pivot_y, xx - cx, depth - pivot_z
        dy = head * (y_rel * np.cos(pitch) + z_rel * np.sin(pitch) - y_rel)
        dx = head * (x_rel * np.cos(yaw) + z_rel * np.sin(yaw) - x_rel)
        dy = dy + jaw * 0.12 * FACE_HEIGHT * parts["jaw"][i]
        dx, dy = dx.astype(np.float32), dy.astype(np.float32)
        map_x, map_y = xx - dx, yy - dy  # a forward displacement, inverted by fixed-point steps
        for _ in range(3):
            map_x = xx - cv2.remap(dx, map_x - left, map_y - top, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            map_y = yy - cv2.remap(dy, map_x - left, map_y - top, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        source = base
        if parts["eyes"][i] > 0:  # the lids closed over the eyes by this much
            closed = (np.clip(lids, 0, 1) * parts["eyes"][i])[..., None]
            source = base.copy()
            region = base[top:bottom, left:right] * (1 - closed) + lid * closed
            source[top:bottom, left:right] = np.clip(region, 0, 255).astype(np.uint8)
        frame = base.copy()
        frame[top:bottom, left:right] = cv2.remap(source, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        turn_by = roll + parts["roll"][i]
        if turn_by or parts["dx"][i] or parts["dy"][i]:
            turn = cv2.getRotationMatrix2D(FACE_CENTRE, turn_by, 1.0)
            turn[:, 2] += (parts["dx"][i], parts["dy"][i])
            frame = cv2.warpAffine(frame, turn, (width, height), borderMode=cv2.BORDER_REFLECT)
        if noise:
            frame = np.clip(frame + rng.normal(0.0, noise, frame.shape), 0, 255).astype(np.uint8)
        frame.flags.writeable = False
        frames.append(frame)
    return tuple(frames)


GESTURE_CLIPS: dict[str, tuple[Callable[[], Sequence[np.ndarray]], str | None]] = {
    "nod": (lambda: head_frames("nod", lead=4.0), "nod"),
    "shake": (lambda: head_frames("shake", lead=4.0), "shake"),
    "nod, tilted": (lambda: head_frames("nod", roll=25.0, lead=4.0), "nod"),
    "shake, tilted": (lambda: head_frames("shake", roll=25.0, lead=4.0), "shake"),
    "still": (lambda: head_frames("still", seconds=7.0), None),
    "still, tilted": (lambda: head_frames("still", seconds=7.0, roll=25.0), None),
    "talk": (lambda: head_frames("talk", seconds=7.0), None),
    "sway": (lambda: head_frames("sway", seconds=7.0), None),
    "breathe": (lambda: head_frames("breathe", seconds=7.0), None),
    "blink": (lambda: head_frames("blink", seconds=7.0), None),
    "look around": (lambda: head_frames("look around", seconds=3.5, lead=4.5), None),
    "turn to a sound": (lambda: head_frames("turn to a sound", seconds=2.5, lead=4.5), None),
    "slow nod": (lambda: head_frames("nod", seconds=4.0, frequency=0.3, lead=4.0), None),
    "tiny nod": (lambda: head_frames("nod", degrees=2.0, lead=4.0), None),
    "drift": (lambda: astronaut_frames("drift", seconds=6.0), None),
}
"""Clips with the gesture each shows (``None``: none), each long enough for the detector to know the head's noise
first: the gestures after 4 s of stillness; the motions of a head that is not gesturing for 7 s, or after 4.5 s."""


def write_video(path: str, frames: Sequence[np.ndarray], fps: float = FPS) -> str:
    """RGB frames as a 640×480 MJPG AVI (what OpenCV writes and reads everywhere)."""
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (640, 480))
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()
    return str(path)


if __name__ == "__main__":  # `make fleet`'s robot camera: still for 4 s, a nod, still again (10 s, looped)
    import sys

    write_video(sys.argv[1], [*head_frames("nod", lead=4.0), *head_frames("still", seconds=4.0)])
