"""Training augmentation as the paper's (Section IV.A): random flip, crop, contrast and brightness, on batches."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class AugmentConfig:
    """Ranges of the random transforms; each sample draws its own.

    Attributes:
        flip: Probability of a horizontal flip.
        min_scale: Smallest crop side as a fraction of the image (the crop is resized back to full size).
        max_shift: Largest crop offset from the centre, as a fraction of the image side.
        max_rotation: Largest rotation in degrees (faces in a robot's camera are rarely upright).
        brightness: Added brightness is uniform in ``[-brightness, brightness]`` (on [0, 1] intensities).
        contrast: Contrast factor is uniform in ``[1 - contrast, 1 + contrast]``.
        erase: Probability of random erasing (a rectangle of 2-20 % of the image set to noise); 0: never.
        relight: Probability of relighting a face as a camera would light it: a gain of ``[1 - gain, 1 + gain]``
            saturating at white and a linear illumination ramp in a random direction, up to ``ramp`` brighter on
            one side than the middle; the relit face then goes through the tone step again (``retone``), as every
            camera crop does at inference. 0: never.
        gain: Largest relative gain of a relit face.
        ramp: Largest relative brightening (and darkening) at the image's edge from its centre.
    """

    flip: float = 0.5
    min_scale: float = 0.8
    max_shift: float = 0.1
    max_rotation: float = 10.0
    brightness: float = 0.2
    contrast: float = 0.3
    erase: float = 0.0
    relight: float = 0.0
    gain: float = 0.3
    ramp: float = 0.3

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def augment(
    images: torch.Tensor,
    config: AugmentConfig,
    generator: torch.Generator,
    size: int | None = None,
    retone: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> torch.Tensor:
    """Randomly transform a batch ``N×1×H×W`` of intensities in [0, 1] into ``N×1×size×size`` (default: H×W).

    The output side may differ from the input's: the one affine warp also resamples (training at 48 px from 64 px
    crops costs nothing extra). ``retone`` is the tone step on a batch (``equalize_batch`` for FER2013's), applied
    to the relit faces only; ``None``: relit faces are not toned again.
    """
    n = images.shape[0]
    side = size or images.shape[-1]

    def uniform(low: float, high: float) -> torch.Tensor:
        return low + (high - low) * torch.rand(n, generator=generator)

    scale = uniform(config.min_scale, 1.0)
    angle = uniform(-config.max_rotation, config.max_rotation) * math.pi / 180
    flip = torch.where(torch.rand(n, generator=generator) < config.flip, -1.0, 1.0)
    shift_x, shift_y = (uniform(-config.max_shift, config.max_shift) * 2 for _ in range(2))
    cos, sin = torch.cos(angle) * scale, torch.sin(angle) * scale
    # Output pixel -> input pixel (normalised coordinates): a scaled, rotated, shifted and maybe mirrored crop.
    theta = torch.stack([torch.stack([cos * flip, -sin, shift_x], 1), torch.stack([sin * flip, cos, shift_y], 1)], 1)
    grid = F.affine_grid(theta, [n, images.shape[1], side, side], align_corners=False)
    out = F.grid_sample(images, grid, mode="bilinear", padding_mode="reflection", align_corners=False)
    mean = out.mean(dim=(1, 2, 3), keepdim=True)
    contrast = uniform(1 - config.contrast, 1 + config.contrast)[:, None, None, None]
    brightness = uniform(-config.brightness, config.brightness)[:, None, None, None]
    if config.relight > 0:
        out = _relight(out, config, generator, retone)
    out = ((out - mean) * contrast + mean + brightness).clamp(0.0, 1.0)
    return _erase(out, config.erase, generator) if config.erase > 0 else out


def _erase(images: torch.Tensor, probability: float, generator: torch.Generator) -> torch.Tensor:
    """Random erasing (Zhong et al. 2020): per sample, with ``probability``, a rectangle of 2-20 % of the area
    and aspect ratio 0.3-3.3 becomes uniform noise."""
    n, _, h, w = images.shape
    area = (0.02 + 0.18 * torch.rand(n, generator=generator)) * h * w
    ratio = torch.exp(math.log(0.3) + (math.log(3.3) - math.log(0.3)) * torch.rand(n, generator=generator))
    eh = (area * ratio).sqrt().clamp(1, h)
    ew = (area / ratio).sqrt().clamp(1, w)
    top = torch.rand(n, generator=generator) * (h - eh)
    left = torch.rand(n, generator=generator) * (w - ew)
    rows = torch.arange(h)[None, :, None]
    cols = torch.arange(w)[None, None, :]
    inside = (
        (rows >= top[:, None, None])
        & (rows < (top + eh)[:, None, None])
        & (cols >= left[:, None, None])
        & (cols < (left + ew)[:, None, None])
    )
    chosen = (torch.rand(n, generator=generator) < probability)[:, None, None]
    mask = (inside & chosen)[:, None]
    noise = torch.rand(images.shape, generator=generator)
    return torch.where(mask, noise, images)


def _relight(
    images: torch.Tensor,
    config: AugmentConfig,
    generator: torch.Generator,
    retone: Callable[[torch.Tensor], torch.Tensor] | None,
) -> torch.Tensor:
    """With ``config.relight`` per sample: a saturating gain times a linear ramp, then ``retone``."""
    n, _, h, w = images.shape
    gain = 1 + config.gain * (2 * torch.rand(n, generator=generator) - 1)
    angle = 2 * math.pi * torch.rand(n, generator=generator)
    slope = config.ramp * torch.rand(n, generator=generator)
    ys = torch.linspace(-1, 1, h)[None, :, None]
    xs = torch.linspace(-1, 1, w)[None, None, :]
    ramp = 1 + slope[:, None, None] * (xs * torch.cos(angle)[:, None, None] + ys * torch.sin(angle)[:, None, None])
    relit = (images * (gain[:, None, None] * ramp)[:, None]).clamp(0.0, 1.0)
    if retone is not None:
        relit = retone(relit)
    chosen = (torch.rand(n, generator=generator) < config.relight)[:, None, None, None]
    return torch.where(chosen, relit, images)


def equalize_batch(images: torch.Tensor) -> torch.Tensor:
    """The ``fer2013-equalize`` tone step on a batch ``N×1×H×W`` in [0, 1]: intensities ×1.2 with saturation, then
    histogram equalisation per image, as ``cv2.equalizeHist(cv2.convertScaleAbs(gray, alpha=1.2))`` computes on
    8-bit images (``preprocess.TONES``); matches it exactly on 8-bit inputs."""
    n = images.shape[0]
    # convertScaleAbs rounds half to even and saturates; torch.round rounds half to even too.
    levels = torch.round(torch.round(images.reshape(n, -1) * 255) * 1.2).clamp(0, 255).long()
    total = levels.shape[1]
    hist = torch.zeros(n, 256, dtype=torch.long).scatter_add_(1, levels, torch.ones_like(levels))
    cdf = hist.cumsum(1)
    # OpenCV: the first occupied level maps to 0, the others to round(255 * (cdf - its count) / (total - its count)).
    first = (hist > 0).long().argmax(1, keepdim=True)
    first_count = hist.gather(1, first)
    span = (total - first_count).clamp(min=1)
    lut = torch.round((cdf - first_count).clamp(min=0) * 255.0 / span).clamp(0, 255)
    # An image of one level only: OpenCV maps it to that level.
    lut = torch.where(first_count == total, first.float().expand(-1, 256), lut)
    return (lut.gather(1, levels) / 255).reshape(images.shape).to(images.dtype)
