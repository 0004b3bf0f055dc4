"""The one preprocessing of face crops, shared by training and inference (numpy and Pillow only, no torch).

A crop of any size, grayscale or colour, becomes a ``size``×``size`` grayscale image (FER2013-like), is low-passed
with a Gaussian of ``blur_sigma`` pixels, and is replicated to three channels and scaled to
``(x/255 - mean) / std``. The parameters travel inside every checkpoint and exported model, so nothing downstream
hard-codes them.

Why the low-pass: the training split of the FER2013 copy this project trains on is heavily blurred (its images have
the contrast and edge statistics of sharp FER2013 faces blurred with a Gaussian of σ ≈ 4.5 pixels at 64×64, while
its validation split and any camera are sharp). Blurring every input the same way at inference puts sharp faces in
the distribution the network was trained on. The training images themselves are not blurred again
(``TrainConfig.blur_train``), since they already carry that blur.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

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
    """

    size: int = 64
    channels: int = 3
    mean: float = 0.5
    std: float = 0.5
    blur_sigma: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Preprocessing:
        return cls(**{k: data[k] for k in ("size", "channels", "mean", "std", "blur_sigma") if k in data})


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


def normalize(gray: np.ndarray, prep: Preprocessing) -> np.ndarray:
    """``N×S×S`` uint8 grayscale → low-passed, ``N×C×S×S`` float32 network input."""
    x = (low_pass(gray, prep.blur_sigma).astype(np.float32) / 255.0 - prep.mean) / prep.std
    return np.repeat(x[:, None, :, :], prep.channels, axis=1)
