"""Fixtures of the perception tests."""

import pytest

from hredm.perception.pipeline import PerceptionPipeline
from hredm.recognition.recognizer import EmotionRecognizer


@pytest.fixture
def pipeline(tiny_onnx):
    """The whole layer with the tiny test model (the shipped model's accuracy is measured elsewhere)."""
    return PerceptionPipeline(EmotionRecognizer(tiny_onnx))
