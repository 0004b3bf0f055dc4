"""The one preprocessing of face crops, shared by training and inference (numpy, Pillow and OpenCV, no torch).

A crop of any size, grayscale or colour, becomes a ``size``×``size`` grayscale image (FER2013-like), goes through
the named tone step ``tone`` (if any), is low-passed with a Gaussian of ``blur_sigma`` pixels (if any), and is
replicated to three channels and scaled to ``(x/255 - mean) / std``. The parameters travel inside every checkpoint
and exported model, so nothing downstream hard-codes them.

Tone steps (``TONES``):

* ``"fer2013-equalize"``: ``cv2.equalizeHist(cv2.convertScaleAbs(gray, alpha=1.2))`` (contrast ×1.2 with saturation,
  then histogram equalisation). The training split of the FER2013 copy this project trains on went through exactly
  this function, while its validation split and every camera did not; applying it to every input puts faces in the
  distribution the network was trained on. It is also a standard lighting normalisation for faces. The training
  images are not toned again (``TrainConfig.tone_train``), since they already carry it.

The low-pass is kept for older models only: the shipped model of the first round was trained on a blurred copy of
the training split and carries ``blur_sigma`` = 4.5; models without a ``tone`` field load with ``tone=None`` and
behave exactly as before.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import cv2
import numpy as np
from PIL import Image, ImageFilter

from hredm.errors import ConfigError


@dataclass(frozen=True)
class Preprocessing:
    """How a face crop becomes the network's input.

    Attributes:
        size: Side of the square input (Table 1: 64).
        channels: Channels the network takes (Table 1: 3; the grayscale image is replicated).
        mean: Subtracted after scaling to [0, 1].
        std: Divided by after subtracting ``mean``.
        tone: A named tone step of ``TONES`` applied to the grayscale crop, or ``None``.
        blur_sigma: Gaussian low-pass in pixels (older models only; 0: none).

    Raises:
        ConfigError: If ``tone`` is not a known step.
    """

    size: int = 64
    channels: int = 3
    mean: float = 0.5
    std: float = 0.5
    tone: str | None = None
    blur_sigma: float = 0.0

    def __post_init__(self) -> None:
        if self.tone is not None and self.tone not in TONES:
            raise ConfigError(f"unknown tone step {self.tone!r}; expected one of {', '.join(TONES)}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Preprocessing:
        """Read a stored preprocessing; one without ``tone`` (an older model) gets none."""
        return cls(**{k: data[k] for k in ("size", "channels", "mean", "std", "tone", "blur_sigma") if k in data})


def fer2013_equalize(gray: np.ndarray) -> np.ndarray:
    """The training split's tone function on one uint8 grayscale image: contrast ×1.2 (saturating), then
    histogram equalisation (see ``shared/data/fer2013/README.md``)."""
    return cv2.equalizeHist(cv2.convertScaleAbs(gray, alpha=1.2))


TONES = {"fer2013-equalize": fer2013_equalize}


def to_gray_square(image: np.ndarray | Image.Image, size: int) -> np.ndarray:
    """A face crop as a ``size``×``size`` uint8 grayscale array.

    Accepts an ``H×W`` grayscale, ``H×W×3`` RGB or ``H×W×4`` RGBA array (uint8, or float in [0, 1]), or a PIL
    image. Colour is converted with ITU-R 601 luma, as Pillow's ``"L"`` mode does.

    Raises:
        ConfigError: If the array has an unsupported shape or is empty.
    """
    if not isinstance(image, Image.Image):
        array = np.asarray(image)
        if array.ndim == 3 and array.shape[2] == 1:
            array = array[:, :, 0]
        if array.ndim not in (2, 3) or (array.ndim == 3 and array.shape[2] not in (3, 4)) or 0 in array.shape:
            raise ConfigError(f"a face image must be H×W, H×W×3 or H×W×4, got shape {array.shape}")
        if array.dtype != np.uint8:
            scale = 255.0 if array.dtype.kind == "f" and array.max(initial=0) <= 1.0 else 1.0
            array = np.clip(array.astype(np.float64) * scale, 0, 255).astype(np.uint8)
        image = Image.fromarray(array[:, :, :3] if array.ndim == 3 else array)
    gray = image.convert("L")
    if gray.size != (size, size):
        gray = gray.resize((size, size), Image.Resampling.BILINEAR)
    return np.asarray(gray, dtype=np.uint8)


def low_pass(gray: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of ``sigma`` pixels on each ``S×S`` uint8 image of an ``N×S×S`` batch (a copy; 0: unchanged)."""
    if sigma <= 0:
        return gray
    blur = ImageFilter.GaussianBlur(sigma)
    return np.stack([np.asarray(Image.fromarray(image).filter(blur)) for image in gray])


def tone(gray: np.ndarray, name: str | None) -> np.ndarray:
    """The named tone step on each image of an ``N×S×S`` uint8 batch (a copy; ``None``: unchanged).

    Raises:
        ConfigError: If ``name`` is not a known step.
    """
    if name is None:
        return gray
    if name not in TONES:
        raise ConfigError(f"unknown tone step {name!r}; expected one of {', '.join(TONES)}")
    step = TONES[name]
    return np.stack([step(np.ascontiguousarray(image, dtype=np.uint8)) for image in gray]) if len(gray) else gray


def prepare(gray: np.ndarray, prep: Preprocessing) -> np.ndarray:
    """The uint8 part of the preprocessing on an ``N×S×S`` batch: the tone step, then the low-pass."""
    return low_pass(tone(gray, prep.tone), prep.blur_sigma)


def normalize(gray: np.ndarray, prep: Preprocessing) -> np.ndarray:
    """``N×S×S`` uint8 grayscale → toned, low-passed, ``N×C×S×S`` float32 network input."""
    x = (prepare(gray, prep).astype(np.float32) / 255.0 - prep.mean) / prep.std
    return np.repeat(x[:, None, :, :], prep.channels, axis=1)
