"""Evaluate an emotion model on any image-folder set of face crops, against FER2013's labels or FER+'s votes."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hredm.errors import DataFileError
from hredm.recognition.data import (
    CLASS_NAMES,
    FERPLUS_FILE,
    FaceDataset,
    ferplus_majority,
    join_votes,
    load_image_folder,
    read_ferplus,
)
from hredm.recognition.metrics import ClassificationReport
from hredm.recognition.recognizer import EmotionRecognizer

LABEL_SETS = ("fer2013", "ferplus")


@dataclass
class Evaluation:
    """A classification report, what was skipped while loading the images, and with FER+'s labels how the model
    agrees with the votes."""

    report: ClassificationReport
    skipped: Counter[str]
    labels: str = "fer2013"
    agreement: dict[str, Any] = field(default_factory=dict)


def votes_file(data: str | Path) -> Path:
    """The ``ferplus.csv`` of an image folder: in it, or beside it (``val/`` of a root holding the CSV).

    Raises:
        DataFileError: If there is none.
    """
    data = Path(data)
    for candidate in (data / FERPLUS_FILE, data.parent / FERPLUS_FILE):
        if candidate.is_file():
            return candidate
    raise DataFileError(data, f"FER+ labels need {FERPLUS_FILE} in the folder or beside it; found none")


def with_votes(data: str | Path, size: int) -> FaceDataset:
    """Every readable crop of ``data`` (no deduplication) with its FER+ votes."""
    where = votes_file(data)
    return join_votes(load_image_folder(data, size, dedupe=False), read_ferplus(where), where)


def evaluate_folder(
    data: str | Path, recognizer: EmotionRecognizer, labels: str = "fer2013", dataset: FaceDataset | None = None
) -> Evaluation:
    """Classify every readable crop of ``data/<class>/*`` and compare with its label.

    ``fer2013``: the folder's label (FER2013's single label). ``ferplus``: the majority of the face's FER+ votes;
    faces without one (a tie at the top, or a top class outside the five) are left out and counted, and the
    agreement with the vote distribution is measured too: the mean probability given to the majority class, and
    the cross-entropy from the votes over the five (normalised) to the model's probabilities.

    Every copy is kept (no deduplication), so that the numbers compare with others' on the same images;
    unreadable files, blank images and classes outside the five are skipped and counted.

    Raises:
        ConfigError: If ``labels`` is unknown. DataFileError: For a missing folder or, with FER+ labels, a
            missing or mismatched ``ferplus.csv``.
    """
    if labels not in LABEL_SETS:
        from hredm.errors import ConfigError

        raise ConfigError(f"unknown labels {labels!r}; expected one of {', '.join(LABEL_SETS)}")
    size = recognizer.preprocessing.size
    if dataset is None:
        dataset = with_votes(data, size) if labels == "ferplus" else load_image_folder(data, size, dedupe=False)
    probabilities = recognizer.predict_gray(dataset.images)
    if labels == "fer2013":
        report = ClassificationReport.from_predictions(dataset.labels, probabilities.argmax(1), CLASS_NAMES)
        return Evaluation(report, dataset.skipped)
    assert dataset.votes is not None
    majority, ties, outside = ferplus_majority(dataset.votes)
    has = majority >= 0
    report = ClassificationReport.from_predictions(majority[has], probabilities[has].argmax(1), CLASS_NAMES)
    skipped = Counter(dataset.skipped)
    skipped["FER+ tie at the top"] += ties
    skipped["FER+ majority outside the five"] += outside
    return Evaluation(report, skipped, "ferplus", vote_agreement(probabilities, dataset.five_votes(), majority))


def vote_agreement(probabilities: np.ndarray, five_votes: np.ndarray, majority: np.ndarray) -> dict[str, Any]:
    """How a model's probabilities agree with ten people's votes (see :func:`evaluate_folder`)."""
    has = majority >= 0
    given = probabilities[has, majority[has]]
    counted = five_votes.sum(1) > 0
    target = five_votes[counted] / five_votes[counted].sum(1, keepdims=True)
    cross_entropy = -(target * np.log(np.maximum(probabilities[counted], 1e-12))).sum(1)
    return {
        "faces_with_majority": int(has.sum()),
        "mean_majority_probability": round(float(given.mean()), 4) if has.any() else None,
        "cross_entropy_to_votes": round(float(cross_entropy.mean()), 4) if counted.any() else None,
        "faces_with_votes": int(counted.sum()),
    }
