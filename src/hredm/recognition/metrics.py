"""Classification metrics over the five emotions: accuracy, macro-F1, per-class precision/recall/F1, confusion."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class ClassificationReport:
    """Metrics of predictions against labels; ``confusion[true, predicted]``."""

    class_names: tuple[str, ...]
    confusion: np.ndarray

    @classmethod
    def from_predictions(
        cls, labels: np.ndarray, predicted: np.ndarray, class_names: tuple[str, ...]
    ) -> ClassificationReport:
        k = len(class_names)
        confusion = np.bincount(labels * k + predicted, minlength=k * k).reshape(k, k)
        return cls(class_names, confusion)

    @property
    def n(self) -> int:
        return int(self.confusion.sum())

    @property
    def accuracy(self) -> float:
        return float(np.trace(self.confusion) / max(self.n, 1))

    def per_class(self) -> dict[str, dict[str, float]]:
        tp = np.diag(self.confusion).astype(float)
        predicted, actual = self.confusion.sum(axis=0), self.confusion.sum(axis=1)
        precision = np.divide(tp, predicted, out=np.zeros_like(tp), where=predicted > 0)
        recall = np.divide(tp, actual, out=np.zeros_like(tp), where=actual > 0)
        denom = precision + recall
        f1 = np.divide(2 * precision * recall, denom, out=np.zeros_like(tp), where=denom > 0)
        return {
            name: {"precision": float(p), "recall": float(r), "f1": float(f), "support": int(s)}
            for name, p, r, f, s in zip(self.class_names, precision, recall, f1, actual, strict=True)
        }

    @property
    def macro_f1(self) -> float:
        return float(np.mean([m["f1"] for m in self.per_class().values()]))

    def to_dict(self) -> dict[str, Any]:
        return {
            "n": self.n,
            "accuracy": self.accuracy,
            "macro_f1": self.macro_f1,
            "per_class": self.per_class(),
            "confusion": {"classes": list(self.class_names), "matrix": self.confusion.tolist()},
        }

    def confusion_text(self) -> str:
        """The confusion matrix as text: rows true classes, columns predicted."""
        width = max(len(c) for c in self.class_names) + 1
        head = "true \\ predicted".ljust(width + 6) + "".join(c[:9].rjust(10) for c in self.class_names)
        rows = [
            name.ljust(width + 6) + "".join(str(v).rjust(10) for v in row)
            for name, row in zip(self.class_names, self.confusion, strict=True)
        ]
        return "\n".join([head, *rows])
