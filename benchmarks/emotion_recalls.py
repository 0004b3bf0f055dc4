"""Accuracy and the recalls the FER+ issue's targets name, on both label sets of ``val/``, at settings of the
class-prior knob; optionally for an ensemble of two models (the geometric mean of their probabilities).

Run: .venv/bin/python benchmarks/emotion_recalls.py --model M.onnx [--prior-shift 0 0.25 0.5] [--flip]
     [--with OTHER.onnx --weight 0.5]   (default model: the shipped one; ``--with`` makes an ensemble)

Prints, per knob: FER2013 accuracy, macro-F1, anger and sadness recall (FER2013's labels); FER+ majority accuracy,
macro-F1, neutral, anger and sadness recall; the mean probability of the majority and the cross-entropy to the votes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hredm.recognition.data import CLASS_NAMES, ferplus_majority
from hredm.recognition.evaluate import vote_agreement, with_votes
from hredm.recognition.metrics import ClassificationReport
from hredm.recognition.recognizer import EmotionRecognizer, shift_prior


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data/fer2013/val"))
    parser.add_argument("--model", type=Path, help="default: the shipped model")
    parser.add_argument("--with", dest="other", type=Path, help="a second model: their ensemble")
    parser.add_argument("--weight", type=float, default=0.5, help="the first model's weight in the ensemble")
    parser.add_argument("--prior-shift", type=float, nargs="+", default=[0.0])
    parser.add_argument("--flip", action="store_true", help="test-time flip (average with the mirrored crop)")
    args = parser.parse_args()
    faces = with_votes(args.data, 64)
    assert faces.votes is not None

    def probabilities(path: Path | None) -> np.ndarray:
        return EmotionRecognizer(path, prior_shift=0.0, flip_average=args.flip).predict_gray(faces.images)

    p = probabilities(args.model)
    if args.other is not None:
        logs = args.weight * np.log(np.maximum(p, 1e-12))
        logs = logs + (1 - args.weight) * np.log(np.maximum(probabilities(args.other), 1e-12))
        p = np.exp(logs - logs.max(1, keepdims=True))
        p /= p.sum(1, keepdims=True)
    majority, _, _ = ferplus_majority(faces.votes)
    has = majority >= 0
    for shift in args.prior_shift:
        q = shift_prior(p, shift) if shift else p
        fer = ClassificationReport.from_predictions(faces.labels, q.argmax(1), CLASS_NAMES)
        plus = ClassificationReport.from_predictions(majority[has], q[has].argmax(1), CLASS_NAMES)
        rf = {k: v["recall"] for k, v in fer.per_class().items()}
        rp = {k: v["recall"] for k, v in plus.per_class().items()}
        agree = vote_agreement(q, faces.five_votes(), majority)
        print(
            f"knob {shift:+.2f}  FER2013 {fer.accuracy:.4f} F1 {fer.macro_f1:.4f} anger {rf['anger']:.3f} "
            f"sadness {rf['sadness']:.3f} | FER+ {plus.accuracy:.4f} F1 {plus.macro_f1:.4f} neutral "
            f"{rp['neutral']:.3f} anger {rp['anger']:.3f} sadness {rp['sadness']:.3f} | p(majority) "
            f"{agree['mean_majority_probability']} CE {agree['cross_entropy_to_votes']}"
        )


if __name__ == "__main__":
    main()
