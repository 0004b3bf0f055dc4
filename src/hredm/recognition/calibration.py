"""Calibrated confidence: temperature scaling (Guo et al., "On Calibration of Modern Neural Networks", 2017), the
expected calibration error, and the confidence threshold the perception smoother waits on.

A network trained with label smoothing is under-confident, one trained without over-confident; one scalar
temperature ``T`` (probabilities ``softmax(logits / T)``) fitted by minimising the negative log-likelihood on held-out
faces fixes most of it without changing a single prediction. The exported model bakes ``T`` into its graph and
records it (and the errors before and after) in its metadata.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np


def softmax(logits: np.ndarray, temperature: float = 1.0, offset: np.ndarray | None = None) -> np.ndarray:
    """``softmax(logits / temperature + offset)`` (``offset``: a per-class shift, the class-prior knob's)."""
    z = logits / temperature if offset is None else logits / temperature + offset
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def nll(logits: np.ndarray, labels: np.ndarray, temperature: float, offset: np.ndarray | None = None) -> float:
    """Mean negative log-likelihood of ``labels`` under ``softmax(logits / temperature + offset)``."""
    p = softmax(logits, temperature, offset)[np.arange(len(labels)), labels]
    return float(-np.log(np.clip(p, 1e-12, None)).mean())


def fit_temperature(
    logits: np.ndarray, labels: np.ndarray, low: float = 0.05, high: float = 20.0, offset: np.ndarray | None = None
) -> float:
    """The temperature that minimises the NLL (golden-section search on log T; the NLL is unimodal in T)."""
    a, b = np.log(low), np.log(high)
    ratio = (np.sqrt(5) - 1) / 2
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    for _ in range(80):
        if nll(logits, labels, float(np.exp(c)), offset) < nll(logits, labels, float(np.exp(d)), offset):
            b = d
        else:
            a = c
        c, d = b - ratio * (b - a), a + ratio * (b - a)
    return float(np.exp((a + b) / 2))


def expected_calibration_error(probabilities: np.ndarray, labels: np.ndarray, bins: int = 15) -> float:
    """ECE: the gap between confidence and accuracy, averaged over ``bins`` equal-width confidence bins weighted by
    how many predictions fall in each (the top class's probability is the confidence)."""
    confidence = probabilities.max(axis=1)
    correct = probabilities.argmax(axis=1) == labels
    edges = np.linspace(0.0, 1.0, bins + 1)
    total = 0.0
    for lo, hi in itertools.pairwise(edges):
        inside = (confidence > lo) & (confidence <= hi)
        if inside.any():
            total += inside.mean() * abs(correct[inside].mean() - confidence[inside].mean())
    return float(total)


def confidence_threshold(probabilities: np.ndarray, labels: np.ndarray, precision: float) -> tuple[float, float]:
    """The lowest confidence ``t`` such that the predictions at or above ``t`` are right at least ``precision`` of
    the time, and the share of faces at or above it (its coverage). ``(1.0, 0.0)`` if no ``t`` reaches it."""
    confidence = probabilities.max(axis=1)
    correct = probabilities.argmax(axis=1) == labels
    order = np.argsort(-confidence, kind="stable")
    ranked = confidence[order]
    running = np.cumsum(correct[order]) / np.arange(1, len(order) + 1)
    # A threshold takes every face at or above it: only the last of a run of equal confidences is a cut.
    cut = np.append(ranked[1:] < ranked[:-1], True)
    ok = np.flatnonzero((running >= precision) & cut)
    ok = ok[ok >= 49]  # at least 50 faces above the threshold, or the estimate means nothing
    if not len(ok):
        return 1.0, 0.0
    last = int(ok.max())
    return float(confidence[order][last]), float((last + 1) / len(order))


@dataclass(frozen=True)
class Calibration:
    """What calibration found on held-out faces, as stored in an exported model's metadata."""

    temperature: float
    ece_before: float
    ece_after: float
    ece_after_heldout: float
    nll_before: float
    nll_after: float
    faces: int
    fitted_on: str
    threshold: float
    threshold_precision: float
    threshold_coverage: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def calibrate(
    logits: np.ndarray, labels: np.ndarray, fitted_on: str, precision: float = 0.85, offset: np.ndarray | None = None
) -> Calibration:
    """Fit the temperature on ``logits`` and derive the threshold from the calibrated probabilities (``offset``:
    the class-prior shift the model will run with, added after the temperature, as the recogniser does)."""
    temperature = fit_temperature(logits, labels, offset=offset)
    before, after = softmax(logits, 1.0, offset), softmax(logits, temperature, offset)
    threshold, coverage = confidence_threshold(after, labels, precision)
    # Two-fold check that the fit is not just memorised: fit on one half, measure on the other, both ways.
    halves = [np.arange(len(labels)) % 2 == k for k in (0, 1)]
    heldout = [
        expected_calibration_error(
            softmax(logits[~half], fit_temperature(logits[half], labels[half], offset=offset), offset), labels[~half]
        )
        for half in halves
    ]
    return Calibration(
        temperature,
        expected_calibration_error(before, labels),
        expected_calibration_error(after, labels),
        float(np.mean(heldout)),
        nll(logits, labels, 1.0, offset),
        nll(logits, labels, temperature, offset),
        len(labels),
        fitted_on,
        threshold,
        precision,
        coverage,
    )
