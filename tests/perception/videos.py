"""Videos made from a real face photograph (scikit-image's astronaut), moved as a head would move."""

from __future__ import annotations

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
