"""A keyword spotter trained on real human speech: the MLPerf Tiny DS-CNN, as ONNX, with hredm's own front end.

The voice channel's word network (:mod:`hredm.voice.word_net`) was trained on synthetic voices only. This one,
the MLPerf Tiny keyword-spotting reference model (mlcommons/tiny ``1afd2c98``, Apache-2.0; its notice and
licence are in ``voice/weights/``), was trained on Google Speech Commands: thousands of real speakers on their
own phones and laptops. It judges one second of audio as one of twelve classes (the model's ``classes``
metadata: ten words, among them "yes" and "no", then "silence" and "unknown"). Its input is computed by
:mod:`hredm.voice.mfcc` exactly as upstream computes it; ``tools/convert_kws.py`` rebuilt the network from the
published TFLite file.

:class:`KeywordNet` scores one-second clips (:meth:`~KeywordNet.probabilities`, :meth:`~KeywordNet.batch`),
gives the pooled features before the last layer (:meth:`~KeywordNet.embedding`, for per-user templates) and
scores an utterance of any length in one-second windows (:meth:`~KeywordNet.utterance`, :func:`windows`).

A clip without signal (:mod:`hredm.voice.mfcc`: its maximum below a floor, all negative, empty, not finite) is
never given to the network: its scores say silence with certainty and ``judged`` is False. Nothing here detects
clipping; the voice channel refuses clipped utterances before judging them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from hredm.errors import DataFileError
from hredm.onnx_session import open_session
from hredm.voice.mfcc import COEFFICIENTS, FRAMES, RATE, SAMPLES, mfcc_batch

WEIGHTS = Path(__file__).with_name("weights") / "kws_mlperf_ds_cnn.onnx"
REQUIRED = ("yes", "no", "silence", "unknown")
"""Classes a keyword model must have for hredm to use it."""
STEP_SECONDS = 0.1
"""How far apart the one-second windows of an utterance longer than a second start."""
Placement = Literal["centre", "start"]
PLACEMENTS: tuple[Placement, ...] = ("start", "centre")
"""Where an utterance shorter than a second goes in its window: at the start, zeros after it (upstream's padding,
what the network was trained on, and the default), or in the middle, zeros on both sides.
``benchmarks/kws_speech_dev.py`` compares them on speech_dev's 561 words cut to their speech (± 0.05 s and
± 0.3 s kept): at the start, 542 and 549 of them get their class and all 16 yeses are yes; centred, 538 and 545,
and 15 of the 16 (no significant difference: exact McNemar p = 0.39 and 0.13)."""


@dataclass(frozen=True)
class KeywordScores:
    """The model's probabilities for one one-second clip.

    Attributes:
        classes: The model's classes, in its output order (from its metadata).
        values: One probability per class.
        judged: False if the clip had no signal and the network never saw it: then ``values`` give silence 1.0
            and every other class 0.0.
    """

    classes: tuple[str, ...]
    values: tuple[float, ...]
    judged: bool = True

    def p(self, word: str) -> float:
        """The probability of ``word`` (one of :attr:`classes`).

        Raises:
            KeyError: If the model has no such class.
        """
        try:
            return self.values[self.classes.index(word)]
        except ValueError:
            raise KeyError(f"the model has no class {word!r}; it has {', '.join(self.classes)}") from None

    @property
    def yes(self) -> float:
        return self.p("yes")

    @property
    def no(self) -> float:
        return self.p("no")

    @property
    def silence(self) -> float:
        return self.p("silence")

    @property
    def unknown(self) -> float:
        return self.p("unknown")

    @property
    def label(self) -> str:
        """The most probable class (the first of equals)."""
        return self.classes[int(np.argmax(self.values))]

    def as_dict(self) -> dict[str, float]:
        """Every class with its probability."""
        return dict(zip(self.classes, self.values, strict=True))


@dataclass(frozen=True)
class UtteranceScores:
    """An utterance's scores, one per one-second window (:func:`windows` says where they lie).

    Attributes:
        windows: The scores of each window, in time order.
        starts: Where each window starts, in seconds from the start of the utterance (negative where a short
            utterance is centred: its window begins before it).
        seconds: The utterance's length.
    """

    windows: tuple[KeywordScores, ...]
    starts: tuple[float, ...]
    seconds: float

    def best(self, word: str) -> KeywordScores:
        """The window where ``word`` is most probable (the first of equals).

        Raises:
            KeyError: If the model has no such class.
        """
        return max(self.windows, key=lambda s: s.p(word))

    def labels(self) -> tuple[str, ...]:
        """Each window's most probable class."""
        return tuple(s.label for s in self.windows)


def windows(
    samples: np.ndarray, step: float = STEP_SECONDS, placement: Placement = "start"
) -> tuple[np.ndarray, tuple[float, ...]]:
    """One-second windows over an utterance of any length.

    Args:
        samples: The utterance, 16 kHz mono (int16, or floats with full scale 1.0).
        step: Seconds between the starts of windows, for an utterance longer than one second.
        placement: Where an utterance of one second or less goes in its one window (:data:`PLACEMENTS`).

    Returns:
        ``(clips, starts)``: clips of shape (n, 16000) in the dtype of ``samples``, zero-padded where the
        utterance does not fill them, and each window's start in seconds (relative to the utterance). One
        second or less: one window. Longer: a window every ``step`` seconds from the start, and one more ending
        at the utterance's end if the last did not reach it.

    Raises:
        ValueError: If ``step`` is not positive or ``placement`` is unknown.
    """
    x = np.asarray(samples).reshape(-1)
    if not step > 0:
        raise ValueError(f"step must be positive seconds, got {step}")
    if placement not in PLACEMENTS:
        raise ValueError(f"placement must be one of {', '.join(PLACEMENTS)}, got {placement!r}")
    n = len(x)
    if n <= SAMPLES:
        before = (SAMPLES - n) // 2 if placement == "centre" else 0
        clip = np.zeros((1, SAMPLES), x.dtype)
        clip[0, before : before + n] = x
        return clip, (-before / RATE,)
    hop = max(1, round(step * RATE))
    at = list(range(0, n - SAMPLES + 1, hop))
    if at[-1] != n - SAMPLES:
        at.append(n - SAMPLES)
    clips = np.lib.stride_tricks.sliding_window_view(x, SAMPLES)[at]
    return np.ascontiguousarray(clips), tuple(a / RATE for a in at)


class KeywordNet:
    """The shipped keyword model (``voice/weights/kws_mlperf_ds_cnn.onnx``) or another of the same form.

    Args:
        path: The ONNX model: input ``mfcc`` [N, 49, 10, 1], outputs ``probabilities`` [N, classes] and
            ``embedding`` [N, D], a JSON list of ``classes`` in its metadata holding :data:`REQUIRED`.
        threads: onnxruntime's intra-op threads (one: clips are small, and the session loop runs beside it).

    Attributes:
        classes: The model's classes, in output order, from its metadata.
        width: The length of an embedding.
        info: The model's metadata (source, licence, input description, ...).

    Raises:
        DataFileError: If the file is missing, not a readable ONNX model, or not a keyword model of this form.
    """

    def __init__(self, path: str | Path = WEIGHTS, threads: int = 1) -> None:
        path = Path(path)
        self._session = open_session(path, "the keyword model", threads=threads)
        self.info: dict[str, str] = dict(self._session.get_modelmeta().custom_metadata_map)
        try:
            classes = json.loads(self.info["classes"])
        except (KeyError, ValueError) as exc:
            raise DataFileError(path, "not a keyword model (no JSON 'classes' list in its metadata)") from exc
        if not isinstance(classes, list) or not all(isinstance(c, str) for c in classes):
            raise DataFileError(path, "its 'classes' metadata must be a list of names")
        if len(set(classes)) < len(classes):
            raise DataFileError(path, "its 'classes' metadata names a class twice")
        missing = [c for c in REQUIRED if c not in classes]
        if missing:
            raise DataFileError(path, f"its classes lack {', '.join(missing)}")
        self.classes: tuple[str, ...] = tuple(classes)
        inputs = {i.name: i.shape for i in self._session.get_inputs()}
        outputs = {o.name: o.shape for o in self._session.get_outputs()}
        shape = inputs.get("mfcc")
        if len(inputs) != 1 or shape is None or list(shape[1:]) != [FRAMES, COEFFICIENTS, 1]:
            raise DataFileError(path, f"takes {inputs}; a keyword model takes mfcc [N, {FRAMES}, {COEFFICIENTS}, 1]")
        probabilities, embedding = outputs.get("probabilities"), outputs.get("embedding")
        wanted = f"probabilities [N, {len(classes)}] and embedding [N, D]"
        if probabilities is None or embedding is None or probabilities[-1] != len(classes):
            raise DataFileError(path, f"gives {outputs}; a keyword model gives {wanted}")
        if not isinstance(embedding[-1], int):
            raise DataFileError(path, f"gives {outputs}; a keyword model gives {wanted}")
        self.width: int = embedding[-1]
        self.path = path

    def run(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The network on features of :func:`hredm.voice.mfcc.mfcc_batch` (shape (n, 49, 10) or (n, 49, 10, 1)).

        Returns:
            ``(probabilities, embeddings)``: float32, shapes (n, classes) and (n, D).
        """
        x = np.asarray(features, np.float32).reshape(-1, FRAMES, COEFFICIENTS, 1)
        probabilities, embeddings = self._session.run(["probabilities", "embedding"], {"mfcc": x})
        return np.asarray(probabilities), np.asarray(embeddings)

    def _judge(self, clips: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        features, judged = mfcc_batch(clips)
        n = len(features)
        probabilities = np.zeros((n, len(self.classes)), np.float32)
        probabilities[:, self.classes.index("silence")] = 1.0  # a clip without signal: silence, not the network's
        embeddings = np.zeros((n, self.width), np.float32)
        if judged.any():
            probabilities[judged], embeddings[judged] = self.run(features[judged])
        return probabilities, embeddings, judged

    def batch(self, clips: np.ndarray) -> list[KeywordScores]:
        """The scores of many one-second clips at once (one network run).

        Args:
            clips: Shape (n, samples), int16 or floats with full scale 1.0, each row cut or zero-padded at its end
                to one second (:func:`hredm.voice.mfcc.mfcc_batch`).

        Returns:
            One :class:`KeywordScores` per clip.
        """
        probabilities, _, judged = self._judge(np.asarray(clips))
        return [
            KeywordScores(self.classes, tuple(float(v) for v in row), bool(ok))
            for row, ok in zip(probabilities, judged, strict=True)
        ]

    def probabilities(self, samples: np.ndarray) -> KeywordScores:
        """The scores of one one-second clip (16 kHz mono; int16, or floats with full scale 1.0; a shorter clip
        is zero-padded at its end as upstream does, a longer one cut: use :meth:`utterance` for those)."""
        return self.batch(np.asarray(samples).reshape(1, -1))[0]

    def embeddings(self, clips: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pooled features before the last layer, for many one-second clips.

        Returns:
            ``(embeddings, judged)``: float32 (n, D), and False where a clip had no signal (its row is zeros).
        """
        _, embeddings, judged = self._judge(np.asarray(clips))
        return embeddings, judged

    def embedding(self, samples: np.ndarray) -> np.ndarray | None:
        """The pooled features of one one-second clip (shape (D,)), or None if it had no signal."""
        embeddings, judged = self.embeddings(np.asarray(samples).reshape(1, -1))
        return embeddings[0] if judged[0] else None

    def utterance(
        self, samples: np.ndarray, step: float = STEP_SECONDS, placement: Placement = "start"
    ) -> UtteranceScores:
        """An utterance of any length (a voice activity detector's 0.15 to 2 s), scored in one-second windows.

        Args:
            samples: The utterance, 16 kHz mono (int16, or floats with full scale 1.0).
            step: Seconds between windows of an utterance longer than one second.
            placement: Where an utterance of a second or less goes in its window (:data:`PLACEMENTS`).

        Returns:
            Every window's scores (:func:`windows` says where they lie), so that a judge sees, say, a yes in one
            window and a no in another. Each window is divided by its own maximum, as upstream does a clip.

        Raises:
            ValueError: If ``step`` is not positive or ``placement`` is unknown.
        """
        clips, starts = windows(samples, step, placement)
        return UtteranceScores(tuple(self.batch(clips)), starts, len(np.asarray(samples).reshape(-1)) / RATE)
