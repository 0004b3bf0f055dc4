"""Two emotion models on the same faces: accuracy of each, the faces only one reads right, and McNemar's exact
test of whether the difference is more than chance (the rule for shipping a retrained model).

Run: .venv/bin/python benchmarks/emotion_paired.py [--data ../shared/data/fer2013/val] --model NEW.onnx
     [--baseline OLD.onnx (default: the shipped model)]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from scipy.stats import binomtest

from hredm.recognition.data import load_image_folder
from hredm.recognition.recognizer import EmotionRecognizer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data/fer2013/val"))
    parser.add_argument("--model", type=Path, required=True)
    parser.add_argument("--baseline", type=Path, help="default: the shipped model")
    args = parser.parse_args()
    data = load_image_folder(args.data)
    old = EmotionRecognizer(args.baseline).predict_gray(data.images).argmax(1) == data.labels
    new = EmotionRecognizer(args.model).predict_gray(data.images).argmax(1) == data.labels
    only_new, only_old = int((new & ~old).sum()), int((old & ~new).sum())
    p = binomtest(only_new, only_new + only_old).pvalue if only_new + only_old else 1.0
    print(f"{len(data)} faces from {args.data}")
    print(f"  baseline {old.mean():.4f}, model {new.mean():.4f} ({(new.mean() - old.mean()) * 100:+.2f} points)")
    print(f"  right only with the model {only_new}, only with the baseline {only_old}; McNemar exact p = {p:.3f}")


if __name__ == "__main__":
    main()
