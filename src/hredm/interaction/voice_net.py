"""A small word classifier for the voice channel: is this utterance "yes", "no", another word, or noise?

pocketsphinx's acoustic model (trained on read speech) separates "yes" from its sound-alikes poorly on the voices
we can measure here: it decodes a plain "yes" as "yeah" or "yet" for most of espeak-ng's voices, and "guess" or
"not yes" as "yes" for some. This network is the second judge, trained for exactly this one decision: four
classes over the log-mel spectrogram of one utterance. It was trained on synthetic speech only
(``hredm voice train``; ``interaction/voice_train.py`` says how), on the tuning half of espeak-ng's voices; its
numbers are measured on the other half and on other synthesisers' voices (``benchmarks/voice_consent.py``).

Inference needs numpy and onnxruntime only; the weights ship in ``interaction/weights/yesno.onnx`` (under a
megabyte), with the yes threshold chosen on held-out tuning voices in the model's metadata.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from hredm.errors import DataFileError

RATE = 16_000
CLASSES = ("yes", "no", "other", "noise")
"""The classifier's outputs, in order."""
N_MELS = 40
FRAMES = 160
"""1.6 s of 10 ms frames: utterances are centred in this window (longer ones are cut; the recogniser rejects
utterances over 1.6 s before they get here)."""
FLOOR_DB = 80.0
WEIGHTS = Path(__file__).with_name("weights") / "yesno.onnx"


@lru_cache(maxsize=1)
def _mel_filters() -> np.ndarray:
    n_fft, low, high = 512, 60.0, 7600.0

    def mel(f: np.ndarray | float) -> np.ndarray:
        return 2595.0 * np.log10(1.0 + np.asarray(f) / 700.0)

    edges = 700.0 * (10 ** (np.linspace(mel(low), mel(high), N_MELS + 2) / 2595.0) - 1.0)
    bins = np.fft.rfftfreq(n_fft, 1 / RATE)
    filters = np.zeros((N_MELS, len(bins)))
    for i in range(N_MELS):
        left, centre, right = edges[i], edges[i + 1], edges[i + 2]
        rising = (bins - left) / (centre - left)
        falling = (right - bins) / (right - centre)
        filters[i] = np.maximum(0.0, np.minimum(rising, falling))
    return filters


def features(samples: np.ndarray) -> np.ndarray:
    """The network's input for one utterance (int16 at 16 kHz): log-mel energies in dB below the utterance's
    loudest, scaled to [-1, 0], centred in :data:`FRAMES` frames (silence, -1, around it). Shape (40, 160)."""
    x = np.asarray(samples, dtype=np.float64) / 32768.0
    x = np.append(x[:1], x[1:] - 0.97 * x[:-1])  # pre-emphasis
    win, hop = 400, 160
    if len(x) < win:
        x = np.pad(x, (0, win - len(x)))
    n = 1 + (len(x) - win) // hop
    frames = np.lib.stride_tricks.sliding_window_view(x, win)[::hop][:n] * np.hanning(win)
    power = np.abs(np.fft.rfft(frames, 512)) ** 2
    db = 10 * np.log10(power @ _mel_filters().T + 1e-10)
    db = np.clip(db - db.max(), -FLOOR_DB, 0.0) / FLOOR_DB
    out = np.full((FRAMES, N_MELS), -1.0)
    if n > FRAMES:
        start = (n - FRAMES) // 2
        db = db[start : start + FRAMES]
        n = FRAMES
    at = (FRAMES - n) // 2
    out[at : at + n] = db
    return out.T.astype(np.float32)


@dataclass(frozen=True)
class WordScores:
    """The classifier's probabilities for one utterance."""

    yes: float
    no: float
    other: float
    noise: float

    def best(self) -> str:
        values = (self.yes, self.no, self.other, self.noise)
        return CLASSES[int(np.argmax(values))]


class WordNet:
    """The shipped classifier (or another one exported by ``hredm voice train``).

    Attributes:
        yes_threshold: The probability of "yes" an utterance needs to be a yes (from the model's metadata).
        no_threshold: The same for "no".

    Raises:
        DataFileError: If the model is missing or not one of ours.
    """

    def __init__(self, path: str | Path = WEIGHTS) -> None:
        import onnxruntime as ort

        path = Path(path)
        if not path.is_file():
            raise DataFileError(str(path), "the voice channel's word model is missing (reinstall hredm)")
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1  # one utterance at a time, beside the session loop
        options.inter_op_num_threads = 1
        try:
            self._session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own untyped errors for a file it cannot read
            raise DataFileError(str(path), f"not a readable ONNX model ({exc})") from exc
        meta = self._session.get_modelmeta().custom_metadata_map
        try:
            info = json.loads(meta["hredm_yesno"])
            self.yes_threshold = float(info["yes_threshold"])
            self.no_threshold = float(info["no_threshold"])
        except (KeyError, ValueError, TypeError) as exc:
            raise DataFileError(str(path), "not an hredm yes/no model (no hredm_yesno metadata)") from exc
        self.info: dict[str, object] = info
        self._input = self._session.get_inputs()[0].name

    def scores(self, samples: np.ndarray) -> WordScores:
        """The four probabilities for one utterance (int16 samples at 16 kHz)."""
        x = features(samples)[None, None]
        logits = np.asarray(self._session.run(None, {self._input: x})[0], dtype=np.float64)[0]
        p = np.exp(logits - logits.max())
        p /= p.sum()
        return WordScores(*(float(v) for v in p))
