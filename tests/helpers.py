"""Helpers shared by the tests: generated face-like datasets and tiny training configurations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from hredm.recognition.preprocess import Preprocessing
from hredm.recognition.train import TrainConfig

FER_ROOT = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fer2013"
TINY_SIZE = 32  # the tiny runs train on 32×32 inputs: four times cheaper than Table 1's 64×64


def pattern_images(n: int, seed: int = 0, size: int = TINY_SIZE) -> tuple[np.ndarray, np.ndarray]:
    """Images whose class is a bright horizontal band at one of five heights, plus noise: learnable."""
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 5, n)
    images = rng.normal(90, 20, (n, size, size))
    band = size // 5
    for i, label in enumerate(labels):
        images[i, label * band : (label + 1) * band] += 110
    return np.clip(images, 0, 255).astype(np.uint8), labels.astype(np.int64)


def tiny_config(**overrides: object) -> TrainConfig:
    """The small network on 32×32 inputs, without the tone step (generated images are not faces), at one size."""
    settings = {
        "model": "se_resnet_small",
        "learning_rate": 2e-3,
        "threads": 2,
        "low_res_size": None,
        "preprocessing": Preprocessing(size=TINY_SIZE),
        **overrides,
    }
    return TrainConfig(**settings)  # type: ignore[arg-type]


def write_folder(root: Path, per_class: dict[str, int], size: int = 48, color: bool = False, seed: int = 0) -> Path:
    """An image folder ``root/<class>/*.png`` of generated images."""
    rng = np.random.default_rng(seed)
    for name, count in per_class.items():
        folder = root / name
        folder.mkdir(parents=True, exist_ok=True)
        for i in range(count):
            shape = (size, size, 3) if color else (size, size)
            Image.fromarray(rng.integers(0, 255, shape, dtype=np.uint8)).save(folder / f"{name}_{i}.png")
    return root
