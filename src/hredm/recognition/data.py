"""Face-crop datasets: the image-folder layout and FER2013's original CSV, mapped onto the five emotions.

Labels map through the emotion aliases (angry/anger, happy/happiness, sad/sadness, surprise/surprised, neutral);
other classes (FER2013's disgust and fear) are skipped and counted. FER2013's own quirks are handled here:

* **Blank placeholders**: an image whose pixel standard deviation is below ``BLANK_STD`` (a flat grey or black
  square) carries no face and is skipped.
* **Duplicates**: images are compared by a hash of their decoded pixels. Within a split, repeated copies with the
  same label are kept once; a group of copies with conflicting labels is dropped entirely. Training images that
  also appear in the validation split are dropped from training, so validation stays unseen.
* **Unreadable files** (corrupt or not images) are skipped and counted, never a crash mid-epoch: everything is
  decoded once, before training starts.
"""

from __future__ import annotations

import csv
import hashlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from hredm.emotions import EMOTIONS, Emotion
from hredm.errors import DataFileError
from hredm.recognition.preprocess import to_gray_square

CLASS_NAMES: tuple[str, ...] = tuple(e.label for e in EMOTIONS)
BLANK_STD = 2.0
IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".gif", ".tif", ".tiff", ".webp", ".pgm", ".ppm"}
TRAIN_SPLITS = ("train", "training")
VAL_SPLITS = ("val", "validation", "valid", "publictest", "test")


@dataclass
class FaceDataset:
    """Preprocessed face crops: ``images[i]`` (uint8, ``size``×``size`` grayscale) has emotion ``labels[i]``."""

    images: np.ndarray
    labels: np.ndarray
    sources: list[str]
    skipped: Counter[str] = field(default_factory=Counter)

    def __len__(self) -> int:
        return len(self.labels)

    def class_counts(self) -> dict[str, int]:
        counts = np.bincount(self.labels, minlength=len(CLASS_NAMES))
        return {name: int(n) for name, n in zip(CLASS_NAMES, counts, strict=True)}

    def subset(self, keep: np.ndarray) -> FaceDataset:
        return FaceDataset(
            self.images[keep], self.labels[keep], [self.sources[i] for i in np.flatnonzero(keep)], Counter(self.skipped)
        )


def load_image_folder(root: str | Path, size: int = 64, *, dedupe: bool = True) -> FaceDataset:
    """Load ``root/<class>/<image>`` (any image size, grayscale or colour).

    Raises:
        DataFileError: If ``root`` is missing, holds no class folder of the five emotions, or no readable image.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataFileError(root, "data folder not found")
    folders = sorted(p for p in root.iterdir() if p.is_dir())
    known = [(p, Emotion.from_alias(p.name)) for p in folders]
    if not any(emotion is not None for _, emotion in known):
        names = ", ".join(p.name for p in folders) or "none"
        raise DataFileError(root, f"no class folder of the five emotions (found: {names}); expected e.g. happy/, sad/")
    images, labels, sources, skipped = [], [], [], Counter[str]()
    for folder, emotion in known:
        files = sorted(p for p in folder.rglob("*") if p.is_file())
        if emotion is None:
            skipped[f"class {folder.name}"] += len(files)
            continue
        for path in files:
            gray = _read(path, size, skipped)
            if gray is not None:
                images.append(gray)
                labels.append(int(emotion))
                sources.append(str(path))
    return _finish(root, images, labels, sources, skipped, size, dedupe)


def load_fer_csv(path: str | Path, usage: str | None = None, size: int = 64, *, dedupe: bool = True) -> FaceDataset:
    """Load FER2013's original CSV (``emotion,pixels,Usage``; 48×48 pixels as space-separated integers).

    FER2013's labels are 0 angry, 1 disgust, 2 fear, 3 happy, 4 sad, 5 surprise, 6 neutral.

    Args:
        usage: Keep only rows of this ``Usage`` (``Training``, ``PublicTest``, ``PrivateTest``); all if ``None``.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(path, "CSV file not found")
    fer_labels = dict(enumerate(("angry", "disgust", "fear", "happy", "sad", "surprise", "neutral")))
    images, labels, sources, skipped = [], [], [], Counter[str]()
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            if not reader.fieldnames or not {"emotion", "pixels"} <= set(reader.fieldnames):
                raise DataFileError(path, "expected the columns emotion,pixels[,Usage]")
            for line, row in enumerate(reader, start=2):
                if usage is not None and row.get("Usage") != usage:
                    continue
                name = fer_labels.get(int(row["emotion"])) if row["emotion"].strip().isdigit() else None
                emotion = Emotion.from_alias(name) if name else None
                if emotion is None:
                    skipped[f"class {name or row['emotion']}"] += 1
                    continue
                try:
                    pixels = np.array(row["pixels"].split(), dtype=np.uint8)
                    side = round(np.sqrt(pixels.size))
                    if side * side != pixels.size or side == 0:
                        raise ValueError(f"{pixels.size} pixels is not a square image")
                except (ValueError, OverflowError):
                    skipped["unreadable"] += 1
                    continue
                gray = to_gray_square(pixels.reshape(side, side), size)
                if gray.std() < BLANK_STD:
                    skipped["blank"] += 1
                    continue
                images.append(gray)
                labels.append(int(emotion))
                sources.append(f"{path.name}:{line}")
    except UnicodeDecodeError as exc:
        raise DataFileError(path, f"not a text CSV file ({exc})") from exc
    return _finish(path, images, labels, sources, skipped, size, dedupe)


def load_splits(root: str | Path, size: int = 64) -> tuple[FaceDataset, FaceDataset]:
    """The training and validation splits of an image-folder root (``train/`` and ``val/``, or alike).

    Training images that also occur in validation are dropped from training (``skipped["in validation"]``).
    """
    root = Path(root)
    if not root.is_dir():
        raise DataFileError(root, "data folder not found")
    splits = {p.name.lower(): p for p in root.iterdir() if p.is_dir()}
    train_dir = next((splits[n] for n in TRAIN_SPLITS if n in splits), None)
    val_dir = next((splits[n] for n in VAL_SPLITS if n in splits), None)
    if train_dir is None or val_dir is None:
        raise DataFileError(
            root,
            f"expected a training and a validation split folder (train/ and val/), "
            f"found: {', '.join(sorted(splits)) or 'none'}",
        )
    # Validation keeps every copy, so that its accuracy compares with published numbers on the same split.
    train, val = load_image_folder(train_dir, size), load_image_folder(val_dir, size, dedupe=False)
    val_hashes = {_hash(img) for img in val.images}
    leaked = np.array([_hash(img) in val_hashes for img in train.images], dtype=bool)
    if leaked.any():
        train = train.subset(~leaked)
        train.skipped["in validation"] += int(leaked.sum())
    return train, val


def _read(path: Path, size: int, skipped: Counter[str]) -> np.ndarray | None:
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        skipped["not an image"] += 1
        return None
    try:
        with Image.open(path) as image:
            gray = to_gray_square(image, size)
    except (OSError, UnidentifiedImageError, ValueError, Image.DecompressionBombError):
        skipped["unreadable"] += 1
        return None
    if gray.std() < BLANK_STD:
        skipped["blank"] += 1
        return None
    return gray


def _hash(image: np.ndarray) -> bytes:
    return hashlib.blake2b(image.tobytes(), digest_size=16).digest()


def _finish(
    where: Path,
    images: list[np.ndarray],
    labels: list[int],
    sources: list[str],
    skipped: Counter[str],
    size: int,
    dedupe: bool,
) -> FaceDataset:
    if not images:
        detail = ", ".join(f"{n} {k}" for k, n in skipped.items()) or "no files"
        raise DataFileError(where, f"no readable face image of the five emotions ({detail})")
    dataset = FaceDataset(np.stack(images), np.array(labels, dtype=np.int64), sources, skipped)
    return _deduplicate(dataset) if dedupe else dataset


def _deduplicate(dataset: FaceDataset) -> FaceDataset:
    groups: dict[bytes, list[int]] = {}
    for index, image in enumerate(dataset.images):
        groups.setdefault(_hash(image), []).append(index)
    keep = np.zeros(len(dataset), dtype=bool)
    for members in groups.values():
        if len({int(dataset.labels[i]) for i in members}) > 1:
            dataset.skipped["conflicting duplicate"] += len(members)
            continue
        keep[members[0]] = True
        if len(members) > 1:
            dataset.skipped["duplicate"] += len(members) - 1
    return dataset.subset(keep) if not keep.all() else dataset
