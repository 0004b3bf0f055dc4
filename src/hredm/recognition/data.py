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

**FER+ votes** (``ferplus.csv`` beside the split folders; Barsoum et al. 2016, ten taggers per face) join every
image by its FER2013 row (``Training_<row>.png``, ``PublicTest_<row>.png``): ``FaceDataset.votes`` holds the ten vote
counts of ``FERPLUS_COLUMNS``. A CSV that does not match the folder (a row missing, another usage, another
FER2013 class, counts that are not non-negative integers with a positive total) is refused with the first rows
that differ. What the votes are used for:

* **Training** (:func:`for_training`, labels ``ferplus`` or ``blend``): the 158 faces FER+ removed (all ten votes
  "not a face") are dropped, and so are faces whose votes go mostly outside the five emotions (fewer than half
  of their votes on anger, happiness, neutral, sadness and surprise: mostly disgust, fear, contempt, unknown or
  not a face); the rest learn the distribution of their votes over the five.
* **Evaluation** (:func:`ferplus_majority`): a face's FER+ label is the single class with the most of its ten
  votes; a face whose top count is shared (a tie) or whose top class is not one of the five has none, and is
  left out of FER+ accuracy and counted.
"""

from __future__ import annotations

import csv
import hashlib
import re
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
FERPLUS_FILE = "ferplus.csv"
FERPLUS_COLUMNS = (
    *("neutral", "happiness", "surprise", "sadness", "anger"),
    *("disgust", "fear", "contempt", "unknown", "NF"),
)
# Each of the five emotions' column in FERPLUS_COLUMNS, in CLASS_NAMES order.
FIVE_COLUMNS = tuple(FERPLUS_COLUMNS.index(name) for name in ("anger", "happiness", "neutral", "sadness", "surprise"))
_FER_NAME = re.compile(r"^(Training|PublicTest|PrivateTest)_(\d+)$")


@dataclass
class FaceDataset:
    """Preprocessed face crops: ``images[i]`` (uint8, ``size``×``size`` grayscale) has emotion ``labels[i]``."""

    images: np.ndarray
    labels: np.ndarray
    sources: list[str]
    skipped: Counter[str] = field(default_factory=Counter)
    votes: np.ndarray | None = None  # N×10 FER+ vote counts (FERPLUS_COLUMNS), when a ferplus.csv was joined

    def five_votes(self) -> np.ndarray:
        """The FER+ votes of the five emotions, ``N×5`` in ``CLASS_NAMES`` order (counts, not normalised).

        Raises:
            DataFileError: If the dataset has no votes.
        """
        if self.votes is None:
            raise DataFileError(Path(self.sources[0]).parent if self.sources else Path("."), "no FER+ votes joined")
        return self.votes[:, FIVE_COLUMNS]

    def __len__(self) -> int:
        return len(self.labels)

    def class_counts(self) -> dict[str, int]:
        counts = np.bincount(self.labels, minlength=len(CLASS_NAMES))
        return {name: int(n) for name, n in zip(CLASS_NAMES, counts, strict=True)}

    def subset(self, keep: np.ndarray) -> FaceDataset:
        return FaceDataset(
            self.images[keep],
            self.labels[keep],
            [self.sources[i] for i in np.flatnonzero(keep)],
            Counter(self.skipped),
            self.votes[keep] if self.votes is not None else None,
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
    votes_file = root / FERPLUS_FILE
    if votes_file.is_file():
        table = read_ferplus(votes_file)
        train, val = join_votes(train, table, votes_file), join_votes(val, table, votes_file)
    val_hashes = {_hash(img) for img in val.images}
    leaked = np.array([_hash(img) in val_hashes for img in train.images], dtype=bool)
    if leaked.any():
        train = train.subset(~leaked)
        train.skipped["in validation"] += int(leaked.sum())
    return train, val


@dataclass(frozen=True)
class VoteRow:
    """One row of ``ferplus.csv``: where FER2013 put the face, and its ten FER+ vote counts."""

    usage: str
    fer2013_class: str
    votes: tuple[int, ...]


def read_ferplus(path: str | Path) -> dict[int, VoteRow]:
    """``ferplus.csv`` by FER2013 row.

    Raises:
        DataFileError: If the file is missing, lacks a column, repeats a row, or has a count that is not a
            non-negative integer, or a face with no vote at all.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(path, "FER+ votes file not found")
    needed = {"row", "usage", "fer2013_class", *FERPLUS_COLUMNS}
    table: dict[int, VoteRow] = {}
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            missing = needed - set(reader.fieldnames or ())
            if missing:
                raise DataFileError(path, f"missing column(s) {', '.join(sorted(missing))}")
            for line, record in enumerate(reader, start=2):
                try:
                    row = int(record["row"])
                    votes = tuple(int(record[name]) for name in FERPLUS_COLUMNS)
                except (TypeError, ValueError):
                    raise DataFileError(path, f"line {line}: the row and the vote counts must be integers") from None
                if min(votes) < 0 or sum(votes) == 0:
                    raise DataFileError(path, f"line {line}: vote counts must be non-negative with at least one vote")
                if row in table:
                    raise DataFileError(path, f"line {line}: row {row} appears twice")
                table[row] = VoteRow(record["usage"], record["fer2013_class"], votes)
    except UnicodeDecodeError as exc:
        raise DataFileError(path, f"not a text CSV file ({exc})") from exc
    return table


def join_votes(dataset: FaceDataset, table: dict[int, VoteRow], where: Path) -> FaceDataset:
    """``dataset`` with each image's FER+ votes, joined by the FER2013 row in its file name.

    Raises:
        DataFileError: If an image's name carries no FER2013 row, or its row is missing from the table or lies in
            another usage (split) or FER2013 class than the image's own folder says.
    """
    votes, problems = np.zeros((len(dataset), len(FERPLUS_COLUMNS)), dtype=np.float32), []
    for index, source in enumerate(dataset.sources):
        path = Path(source)
        match = _FER_NAME.match(path.stem)
        if match is None:
            problems.append(f"{path.name}: no FER2013 row in the name")
            continue
        usage, row = match.group(1), int(match.group(2))
        entry = table.get(row)
        if entry is None:
            problems.append(f"{path.name}: row {row} missing")
        elif entry.usage != usage:
            problems.append(f"{path.name}: row {row} is {entry.usage} in the CSV")
        elif Emotion.from_alias(entry.fer2013_class) != Emotion.from_alias(path.parent.name):
            problems.append(f"{path.name}: row {row} is {entry.fer2013_class} in the CSV, {path.parent.name} here")
        else:
            votes[index] = entry.votes
    if problems:
        shown = "; ".join(problems[:3]) + (f"; and {len(problems) - 3} more" if len(problems) > 3 else "")
        raise DataFileError(where, f"does not match the images ({len(problems)} of {len(dataset)}): {shown}")
    return FaceDataset(dataset.images, dataset.labels, dataset.sources, Counter(dataset.skipped), votes)


LABELS = ("fer2013", "ferplus", "blend")


def for_training(dataset: FaceDataset, labels: str) -> FaceDataset:
    """The faces a run with these ``labels`` learns from (see the module's docstring).

    ``fer2013``: all of them. ``ferplus`` and ``blend``: without the faces FER+ removed and those whose votes go
    mostly outside the five emotions (each counted in ``skipped``).

    Raises:
        ConfigError: If ``labels`` is unknown. DataFileError: If votes are needed and the dataset has none.
    """
    if labels not in LABELS:
        from hredm.errors import ConfigError

        raise ConfigError(f"unknown labels {labels!r}; expected one of {', '.join(LABELS)}")
    if labels == "fer2013":
        return dataset
    five, total = dataset.five_votes().sum(1), dataset.votes.sum(1)  # type: ignore[union-attr]
    # FER+ removed exactly the faces that all their taggers called not a face.
    removed = dataset.votes[:, FERPLUS_COLUMNS.index("NF")] == total  # type: ignore[index]
    outside = ~removed & (five * 2 < total)
    kept = dataset.subset(~(removed | outside))
    kept.skipped["removed by FER+"] += int(removed.sum())
    kept.skipped["FER+ votes mostly outside the five"] += int(outside.sum())
    return kept


def training_targets(dataset: FaceDataset, labels: str, vote_weight: float = 0.5) -> np.ndarray:
    """``N×5`` target distributions: FER2013's label one-hot, the FER+ votes over the five normalised, or
    ``vote_weight`` of the votes blended with ``1 - vote_weight`` of the label."""
    onehot = np.eye(len(CLASS_NAMES), dtype=np.float32)[dataset.labels]
    if labels == "fer2013":
        return onehot
    five = dataset.five_votes().astype(np.float32)
    sums = five.sum(1, keepdims=True)
    # A face with no vote on the five (possible only for a face for_training did not filter) keeps its label.
    votes = np.where(sums > 0, five / np.maximum(sums, 1), onehot)
    weight = 1.0 if labels == "ferplus" else vote_weight
    return (weight * votes + (1 - weight) * onehot).astype(np.float32)


def ferplus_majority(votes: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Each face's FER+ label (an index of ``CLASS_NAMES``, or -1 for none) from ``N×10`` votes, with how many
    faces had a tie at the top and how many a top class outside the five."""
    votes = np.asarray(votes)
    top = votes.max(1, keepdims=True)
    ties = (votes == top).sum(1) > 1
    best = votes.argmax(1)
    five_index = {column: i for i, column in enumerate(FIVE_COLUMNS)}
    labels = np.array([five_index.get(int(b), -1) for b in best], dtype=np.int64)
    outside = ~ties & (labels < 0)
    labels[ties] = -1
    return labels, int(ties.sum()), int(outside.sum())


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
