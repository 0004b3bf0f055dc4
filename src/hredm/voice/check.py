"""A caregiver's check of how hredm hears one user's voice: yes and no at least five times each, and other words.

Many of HREDM's users speak with an impairment no public corpus covers; the population's network may hear their
yes as another word. The check hears every take as a proposal's answer would be heard (``hear_samples``: the
voice activity detector, then the judges), and reports:

- yes takes heard as yes, no takes heard as no, and *false yeses*: a no or another word heard as yes;
- an **adaptation** where the population's setting misses some of the user's yeses: a per-user yes threshold, the
  lowest that hears their yeses while staying above every one of their own non-yes takes, and never under
  :data:`FLOOR` (on real non-yes speech of many people it accepts no more than the population's setting does:
  ``benchmarks/voice_floor.py``);
- **leave-one-out** at the adapted setting: each take judged by a threshold fitted without it, so the check does
  not grade the threshold on the takes it was fitted to;
- the verdict: voice can be this user's **only channel** when every yes and every no was heard as said and no
  false yes came, at the setting the user will have, leave-one-out included, from at least :data:`MIN_TAKES` yes
  and no takes each (each a recording of its own).

A check never answers a proposal. What is kept with the user is the verdict and the adaptation
(``users.voice_check``, since schema version 9); their recordings only if the caregiver asks.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hredm.errors import ConfigError, DataFileError

if TYPE_CHECKING:
    from hredm.voice.hearing import YesNoRecognizer

LABELS = ("yes", "no", "other")
"""The takes' labels: what the user was asked to say."""
MIN_TAKES = 5
"""The fewest yes takes, and no takes, a check needs."""
MAX_TAKES = 60
"""The most takes one check may hold (of all labels together)."""
MAX_TAKE_SECONDS = 4.0
"""The longest take (one word with the silence around it)."""
FLOOR = 0.5
"""The lowest per-user yes threshold: the lowest at which real non-yes speech of many speakers is accepted no more
often than at the population's setting (``benchmarks/voice_floor.py --data ../shared/data/speech_dev``, 2026-12-23:
every lower threshold accepted more, so it equals the keyword networks' own 0.5 and no threshold is lowered for
them; docs/consent.md)."""
MARGIN = 0.05
"""How far an adapted threshold stays above the surest of the user's own non-yes takes, and below their least
sure yes."""

Hear = Callable[[np.ndarray, float | None], tuple[str, float]]
"""Hears one take at a yes threshold (``None``: the population's): what it was heard as (yes, no, unclear or
ignored) and its highest p(yes)."""


@dataclass(frozen=True)
class VoiceCheck:
    """What one check heard (see the module docstring)."""

    takes: dict[str, int]
    """Takes per label."""
    heard: dict[str, dict[str, int]]
    """Per label, at the population's setting: how many takes were heard as yes, no, unclear and ignored."""
    yes_threshold: float | None
    """The adaptation: this user's yes threshold, or ``None`` (the population's setting hears them)."""
    adapted: dict[str, dict[str, int]] | None
    """Per label, leave-one-out at the adapted setting (``None`` without an adaptation)."""
    checked: str
    """When (ISO time)."""
    reasons: tuple[str, ...] = field(default=())
    """Why voice cannot be this user's only channel (empty: it can)."""
    kept_recordings: bool = False

    @property
    def only_channel(self) -> bool:
        return not self.reasons

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "reasons": list(self.reasons), "only_channel": self.only_channel}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_json(cls, text: str | None) -> VoiceCheck | None:
        """The stored check; ``None`` for a user who has had none."""
        if not text:
            return None
        data = json.loads(text)
        data.pop("only_channel", None)
        return cls(**{**data, "reasons": tuple(data.get("reasons", ()))})


def validate_takes(takes: Mapping[str, Sequence[np.ndarray]]) -> None:
    """Raises ConfigError unless ``takes`` holds only :data:`LABELS`, at least :data:`MIN_TAKES` yes and no takes,
    at most :data:`MAX_TAKES` in all, each one channel of int16 no longer than :data:`MAX_TAKE_SECONDS`."""
    from hredm.voice.hearing import RATE

    unknown = set(takes) - set(LABELS)
    if unknown:
        raise ConfigError(f"a voice check's takes are {', '.join(LABELS)}; got {', '.join(sorted(unknown))}")
    for label in ("yes", "no"):
        if len(takes.get(label, ())) < MIN_TAKES:
            raise ConfigError(
                f"a voice check needs at least {MIN_TAKES} {label} takes, got {len(takes.get(label, ()))}"
            )
    total = sum(len(v) for v in takes.values())
    if total > MAX_TAKES:
        raise ConfigError(f"a voice check holds at most {MAX_TAKES} takes, got {total}")
    seen: dict[bytes, str] = {}
    for label, clips in takes.items():
        for i, clip in enumerate(clips):
            if clip.dtype != np.int16 or clip.ndim != 1 or not len(clip):
                raise ConfigError(f"{label} take {i + 1} must be one channel of 16-bit samples")
            key = clip.tobytes()
            if key in seen:  # one recording given twice is one take, not two (the hostile review)
                raise ConfigError(f"{label} take {i + 1} is the same recording as {seen[key]}: record each take anew")
            seen[key] = f"{label} take {i + 1}"
            if len(clip) > MAX_TAKE_SECONDS * RATE:
                raise ConfigError(
                    f"{label} take {i + 1} is {len(clip) / RATE:.1f} s; a take is at most {MAX_TAKE_SECONDS:g} s"
                )


def fit_threshold(yes_scores: Sequence[float], other_scores: Sequence[float], population: float) -> float | None:
    """The per-user yes threshold for these takes' p(yes), or ``None`` where the population's hears every yes.

    The lowest threshold just under the least sure yes (by :data:`MARGIN`), yet above every non-yes take (by
    :data:`MARGIN`) and never under :data:`FLOOR` or over ``population``: where no threshold separates them,
    the non-yes takes win (a false yes is worse than asking again); ``None`` too where it would hear no more
    yeses than the population's."""
    if not yes_scores or min(yes_scores) >= population:
        return None
    wanted = min(yes_scores) - MARGIN
    above = max(other_scores, default=0.0) + MARGIN
    threshold = round(min(population, max(FLOOR, above, wanted)), 4)
    if not any(threshold <= p < population for p in yes_scores):
        return None  # it would hear no yes the population's misses: no reason to lower it
    return threshold


def check_voice(
    takes: Mapping[str, Sequence[np.ndarray]], hear: Hear, population: float, checked: str, keep: bool = False
) -> VoiceCheck:
    """Check how ``hear`` hears these takes (``{"yes": [...], "no": [...], "other": [...]}``, int16 at 16 kHz).

    Args:
        takes: The caregiver's recordings, by what the user was asked to say.
        hear: Hears one take at a yes threshold (:data:`Hear`).
        population: The population's yes threshold (what ``hear`` uses at ``None``).
        checked: When (ISO time).
        keep: The caregiver asked for the recordings to be kept (recorded in the result).

    Raises:
        ConfigError: If the takes are not a check's (:func:`validate_takes`).
    """
    validate_takes(takes)
    cache: dict[tuple[str, int, float | None], tuple[str, float]] = {}

    def heard(label: str, i: int, threshold: float | None) -> tuple[str, float]:
        key = (label, i, threshold)
        if key not in cache:
            cache[key] = hear(takes[label][i], threshold)
        return cache[key]

    population_heard = {
        label: _counts(heard(label, i, None)[0] for i in range(len(takes.get(label, ())))) for label in LABELS
    }
    scores = {label: [heard(label, i, None)[1] for i in range(len(takes.get(label, ())))] for label in LABELS}
    non_yes = scores["no"] + scores["other"]
    threshold = fit_threshold(scores["yes"], non_yes, population)
    adapted = None
    if threshold is not None:
        adapted = {label: _counts(_left_out(label, i, scores, population, heard) for i in range(len(scores[label])))
                   for label in LABELS}  # fmt: skip
    final = adapted or population_heard
    reasons = []
    missed = len(scores["yes"]) - final["yes"]["yes"]
    if missed:
        reasons.append(f"{missed} of {len(scores['yes'])} yes takes not heard as yes")
    false_yes = final["no"]["yes"] + final["other"]["yes"]
    if false_yes:
        reasons.append(f"{false_yes} no or other take(s) heard as yes (a yes nobody gave)")
    no_missed = len(scores["no"]) - final["no"]["no"]
    if no_missed:  # a check with noes nobody heard proves nothing about them (silence is never a false yes)
        reasons.append(f"{no_missed} of {len(scores['no'])} no takes not heard as no")
    return VoiceCheck(
        {label: len(scores[label]) for label in LABELS},
        population_heard,
        threshold,
        adapted,
        checked,
        reasons=tuple(reasons),
        kept_recordings=keep,
    )


def _left_out(label: str, i: int, scores: dict[str, list[float]], population: float, heard: Callable) -> str:
    """What take ``i`` of ``label`` is heard as at the threshold fitted without it."""
    rest = {k: [s for j, s in enumerate(v) if not (k == label and j == i)] for k, v in scores.items()}
    threshold = fit_threshold(rest["yes"], rest["no"] + rest["other"], population)
    return heard(label, i, threshold)[0]


def _counts(kinds: Any) -> dict[str, int]:
    counts = {"yes": 0, "no": 0, "unclear": 0, "ignored": 0}
    for kind in kinds:
        counts[kind] += 1
    return counts


def hearer(recognizer: YesNoRecognizer) -> Hear:
    """:data:`Hear` by ``recognizer``, as a proposal's answer is heard (every utterance of the take; a yes in any
    is a yes, else a no in any is a no)."""
    from hredm.voice.hearing import hear_samples, padded

    def hear(samples: np.ndarray, threshold: float | None) -> tuple[str, float]:
        heard = hear_samples(padded(samples), recognizer.at_threshold(threshold))
        p_yes = max((h.scores.yes for h in heard if h.scores is not None), default=0.0)
        answers = {h.answer for h in heard}
        if "yes" in answers:
            return "yes", p_yes
        if "no" in answers:
            return "no", p_yes
        return ("unclear" if any(h.kind == "unclear" for h in heard) else "ignored"), p_yes

    return hear


def read_takes(folder: str | Path) -> dict[str, list[tuple[Path, np.ndarray]]]:
    """A caregiver's recordings: ``folder/yes/``, ``folder/no/`` and (optional) ``folder/other/``, each of 16 kHz
    mono 16-bit WAV files; every file is read before anything is checked.

    Raises:
        DataFileError: If the folder, or its yes/ or no/ folder, is missing, or a file is not such a WAV file or
            longer than :data:`MAX_TAKE_SECONDS` (the message names it).
    """
    from hredm.voice.hearing import RATE, read_wav

    folder = Path(folder)
    if not folder.is_dir():
        raise DataFileError(str(folder), "no such folder (expected yes/, no/ and other/ folders of WAV files in it)")
    takes: dict[str, list[tuple[Path, np.ndarray]]] = {}
    for label in LABELS:
        sub = folder / label
        if not sub.is_dir():
            if label == "other":
                continue
            raise DataFileError(str(sub), f"missing: a voice check needs {MIN_TAKES} or more {label} takes in it")
        takes[label] = []
        for path in sorted(p for p in sub.iterdir() if p.suffix.lower() == ".wav"):
            samples = read_wav(path)
            if not len(samples) or len(samples) > MAX_TAKE_SECONDS * RATE:
                raise DataFileError(str(path), f"{len(samples) / RATE:.1f} s; a take is 0 to {MAX_TAKE_SECONDS:g} s")
            takes[label].append((path, samples))
    return takes
