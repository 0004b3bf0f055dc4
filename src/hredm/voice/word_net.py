"""A small word classifier for the voice channel: is this utterance "yes", "no", another word, or noise?

pocketsphinx's acoustic model (trained on read speech) separates "yes" from its sound-alikes poorly on the voices
we can measure here: it decodes a plain "yes" as "yeah" or "yet" for most of espeak-ng's voices, and "guess" or
"not yes" as "yes" for some. This network is the second judge, trained for exactly this one decision: four
classes over the log-mel spectrogram of one utterance. It was trained on synthetic speech only
(``hredm voice train``; ``voice/train.py`` says how), on the tuning half of espeak-ng's voices; its
numbers are measured on the other half and on other synthesisers' voices (``benchmarks/voice_consent.py``).

Inference needs numpy and onnxruntime only; the weights ship in ``voice/weights/yesno.onnx`` (under a
megabyte), with the yes threshold chosen on held-out tuning voices in the model's metadata.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from hredm.errors import DataFileError
from hredm.onnx_session import open_session

RATE = 16_000
CLASSES = ("yes", "no", "other", "noise")
"""The classifier's outputs, in order."""
N_MELS = 40
FRAMES = 160
"""1.6 s of 10 ms frames: utterances are centred in this window (longer ones are cut; the recogniser rejects
utterances over 1.6 s before they get here)."""
FLOOR_DB = 80.0
INPUTS = ("mel", "mel+floor")
"""What a model is given: the features alone (``mel``), or also each band's level above its own noise floor
(``mel+floor``: :func:`above_floor`, a second channel). The model's metadata says which."""
FLOOR_PERCENTILE = 15.0
"""A band's noise floor in an utterance: this percentile of its levels over the utterance's frames (the voice
detector keeps about a third of a second of what comes before and after the word)."""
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


def mel_power(samples: np.ndarray) -> np.ndarray:
    """The mel bands' power in each 10 ms frame of ``samples`` (int16 at 16 kHz, pre-emphasised): shape
    (frames, 40)."""
    x = np.asarray(samples, dtype=np.float64) / 32768.0
    x = np.append(x[:1], x[1:] - 0.97 * x[:-1])  # pre-emphasis
    win, hop = 400, 160
    if len(x) < win:
        x = np.pad(x, (0, win - len(x)))
    n = 1 + (len(x) - win) // hop
    frames = np.lib.stride_tricks.sliding_window_view(x, win)[::hop][:n] * np.hanning(win)
    power = np.abs(np.fft.rfft(frames, 512)) ** 2
    return power @ _mel_filters().T


def features(samples: np.ndarray) -> np.ndarray:
    """The network's input for one utterance (int16 at 16 kHz): log-mel energies in dB below the utterance's
    loudest, scaled to [-1, 0], centred in :data:`FRAMES` frames (silence, -1, around it). Shape (40, 160)."""
    db = 10 * np.log10(mel_power(samples) + 1e-10)
    n = len(db)
    db = np.clip(db - db.max(), -FLOOR_DB, 0.0) / FLOOR_DB
    out = np.full((FRAMES, N_MELS), -1.0)
    if n > FRAMES:
        start = (n - FRAMES) // 2
        db = db[start : start + FRAMES]
        n = FRAMES
    at = (FRAMES - n) // 2
    out[at : at + n] = db
    return out.T.astype(np.float32)


def above_floor(f: np.ndarray) -> np.ndarray:
    """Each band's level above its noise floor (:data:`FLOOR_PERCENTILE`) in features ``f`` of :func:`features`
    (one, shape (40, 160), or many, (n, 40, 160)), on the same scale: 80 dB is 1, at or below the floor is -1.

    Steady noise (a fan, a hiss, a hum) fills the bands it covers at every frame, so that the word stands out of it
    by less than in quiet; above its floor, the word's shape is the same at any noise level. Frames of the window
    that are only padding (every band at -1) stay -1, and do not count for the floor."""
    f = np.asarray(f, dtype=np.float32)
    if f.ndim == 2:
        return above_floor(f[None])[0]
    out = np.full_like(f, -1.0)
    for i, clip in enumerate(f):
        speech = ~(clip == -1.0).all(axis=0)
        if speech.any():
            levels = clip[:, speech]
            floor = np.percentile(levels, FLOOR_PERCENTILE, axis=1, keepdims=True)
            out[i][:, speech] = np.clip(levels - floor, 0.0, 1.0) - 1.0
    return out


def model_input(f: np.ndarray, inputs: str) -> np.ndarray:
    """The network's input for features ``f`` (n, 40, 160): (n, channels, 40, 160) as ``inputs`` (:data:`INPUTS`)
    says."""
    f = np.asarray(f, dtype=np.float32)
    if inputs == "mel":
        return f[:, None]
    return np.stack([f, above_floor(f)], axis=1)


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
        inputs: What the network is given (:data:`INPUTS`).

    Raises:
        DataFileError: If the model is missing or not one of ours.
    """

    def __init__(self, path: str | Path = WEIGHTS) -> None:
        path = Path(path)
        # one utterance at a time, beside the session loop: one thread
        self._session = open_session(path, "the voice channel's word model", threads=1)
        meta = self._session.get_modelmeta().custom_metadata_map
        try:
            info = json.loads(meta["hredm_yesno"])
            self.yes_threshold = float(info["yes_threshold"])
            self.no_threshold = float(info["no_threshold"])
            self.inputs = str(info.get("inputs", "mel"))  # models before 2026-12-19 say nothing: the features alone
        except (KeyError, ValueError, TypeError) as exc:
            raise DataFileError(str(path), "not an hredm yes/no model (no hredm_yesno metadata)") from exc
        if self.inputs not in INPUTS:
            raise DataFileError(str(path), f"takes {self.inputs!r} inputs; this hredm knows {', '.join(INPUTS)}")
        if not all(math.isfinite(t) and 0.0 <= t <= 1.0 for t in (self.yes_threshold, self.no_threshold)):
            raise DataFileError(str(path), "its thresholds must be probabilities (in [0, 1])")
        (given,), (out,) = self._session.get_inputs(), self._session.get_outputs()
        wanted = [1, INPUTS.index(self.inputs) + 1, N_MELS, FRAMES]
        fixed = [d if isinstance(d, int) else None for d in given.shape]  # a named dimension takes any size
        if len(fixed) != 4 or any(d not in (None, w) for d, w in zip(fixed, wanted, strict=True)):
            raise DataFileError(str(path), f"takes input of shape {given.shape}; a word model takes {wanted}")
        if len(out.shape) != 2 or (isinstance(out.shape[1], int) and out.shape[1] != len(CLASSES)):
            raise DataFileError(str(path), f"gives output of shape {out.shape}; a word model gives [1, {len(CLASSES)}]")
        self.info: dict[str, object] = info
        self._input = given.name

    def scores(self, samples: np.ndarray) -> WordScores:
        """The four probabilities for one utterance (int16 samples at 16 kHz)."""
        return WordScores(*(float(v) for v in self.probabilities(features(samples))))

    def probabilities(self, f: np.ndarray) -> np.ndarray:
        """The four probabilities (in the order of :data:`CLASSES`) for the features ``f`` of one utterance."""
        x = model_input(np.asarray(f)[None], self.inputs)
        logits = np.asarray(self._session.run(None, {self._input: x})[0], dtype=np.float64)[0]
        p = np.exp(logits - logits.max())
        return p / p.sum()
