"""Training augmentation as the paper's (Section IV.A): random flip, crop, contrast and brightness, on batches."""

from __future__ import annotations

import math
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
    """

    flip: float = 0.5
    min_scale: float = 0.8
    max_shift: float = 0.1
    max_rotation: float = 10.0
    brightness: float = 0.2
    contrast: float = 0.3
    erase: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def augment(
    images: torch.Tensor, config: AugmentConfig, generator: torch.Generator, size: int | None = None
) -> torch.Tensor:
    """Randomly transform a batch ``N×1×H×W`` of intensities in [0, 1] into ``N×1×size×size`` (default: H×W).

    The output side may differ from the input's: the one affine warp also resamples (training at 48 px from 64 px
    crops costs nothing extra).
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
