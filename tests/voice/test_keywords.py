"""The judge of real speech (``voice/keywords.py``): both networks must agree on a yes; a no or another word in
the same utterance makes it unclear; real recordings are heard as their words; bad clips are never a yes."""

from pathlib import Path

import numpy as np
import pytest

from hredm.voice.hearing import RATE, YesNoRecognizer, hear_samples, padded, read_wav
from hredm.voice.keywords import YES_THRESHOLD, KeywordJudge, decide

SPEECH = Path(__file__).resolve().parents[3] / "shared" / "data" / "speech_dev"
CLASSES = ("down", "go", "left", "no", "off", "on", "right", "stop", "up", "yes", "silence", "unknown")


def windows(*rows):
    """Probabilities of windows from ``{class: p}`` rows (the rest spread over the other classes)."""
    out = np.zeros((len(rows), len(CLASSES)))
    for i, row in enumerate(rows):
        rest = (1 - sum(row.values())) / (len(CLASSES) - len(row))
        out[i] = [row.get(c, rest) for c in CLASSES]
    return out


def test_a_yes_needs_both_networks():
    sure = windows({"yes": 0.95})
    assert decide(sure, sure, CLASSES, YES_THRESHOLD).answer == "yes"
    one_only = decide(windows({"yes": 0.99}), windows({"yes": 0.3, "left": 0.6}), CLASSES, YES_THRESHOLD)
    assert one_only.answer is None and one_only.kind == "unclear" and one_only.p_yes == pytest.approx(0.3)


def test_a_no_or_another_word_in_the_same_breath_makes_a_yes_unclear():
    said = windows({"yes": 0.9}, {"yes": 0.6, "no": 0.3}, {"no": 0.8})
    verdict = decide(said, said, CLASSES, YES_THRESHOLD)
    assert verdict.answer is None and "a no in it" in verdict.reason
    said = windows({"unknown": 0.9}, {"yes": 0.9})  # "not yes", "please yes"
    verdict = decide(said, said, CLASSES, YES_THRESHOLD)
    assert verdict.answer is None and "another word beside it (unknown)" in verdict.reason
    said = windows({"no": 0.9}, {"unknown": 0.8})  # "no thanks" is asked again, never taken for yes
    assert decide(said, said, CLASSES, YES_THRESHOLD).answer is None


def test_no_silence_and_a_user_threshold():
    said = windows({"no": 0.9})
    assert decide(said, said, CLASSES, YES_THRESHOLD).answer == "no"
    quiet = windows({"silence": 0.99}, {"silence": 0.9})
    assert decide(quiet, quiet, CLASSES, YES_THRESHOLD).kind == "ignored"
    low = windows({"yes": 0.45, "unknown": 0.4})  # a user's own yes the population does not take
    assert decide(low, low, CLASSES, YES_THRESHOLD).answer is None
    assert decide(low, low, CLASSES, 0.4).answer == "yes"  # their threshold does: yes still first
    unknown = windows({"yes": 0.4, "unknown": 0.45})
    assert decide(unknown, unknown, CLASSES, 0.35).answer is None  # never where another class comes first


def test_clips_without_signal_or_badly_cut_are_never_a_yes():
    judge = KeywordJudge()
    rng = np.random.default_rng(0)
    clips = {
        "silence": np.zeros(RATE, np.int16),
        "all negative": -np.abs(rng.normal(0, 3000, RATE)).astype(np.int16) - 1,
        "one value": np.full(RATE, -7, np.int16),
        "short": rng.normal(0, 3000, RATE // 5).astype(np.int16),
        "long": rng.normal(0, 3000, 2 * RATE).astype(np.int16),
        "clipped": np.clip(rng.normal(0, 30000, RATE), -32768, 32767).astype(np.int16),
    }
    for name, clip in clips.items():
        verdict = judge.judge(clip)
        assert verdict.answer != "yes" and np.isfinite([verdict.p_yes, verdict.p_no, verdict.p_silence]).all(), name
    recognizer = YesNoRecognizer()
    for name, clip in clips.items():
        assert "yes" not in [h.answer for h in hear_samples(padded(clip), recognizer)], name


@pytest.mark.skipif(not SPEECH.is_dir(), reason="../shared/data/speech_dev is not here")
def test_real_yeses_and_noes_are_heard_and_other_words_are_not_a_yes():
    recognizer = YesNoRecognizer()
    heard = {}
    for label in ("yes", "no", "other"):
        files = sorted((SPEECH / label).glob("*.wav"))[:40]
        heard[label] = [{h.answer for h in hear_samples(padded(read_wav(f)), recognizer)} for f in files]
    assert sum("yes" in a for a in heard["yes"]) >= 14  # of 16 (measured: 15)
    assert sum(a == {"no"} for a in heard["no"]) >= 14  # of 15 (measured: 15)
    assert not any("yes" in a for a in heard["no"] + heard["other"])
