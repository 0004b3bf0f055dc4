"""Temperature scaling, the expected calibration error and the threshold the perception smoother waits on."""

import numpy as np
import pytest

from hredm.recognition.calibration import (
    calibrate,
    confidence_threshold,
    expected_calibration_error,
    fit_temperature,
    softmax,
)


def overconfident(n, seed):
    """Logits of a classifier right ~70 % of the time that says so with ~99 % confidence."""
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 5, n)
    predicted = np.where(rng.random(n) < 0.7, labels, rng.integers(0, 5, n))
    logits = rng.normal(0, 1, (n, 5))
    logits[np.arange(n), predicted] += 8
    return logits, labels


def test_calibration_lowers_the_ece_on_a_held_out_slice():
    logits, labels = overconfident(4000, 0)
    fit, held = slice(0, 2000), slice(2000, None)
    temperature = fit_temperature(logits[fit], labels[fit])
    assert temperature > 2  # an over-confident model is cooled
    before = expected_calibration_error(softmax(logits[held]), labels[held])
    after = expected_calibration_error(softmax(logits[held], temperature), labels[held])
    assert before > 0.2 and after < 0.05
    assert (softmax(logits[held], temperature).argmax(1) == logits[held].argmax(1)).all()  # no answer changes


def test_a_calibrated_model_needs_no_temperature():
    rng = np.random.default_rng(1)
    logits = rng.normal(0, 2, (20000, 5))
    labels = np.array([rng.choice(5, p=p) for p in softmax(logits)])  # labels drawn from the model's own beliefs
    assert fit_temperature(logits, labels) == pytest.approx(1.0, abs=0.06)
    assert expected_calibration_error(softmax(logits), labels) < 0.02


def test_the_threshold_is_where_readings_are_right_often_enough():
    probabilities = np.array([[0.9, 0.1]] * 60 + [[0.6, 0.4]] * 60 + [[0.55, 0.45]] * 60)
    labels = np.array([0] * 60 + [0] * 45 + [1] * 15 + [1] * 60)
    threshold, coverage = confidence_threshold(probabilities, labels, precision=0.85)
    assert threshold == pytest.approx(0.6) and coverage == pytest.approx(120 / 180)  # 105 of 120 right: 0.875
    assert confidence_threshold(probabilities, labels, precision=0.99)[0] == pytest.approx(0.9)
    assert confidence_threshold(probabilities[120:], labels[120:], precision=0.99) == (1.0, 0.0)


def test_calibrate_reports_before_after_and_held_out():
    logits, labels = overconfident(3000, 2)
    found = calibrate(logits, labels, "generated", precision=0.6)  # right 70 % of the time, at any confidence
    assert found.ece_after < found.ece_before and found.ece_after_heldout < found.ece_before
    assert found.nll_after < found.nll_before and found.faces == 3000
    assert 0 < found.threshold < 1 and 0 < found.threshold_coverage <= 1
