"""The model that ships inside the package: loads offline, carries its metadata, reads a real smile."""

import socket

import pytest
from skimage import data

from hredm.emotions import Emotion
from hredm.recognition.recognizer import EmotionRecognizer, shipped_model_path


@pytest.fixture
def no_network(monkeypatch):
    """Any attempt to open a network connection fails the test."""

    def refuse(*args, **kwargs):
        raise AssertionError("the shipped model must load without the network")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)


def test_shipped_model_is_one_small_file_with_metadata(no_network):
    path = shipped_model_path()
    assert path.is_file() and path.stat().st_size <= 30_000_000
    recognizer = EmotionRecognizer()
    assert recognizer.metadata["architecture"] == "se_resnet50"
    assert recognizer.metadata["class_names"] == ["anger", "happiness", "neutral", "sadness", "surprise"]
    assert recognizer.metadata["validation"]["n"] == 3036


def test_shipped_model_reads_the_astronauts_smile(no_network):
    face = data.astronaut()[56:171, 167:282]  # the face as OpenCV's Haar cascade finds it, with a 10 % margin
    prediction = EmotionRecognizer().predict_one(face)
    assert prediction.emotion is Emotion.HAPPINESS, prediction.probabilities


def test_inference_and_the_service_need_no_torch():
    """The recogniser runs on onnxruntime alone (torch is the train extra): importing it, or the service, must not
    import torch (it did, through the exporter's metadata reader, until the metadata got a module of its own)."""
    import subprocess
    import sys

    code = "import sys, hredm.recognition.recognizer, hredm.service.app; print('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "False\n"
