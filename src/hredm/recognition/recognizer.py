"""Emotion recognition at inference time: the exported ONNX model on onnxruntime (no torch needed)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np
from PIL import Image

from hredm.emotions import EMOTIONS, Emotion
from hredm.onnx_session import open_session
from hredm.recognition.metadata import parse_metadata
from hredm.recognition.preprocess import Preprocessing, normalize, to_gray_square

SHIPPED_MODEL = "emotion_se_resnet50.onnx"
PRIOR_GAP = np.array([0.6208, -0.0274, -0.5053, 0.3899, 0.0184], dtype=np.float32)
"""log(FER2013 label share) - log(FER+ vote share) of each emotion on FER2013's five-class training faces (anger,
happiness, neutral, sadness, surprise): FER2013's single labels call faces angry and sad far more often than ten
people's votes do, and neutral far less. A recogniser's ``prior_shift`` adds that many times this gap to its
log-probabilities: 0 reads as it was trained, 1 moves a model trained on the votes to FER2013's class prior, and
a negative shift moves towards FER+'s (see docs/recognition.md, the trade-off curve)."""

FaceImage = np.ndarray | Image.Image


def shipped_model_path() -> Path:
    """The model that ships inside the package (see ``weights/MODEL_CARD.md``)."""
    return Path(str(resources.files("hredm.recognition") / "weights" / SHIPPED_MODEL))


@dataclass(frozen=True)
class EmotionPrediction:
    """The recogniser's answer for one face crop."""

    emotion: Emotion
    confidence: float
    probabilities: dict[str, float]


class EmotionRecognizer:
    """Probabilities over the five emotions for face crops.

    Args:
        model_path: An ONNX model exported by ``hredm emotion export``; the shipped model by default.
        threads: onnxruntime intra-op threads.
        spin: Let onnxruntime's threads spin-wait between runs. Off by default: the perception pipeline runs the
            detector and the recogniser in turn, and each one's spinning threads took the cores from the other
            (`benchmarks/perception_speed.py`: 43 frames/s with spinning, 83 without); alone, spinning saves about
            1 ms of a 7.6 ms batch-1 run.
        flip_average: Also classify the mirrored crop and average (test-time flip; twice the compute).
        blur_sigma: Override the model's low-pass (see ``preprocess.py``); ``None`` keeps the model's own.
        tone: Override the model's tone step: a name of ``TONES``, ``"none"`` for no step; ``None`` keeps the
            model's own (to measure what the step buys; a model is meant to run with its own).
        prior_shift: The class-prior knob (see :data:`PRIOR_GAP`); ``None`` keeps the model's own (its metadata's
            ``prior_shift``, 0 when it has none). Its calibration was fitted at the model's own shift.

    Raises:
        DataFileError: If the model is missing, corrupt, or not an hredm model of the five emotions.
    """

    def __init__(
        self,
        model_path: str | Path | None = None,
        threads: int = 2,
        flip_average: bool = False,
        blur_sigma: float | None = None,
        tone: str | None = None,
        spin: bool = False,
        prior_shift: float | None = None,
    ) -> None:
        path = Path(model_path) if model_path is not None else shipped_model_path()
        self.session = open_session(path, "emotion model", threads, spin)
        self.metadata = parse_metadata(path, self.session.get_modelmeta().custom_metadata_map)
        self.preprocessing = Preprocessing.from_dict(self.metadata["preprocessing"])
        if blur_sigma is not None:
            self.preprocessing = replace(self.preprocessing, blur_sigma=blur_sigma)
        if tone is not None:
            self.preprocessing = replace(self.preprocessing, tone=None if tone == "none" else tone)
        self.path = path
        self.flip_average = flip_average
        calibration = self.metadata.get("calibration") or {}
        self.temperature: float = float(calibration.get("temperature", 1.0))
        self.threshold: float | None = calibration.get("threshold")
        """The calibrated confidence above which readings were right ``calibration.threshold_precision`` of the
        time on held-out faces (``None`` for a model without calibration)."""
        self.prior_shift = float(self.metadata.get("prior_shift", 0.0) if prior_shift is None else prior_shift)
        if not np.isfinite(self.prior_shift) or abs(self.prior_shift) > 10:
            from hredm.errors import ConfigError

            raise ConfigError(f"prior shift must be a number in [-10, 10], got {self.prior_shift}")
        self._input = self.session.get_inputs()[0].name

    def predict(self, faces: Sequence[FaceImage], batch_size: int = 64) -> np.ndarray:
        """Probabilities ``N×5`` (Table 4's order) for face crops of any size, grayscale or colour.

        Raises:
            ConfigError: If a face is not an image array of a supported shape.
        """
        gray = np.stack([to_gray_square(face, self.preprocessing.size) for face in faces]) if faces else None
        if gray is None:
            return np.zeros((0, len(EMOTIONS)), dtype=np.float32)
        return self.predict_gray(gray, batch_size)

    def predict_gray(self, gray: np.ndarray, batch_size: int = 64) -> np.ndarray:
        """Probabilities for already preprocessed uint8 ``N×S×S`` crops."""
        out = []
        for start in range(0, len(gray), batch_size):
            x = normalize(gray[start : start + batch_size], self.preprocessing)
            probabilities = self.session.run(None, {self._input: x})[0]
            if self.flip_average:
                mirrored = self.session.run(None, {self._input: np.ascontiguousarray(x[..., ::-1])})[0]
                probabilities = (probabilities + mirrored) / 2
            out.append(probabilities)
        probabilities = np.concatenate(out).astype(np.float32)
        return shift_prior(probabilities, self.prior_shift) if self.prior_shift else probabilities

    def predict_one(self, face: FaceImage) -> EmotionPrediction:
        """The most likely emotion of one crop, with its probability and all five."""
        probabilities = self.predict([face])[0]
        best = int(np.argmax(probabilities))
        return EmotionPrediction(
            Emotion(best), float(probabilities[best]), {e.label: float(probabilities[e]) for e in EMOTIONS}
        )


def shift_prior(probabilities: np.ndarray, shift: float) -> np.ndarray:
    """``probabilities`` (``N×5``) with ``shift`` times :data:`PRIOR_GAP` added to their logarithms, renormalised."""
    logits = np.log(np.maximum(probabilities, 1e-12)) + shift * PRIOR_GAP
    logits -= logits.max(axis=1, keepdims=True)
    shifted = np.exp(logits)
    return (shifted / shifted.sum(axis=1, keepdims=True)).astype(np.float32)
