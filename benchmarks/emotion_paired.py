"""Two emotion models on the same faces: accuracy of each, the faces only one reads right, and McNemar's exact
test of whether the difference is more than chance (the rule for shipping a retrained model).

Run: .venv/bin/python benchmarks/emotion_paired.py [--data ../shared/data/fer2013/val] --model NEW.onnx
     [--baseline OLD.onnx (default: the shipped model)] [--labels fer2013|ferplus|both]
     [--prior-shift K] [--baseline-prior-shift K]

With FER+ labels (``ferplus.csv`` beside the folder): against the majority of ten votes, on the faces that have one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from hredm.recognition.data import ferplus_majority, load_image_folder
from hredm.recognition.evaluate import with_votes
from hredm.recognition.recognizer import EmotionRecognizer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data/fer2013/val"))
    parser.add_argument("--model", type=Path, required=True)
    parser.add_argument("--baseline", type=Path, help="default: the shipped model")
    parser.add_argument("--labels", choices=("fer2013", "ferplus", "both"), default="fer2013")
    parser.add_argument("--prior-shift", type=float, default=None, help="the model's class-prior knob")
    parser.add_argument("--baseline-prior-shift", type=float, default=None, help="the baseline's")
    args = parser.parse_args()
    votes = args.labels != "fer2013"
    data = with_votes(args.data, 64) if votes else load_image_folder(args.data, dedupe=False)
    old = EmotionRecognizer(args.baseline, prior_shift=args.baseline_prior_shift).predict_gray(data.images).argmax(1)
    new = EmotionRecognizer(args.model, prior_shift=args.prior_shift).predict_gray(data.images).argmax(1)
    sets = {"fer2013": (data.labels, np.ones(len(data), dtype=bool))}
    if votes:
        assert data.votes is not None
        majority, _, _ = ferplus_majority(data.votes)
        sets["ferplus"] = (majority, majority >= 0)
    for name in ("fer2013", "ferplus") if args.labels == "both" else (args.labels,):
        labels, has = sets[name]
        compare(name, args.data, old[has] == labels[has], new[has] == labels[has])


def compare(name: str, where: Path, old: np.ndarray, new: np.ndarray) -> None:
    only_new, only_old = int((new & ~old).sum()), int((old & ~new).sum())
    p = binomtest(only_new, only_new + only_old).pvalue if only_new + only_old else 1.0
    print(f"{len(old)} faces from {where}, {name} labels")
    print(f"  baseline {old.mean():.4f}, model {new.mean():.4f} ({(new.mean() - old.mean()) * 100:+.2f} points)")
    print(f"  right only with the model {only_new}, only with the baseline {only_old}; McNemar exact p = {p:.3g}")


if __name__ == "__main__":
    main()
