"""The judge of real speech: two keyword networks trained on real voices, who must agree, window by window.

MLPerf Tiny's DS-CNN (:mod:`hredm.voice.kws`, Speech Commands v2) and ARM's DS-CNN L (:mod:`hredm.voice.arm_kws`,
Speech Commands v0.01) were trained by different people on different releases with different front ends, so
their mistakes differ: where one takes a "left" or a cat's miaow for yes, the other seldom does. An utterance is
scored in one-second windows (:func:`hredm.voice.kws.windows`: one for a second or less; every 0.1 s for longer),
each by both networks, and decided by :func:`decide`:

- **yes** where some window is yes for both: the networks' mean puts yes first, and each gives it at least the
  yes threshold (:data:`YES_THRESHOLD`, or a user's own from their voice check): the *agreement* ``min(p, p')``;
- **unclear** where the utterance also holds a no (:data:`NO_VETO`: "yes no" or "no yes" in one breath), or,
  over more than a second, another word beside the yes (a window whose mean puts another word or "unknown"
  first with at least :data:`WORD_VETO`: "not yes", "yes please");
- **no** where some window's mean puts no first with at least :data:`NO_THRESHOLD` and no window puts yes first;
- **ignored** where every window is silence; **unclear** otherwise.

The thresholds were chosen on real recordings (``../shared/data/speech_dev``, clean and with background noise at
20, 10 and 5 dB) and synthetic voices (``benchmarks/voice_consent.py``); docs/consent.md gives the numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hredm.voice.arm_kws import WEIGHTS as ARM_WEIGHTS
from hredm.voice.arm_kws import ArmKws
from hredm.voice.kws import WEIGHTS as MLPERF_WEIGHTS
from hredm.voice.kws import KeywordNet, windows
from hredm.voice.mfcc import RATE

YES_THRESHOLD = 0.5
"""The agreement (the lower of the two networks' p(yes)) a yes needs, for everyone."""
NO_THRESHOLD = 0.5
"""The networks' mean p(no) a no needs."""
NO_VETO = 0.5
"""A window whose mean puts no first this surely makes a yes in the same utterance unclear."""
WORD_VETO = 0.75
"""Over more than a second: a window whose mean puts another word (or "unknown") first this surely makes a yes
beside it unclear."""


@dataclass(frozen=True)
class Verdict:
    """What the networks make of one utterance.

    Attributes:
        answer: ``"yes"``, ``"no"`` or ``None``.
        kind: ``answer``, ``unclear`` or ``ignored``.
        reason: Why, in words.
        p_yes: The best window's agreement on yes (the lower of the two p(yes), where the mean puts yes above no).
        p_no: The best window's mean p(no).
        p_silence: The least silent window's mean p(silence).
    """

    answer: str | None
    kind: str
    reason: str
    p_yes: float
    p_no: float
    p_silence: float


@dataclass(frozen=True)
class Part:
    """How both networks hear one part of an utterance alone: the class their mean puts first and its mean
    probability, the mean p(no), and their agreement on yes (the lower p(yes))."""

    top: str
    p_top: float
    p_no: float
    p_yes: float


def decide(first: np.ndarray, second: np.ndarray, classes: tuple[str, ...], yes_threshold: float) -> Verdict:
    """The verdict on an utterance from both networks' window probabilities (``(windows, classes)`` each, in the
    order of ``classes``); see the module docstring."""
    yes, no, silence = (classes.index(c) for c in ("yes", "no", "silence"))
    mean = (first + second) / 2
    top = mean.argmax(axis=1)
    agreement = np.where(mean[:, yes] > mean[:, no], np.minimum(first[:, yes], second[:, yes]), 0.0)
    p_yes, p_no = float(agreement.max()), float(mean[:, no].max())
    p_silence = float(mean[:, silence].min())
    scores = {"p_yes": p_yes, "p_no": p_no, "p_silence": p_silence}
    yes_windows = (agreement >= yes_threshold) & (top == yes)
    no_windows = (top == no) & (mean[:, no] >= NO_VETO)
    others = (top != yes) & (top != silence) & (top != no) & (mean.max(axis=1) >= WORD_VETO)
    beside = classes[int(top[others][0])] if len(mean) > 1 and others.any() else ""
    if yes_windows.any():
        if no_windows.any():
            return Verdict(None, "unclear", f"yes-like ({p_yes:.2f}), but a no in it ({p_no:.2f})", **scores)
        if beside:
            return Verdict(None, "unclear", f"yes-like ({p_yes:.2f}), but another word beside it ({beside})", **scores)
        return Verdict("yes", "answer", f"yes ({p_yes:.2f})", **scores)
    if ((top == no) & (mean[:, no] >= NO_THRESHOLD)).any() and not (top == yes).any():
        if beside:
            return Verdict(None, "unclear", f"no-like ({p_no:.2f}), but another word beside it ({beside})", **scores)
        return Verdict("no", "answer", f"no ({p_no:.2f})", **scores)
    if (top == silence).all():
        return Verdict(None, "ignored", "no word, only noise", **scores)
    best = classes[int(top[mean.max(axis=1).argmax()])]
    return Verdict(None, "unclear", f"not a clear yes or no (most like {best!r})", **scores)


class KeywordJudge:
    """Both keyword networks, scoring utterances (int16 at 16 kHz) window by window (see the module docstring).

    Raises:
        DataFileError: If a model is missing or not the kind expected.
    """

    def __init__(self, mlperf: str | Path = MLPERF_WEIGHTS, arm: str | Path = ARM_WEIGHTS) -> None:
        self.mlperf, self.arm = KeywordNet(mlperf), ArmKws(arm)
        self.classes = self.mlperf.classes
        names = {"silence": "_silence_", "unknown": "_unknown_"}
        self._arm_order = [self.arm.classes.index(names.get(c, c)) for c in self.classes]

    def windows(self, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both networks' probabilities for each window of ``samples``: two ``(windows, classes)`` arrays in the
        order of :attr:`classes`. A window without signal is silence for both."""
        x = np.asarray(samples, np.float64)
        centred = np.clip(np.round(x - x.mean()), -32768, 32767).astype(np.int16) if len(x) else np.asarray(samples)
        return self._scores(windows(centred)[0])  # a DC offset is not speech (MLPerf divides by the signed maximum)

    def _scores(self, clips: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        first, _, judged = self.mlperf._judge(clips)
        second = first.copy()
        if judged.any():
            audio = clips[judged].astype(np.float32) / 32768
            features = np.stack([self.arm.features(clip) for clip in audio])
            second[judged] = self.arm.run(features)[0][:, self._arm_order]
        return first, second

    def part(self, samples: np.ndarray) -> Part:
        """How both networks hear a part of an utterance alone (at most a second: zero-padded after it)."""
        clip = np.zeros((1, RATE), np.int16)
        kept = np.asarray(samples)[:RATE]
        clip[0, : len(kept)] = kept
        first, second = self._scores(clip)
        mean = (first[0] + second[0]) / 2
        yes, no = self.classes.index("yes"), self.classes.index("no")
        return Part(self.classes[int(mean.argmax())], float(mean.max()), float(mean[no]),
                    float(min(first[0, yes], second[0, yes])))  # fmt: skip

    def judge(self, samples: np.ndarray, yes_threshold: float = YES_THRESHOLD) -> Verdict:
        """The verdict on one utterance."""
        first, second = self.windows(samples)
        return decide(first, second, self.classes, yes_threshold)
