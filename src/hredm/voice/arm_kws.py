"""ARM's DS-CNN keyword spotter (Hello Edge, Zhang et al. 2017), trained on real speech: 12 classes of one second.

The network of ARM-software/ML-KWS-for-MCU's ``DS_CNN_L.pb`` (Apache 2.0, ``weights/kws_arm_ds_cnn_l.md``),
converted to ONNX by ``tools/convert_arm_kws.py``; its front end is TensorFlow's legacy ``AudioSpectrogram`` +
``Mfcc``, copied in numpy (:mod:`hredm.voice.tf_mfcc`, parameters from the model's metadata). Together they give
TensorFlow's own probabilities to about 1e-6 (``tests/voice/test_arm_kws.py``). Trained on Google Speech
Commands v0.01: thousands of speakers on their own phones and laptops, one word centred in one second at 16 kHz.
It says nothing about sentences, and was not trained on speech of people with speech impairments.

Inference needs numpy and onnxruntime only.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hredm.errors import DataFileError
from hredm.onnx_session import open_session
from hredm.voice.tf_mfcc import FrontEnd

WEIGHTS = Path(__file__).with_name("weights") / "kws_arm_ds_cnn_l.onnx"
CLASSES = ("_silence_", "_unknown_", "yes", "no", "up", "down", "left", "right", "on", "off", "stop", "go")
"""The outputs, in order (upstream ``labels.txt``)."""


class ArmKws:
    """The shipped DS-CNN (or another size converted by ``tools/convert_arm_kws.py``).

    Attributes:
        classes: The outputs' labels, in order (from the model's metadata).
        front_end: The MFCC parameters the network was trained with (from the model's metadata).

    Raises:
        DataFileError: If the model is missing or not a converted ARM DS-CNN.
    """

    def __init__(self, path: str | Path = WEIGHTS) -> None:
        path = Path(path)
        self._session = open_session(path, "the ARM keyword-spotting model", threads=1)
        meta = self._session.get_modelmeta().custom_metadata_map
        try:
            self.classes = tuple(str(c) for c in json.loads(meta["classes"]))
            self.front_end = FrontEnd.from_dict(json.loads(meta["front_end"]))
        except (KeyError, ValueError, TypeError) as exc:
            raise DataFileError(str(path), f"not a converted ARM DS-CNN (its metadata: {exc})") from exc
        (given,) = self._session.get_inputs()
        wanted = [self.front_end.frames, self.front_end.dct_coefficient_count]
        if given.name != "mfcc" or list(given.shape[1:]) != wanted:
            raise DataFileError(str(path), f"takes {given.name} {given.shape}; its front end gives [N, *{wanted}]")

    def features(self, audio: np.ndarray, rate: int = 16_000) -> np.ndarray:
        """float32 ``[frames, coefficients]`` of one clip (float samples in [-1, 1), cut or padded to 1 s)."""
        if rate != self.front_end.sample_rate:
            raise ValueError(f"{rate} Hz audio: the model takes {self.front_end.sample_rate} Hz")
        return self.front_end.features(audio)

    def run(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The network alone on ``[N, frames, coefficients]``: (probabilities ``[N, 12]``, embedding ``[N, C]``)."""
        x = np.ascontiguousarray(features, dtype=np.float32)
        probabilities, embedding = self._session.run(["probabilities", "embedding"], {"mfcc": x})
        return probabilities, embedding

    def probabilities(self, audio: np.ndarray, rate: int = 16_000) -> np.ndarray:
        """The 12 class probabilities of one clip (in :attr:`classes` order)."""
        return self.run(self.features(audio, rate)[None])[0][0]

    def embedding(self, audio: np.ndarray, rate: int = 16_000) -> np.ndarray:
        """The pooled features the last layer reads, of one clip (276 for the L model)."""
        return self.run(self.features(audio, rate)[None])[1][0]
