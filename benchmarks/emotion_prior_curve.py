"""The class-prior knob's trade-off: accuracy against FER+'s majority and against FER2013's labels, over the shift.

``EmotionRecognizer(prior_shift=k)`` adds ``k`` times the gap between FER2013's label prior and FER+'s vote prior
(``recognizer.PRIOR_GAP``) to the model's log-probabilities. A positive shift reads more anger and sadness (as
FER2013's single labels do), a negative one more neutral (as ten people's votes do). Each model's probabilities
on ``val/`` are computed once, then shifted. Prints the table and draws both models' curves in one figure.

Run: .venv/bin/python benchmarks/emotion_prior_curve.py --data ../shared/data/fer2013/val \
    --model NEW.onnx --baseline OLD.onnx [--out docs/images/prior-curve.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def curve(model: Path | None, data: Path, shifts: np.ndarray) -> tuple[str, list[tuple[float, float, float]]]:
    from hredm.recognition.data import ferplus_majority
    from hredm.recognition.evaluate import with_votes
    from hredm.recognition.recognizer import EmotionRecognizer, shift_prior

    recognizer = EmotionRecognizer(model, prior_shift=0.0)
    faces = with_votes(data, recognizer.preprocessing.size)
    assert faces.votes is not None
    probabilities = recognizer.predict_gray(faces.images)
    majority, _, _ = ferplus_majority(faces.votes)
    has = majority >= 0
    rows = []
    for shift in shifts:
        predicted = shift_prior(probabilities, float(shift)).argmax(1)
        rows.append(
            (float(shift), float((predicted[has] == majority[has]).mean()), float((predicted == faces.labels).mean()))
        )
    return recognizer.path.name if model is None else str(model), rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data/fer2013/val"), help="val/ with ferplus.csv")
    parser.add_argument("--model", type=Path, default=None, help="the model (default: the shipped one)")
    parser.add_argument("--baseline", type=Path, default=None, help="a second model to compare with")
    parser.add_argument("--out", type=Path, default=None, help="write the figure (PNG) here")
    args = parser.parse_args()
    shifts = np.round(np.arange(-1.0, 2.01, 0.25), 2)
    models = [("model", args.model)] + ([("baseline", args.baseline)] if args.baseline is not None else [])
    curves = []
    for label, path in models:
        name, rows = curve(path, args.data, shifts)
        curves.append((label, name, rows))
        print(f"{label}: {name}")
        print("  shift  FER+ majority  FER2013 labels")
        for shift, plus, fer in rows:
            print(f"  {shift:5.2f}  {plus:13.4f}  {fer:14.4f}")
    if args.out is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        figure, axes = plt.subplots(figsize=(6.4, 4.8))
        for label, name, rows in curves:
            plus, fer = [r[1] for r in rows], [r[2] for r in rows]
            axes.plot(fer, plus, marker="o", label=f"{label}: {Path(name).name}")
            for shift, x, y in ((r[0], r[2], r[1]) for r in rows):
                if shift in (-1.0, 0.0, 1.0, 2.0):
                    axes.annotate(f"{shift:g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
        axes.set_xlabel("accuracy, FER2013's labels (val/)")
        axes.set_ylabel("accuracy, FER+ majority of ten votes (val/)")
        axes.set_title("The class-prior knob (points: prior shift)")
        axes.grid(alpha=0.3)
        axes.legend()
        figure.tight_layout()
        args.out.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(args.out, dpi=120)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
