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
    """

    flip: float = 0.5
    min_scale: float = 0.8
    max_shift: float = 0.1
    max_rotation: float = 10.0
    brightness: float = 0.2
    contrast: float = 0.3

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def augment(images: torch.Tensor, config: AugmentConfig, generator: torch.Generator) -> torch.Tensor:
    """Randomly transform a batch ``N×1×H×W`` of intensities in [0, 1]; returns the same shape and range."""
    n = images.shape[0]

    def uniform(low: float, high: float) -> torch.Tensor:
        return low + (high - low) * torch.rand(n, generator=generator)

    scale = uniform(config.min_scale, 1.0)
    angle = uniform(-config.max_rotation, config.max_rotation) * math.pi / 180
    flip = torch.where(torch.rand(n, generator=generator) < config.flip, -1.0, 1.0)
    shift_x, shift_y = (uniform(-config.max_shift, config.max_shift) * 2 for _ in range(2))
    cos, sin = torch.cos(angle) * scale, torch.sin(angle) * scale
    # Output pixel -> input pixel (normalised coordinates): a scaled, rotated, shifted and maybe mirrored crop.
    theta = torch.stack([torch.stack([cos * flip, -sin, shift_x], 1), torch.stack([sin * flip, cos, shift_y], 1)], 1)
    grid = F.affine_grid(theta, list(images.shape), align_corners=False)
    out = F.grid_sample(images, grid, mode="bilinear", padding_mode="reflection", align_corners=False)
    mean = out.mean(dim=(1, 2, 3), keepdim=True)
    contrast = uniform(1 - config.contrast, 1 + config.contrast)[:, None, None, None]
    brightness = uniform(-config.brightness, config.brightness)[:, None, None, None]
    return ((out - mean) * contrast + mean + brightness).clamp(0.0, 1.0)
