"""Can any per-class logit offset meet all of the FER+ issue's targets at once? A wider knob than the class-prior
one (``prior_shift`` moves along one direction): an offset for anger, sadness and neutral each (−1 to 1 in steps
of 0.1) and for surprise (−0.2, 0, 0.2), added to the model's log-probabilities on ``val/``.

Targets: FER+ majority accuracy ≥ 0.78, FER+ neutral recall ≥ 0.70, FER2013 accuracy ≥ 0.74, FER2013 anger and
sadness recall ≥ 0.648 and ≥ 0.622. Prints, per model, the offsets whose worst margin to the targets is largest
(positive: all met), and the five numbers there. Chosen on ``val/`` itself: optimistic, a bound.

Run: .venv/bin/python benchmarks/emotion_class_offsets.py [--model M.onnx ...]   (default: the shipped model)
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np

from hredm.recognition.data import CLASS_NAMES, ferplus_majority
from hredm.recognition.evaluate import with_votes
from hredm.recognition.recognizer import EmotionRecognizer

TARGETS = np.array([0.78, 0.70, 0.74, 0.648, 0.622])
NAMES = ("FER+", "FER+ neutral", "FER2013", "FER2013 anger", "FER2013 sadness")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data/fer2013/val"))
    parser.add_argument("--model", type=Path, nargs="*", default=[None])
    args = parser.parse_args()
    faces = with_votes(args.data, 64)
    assert faces.votes is not None
    majority, _, _ = ferplus_majority(faces.votes)
    has, labels = majority >= 0, faces.labels
    index = {c: i for i, c in enumerate(CLASS_NAMES)}

    def recall(truth: np.ndarray, predicted: np.ndarray, c: str) -> float:
        return float(np.mean(predicted[truth == index[c]] == index[c]))

    grid = np.round(np.arange(-1.0, 1.01, 0.1), 2)
    for path in args.model:
        log_p = np.log(np.maximum(EmotionRecognizer(path, prior_shift=0.0).predict_gray(faces.images), 1e-12))
        best: tuple[float, np.ndarray, np.ndarray] | None = None
        for anger, sadness, neutral, surprise in itertools.product(grid, grid, grid, (-0.2, 0.0, 0.2)):
            offset = np.zeros(len(CLASS_NAMES))
            offset[[index["anger"], index["sadness"], index["neutral"], index["surprise"]]] = (
                anger, sadness, neutral, surprise,
            )  # fmt: skip
            a = (log_p + offset).argmax(1)
            plus = [np.mean(a[has] == majority[has]), recall(majority[has], a[has], "neutral")]
            fer = [np.mean(a == labels), recall(labels, a, "anger"), recall(labels, a, "sadness")]
            got = np.array(plus + fer)
            margin = float((got - TARGETS).min())
            if best is None or margin > best[0]:
                best = (margin, offset, got)
        assert best is not None
        margin, offset, got = best
        shown = ", ".join(f"{c} {v:+.1f}" for c, v in zip(CLASS_NAMES, offset, strict=True) if v)
        print(f"{path or 'shipped'}: worst margin {margin:+.3f} at offsets {shown or 'none'}: "
              + ", ".join(f"{n} {v:.3f}" for n, v in zip(NAMES, got, strict=True)))  # fmt: skip


if __name__ == "__main__":
    main()
