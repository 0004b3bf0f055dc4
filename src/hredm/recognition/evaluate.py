"""Evaluate an emotion model on any image-folder set of face crops."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from hredm.recognition.data import CLASS_NAMES, load_image_folder
from hredm.recognition.metrics import ClassificationReport
from hredm.recognition.recognizer import EmotionRecognizer


@dataclass
class Evaluation:
    """A classification report and what was skipped while loading the images."""

    report: ClassificationReport
    skipped: Counter[str]


def evaluate_folder(data: str | Path, recognizer: EmotionRecognizer) -> Evaluation:
    """Classify every readable crop of ``data/<class>/*`` and compare with the folder's label.

    Every copy is kept (no deduplication), so that the numbers compare with others' on the same images;
    unreadable files, blank images and classes outside the five are skipped and counted.
    """
    dataset = load_image_folder(data, recognizer.preprocessing.size, dedupe=False)
    probabilities = recognizer.predict_gray(dataset.images)
    report = ClassificationReport.from_predictions(dataset.labels, probabilities.argmax(1), CLASS_NAMES)
    return Evaluation(report, dataset.skipped)
