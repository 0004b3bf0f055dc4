"""Spoken yes and no, offline, that never says yes for the user.

A closed ``yes | no`` grammar forces every sound into one of its two words: the recogniser has nowhere else to put
a cough, a "guess" or a radio. Here "yes" and "no" compete, in one search, with what else a person may say or a
room may sound like:

- **words that sound like them** (:data:`SOUND_ALIKES`: "yet", "less", "guess", "know", "nose", …) and everyday
  words (:data:`OTHER_WORDS`), each a path of its own;
- **a phone loop**, any sequence of English phones: the filler that takes whatever no word matches better.

Only an utterance whose best path is the single word "yes" (or "no") is an answer; anything else is ``unclear``
(a word, several words) or ``noise`` (only filler). Before decoding, an utterance must sound like one short
answer: long enough (:attr:`VoiceSettings.min_seconds`), short enough (a sentence is not a yes), loud enough,
and not clipped (distorted audio is never trusted). The filler's weight and the paths' weights were tuned on
synthetic voices (espeak-ng, ``benchmarks/voice_consent.py``; docs/consent.md gives the numbers and their limits).

Audio is 16 kHz mono 16-bit PCM. :class:`VoiceListener` takes it in chunks (the console's microphone over the
session WebSocket, or a file), finds utterances with pocketsphinx's voice activity detector, and decodes them on
a thread of its own, so a session's loop never waits on the decoder.

Uses the pocketsphinx wheel's own US English acoustic model and dictionary: nothing is downloaded.
"""

from __future__ import annotations

import collections
import contextlib
import copy
import itertools
import logging
import math
import queue
import threading
import time
import wave
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hredm.errors import ConfigError, DataFileError, SourceError
from hredm.voice.keywords import YES_THRESHOLD, KeywordJudge
from hredm.voice.word_net import WEIGHTS, WordNet, WordScores

if TYPE_CHECKING:
    from pocketsphinx import Endpointer

log = logging.getLogger(__name__)

RATE = 16_000
"""Samples per second of all audio here."""
MAX_CHUNK_BYTES = 2 * RATE
"""The longest chunk one message may carry: one second."""
YES, NO = "yes", "no"
SOUND_ALIKES = (
    "yet", "yell", "yeah", "yep", "less", "mess", "guess", "chess", "dress", "press", "bless", "test", "rest",
    "best", "west", "yellow", "yesterday", "says", "said", "excess", "address", "success", "kiss", "this", "these",
    "us", "just", "ease", "yours", "years", "jazz", "ask", "go", "so", "oh", "nose", "note", "nope", "now",
    "knew", "new", "snow", "toe", "low", "own",
)  # fmt: skip
"""Words close to "yes" or "no" in sound: a yes must beat each of them."""
OTHER_WORDS = (
    "hello", "maybe", "stop", "okay", "please", "thank", "you", "what", "help", "water", "later", "wait", "sorry",
    "here", "there", "where", "why", "good", "bad", "fine", "right", "wrong", "up", "down", "one", "two", "three",
    "i", "me", "my", "the", "a", "and", "to", "it", "is", "not", "do", "don't", "want", "say", "or", "but", "never",
    "nah",
)  # fmt: skip
"""Everyday words, as their own paths: a sentence decodes as words, not as a yes."""
YES_LIKE = frozenset(("yes", "yet", "yell", "yeah", "yep", "yesterday", "years", "yours", "you", "us"))
"""What pocketsphinx may decode a "yes" as (it hears many voices' "yes" as one of these): beside the classifier's
yes, pocketsphinx must not have heard another word."""
NO_LIKE = frozenset(("no", "know", "nope", "now", "nose", "note", "knew", "new", "go", "so", "oh", "low", "own", "toe"))
RIVALS = frozenset((
    *NO_LIKE, "not", "never", "nah", "don_t", "stop", "wait", "less", "mess", "guess", "chess", "dress", "press",
    "bless", "test", "rest", "best", "west", "excess", "address", "success", "kiss", "jazz",
))  # fmt: skip
"""What no sureness of the classifier overrules when pocketsphinx decodes it (``don_t``: "don't" as a token): a no,
a negation, a word that rhymes
with yes (the third review: a sure classifier took "mess" decoded as *mess*, and "not [0.2 s] yes" decoded as
*not*, for yes). Function words (*the, a, is, this*) are what pocketsphinx hears many voices' yes as: those it
may overrule."""
JUDGES = ("kws", "net+sphinx", "net", "sphinx")
SURE_YES = 0.88
"""With the default judges, a yes this sure needs no word of pocketsphinx's. Chosen for the shipped weights on the
voices their thresholds were chosen on (``benchmarks/voice_consent.py --half held --save``, replayed under each
value): just above the surest of their false accepts that pocketsphinx rejected (0.9015 for the weights before
2026-12-18; 0.880 for those of 2026-12-18; 0.872 for the two averaged, shipped since 2026-12-21, for which it was
0.91 until 2026-12-22), so that on those voices it adds yeses and no false accept (docs/consent.md)."""
FILLERS = {"noise_": "+NSN+", "speech_": "+SPN+"}
"""The acoustic model's own noise and unintelligible-speech models, as words: what no word matches goes here."""


@dataclass(frozen=True)
class VoiceSettings:
    """Attributes:
    judges: Who decides: ``kws`` (the default: two keyword networks trained on real speech, who must agree,
        window by window: :mod:`hredm.voice.keywords`; pocketsphinx is not run), ``net+sphinx`` (the word
        classifier trained on synthetic voices says yes, and unless it is surer than
        :attr:`sure_yes`, pocketsphinx's best path is "yes" or a word like it, not another word), ``net`` (the
        classifier alone: more yeses, and more false ones on voices it never heard, docs/consent.md) or ``sphinx``
        (pocketsphinx's grammar alone: its best path is the lone word). With the last three, pocketsphinx decodes
        each utterance for the record. On real speech they hear a yes far less often than ``kws``
        (docs/consent.md): they stay for comparison, and for voices like those they were tuned on.
    sure_yes: With ``net+sphinx``, the classifier's probability of yes above which it decides alone (1: never).
    filler_weight: The noise models' weight against one answer word's (higher: more is rejected as noise).
    word_weight: The other words' weight against one answer word's.
    min_seconds: Shorter speech is ignored (a click, a breath).
    max_seconds: Longer speech is unclear (a sentence, not a one-word answer).
    min_dbfs: Quieter speech is ignored (RMS level in dB below full scale).
    max_clipped: Fraction of samples at full scale above which the audio is distorted: unclear.
    yes_threshold: This user's p(yes) threshold, from their voice check (``voice/check.py``); ``None``: the
        population's (the network's own).
    """

    judges: str = "kws"
    sure_yes: float = SURE_YES
    filler_weight: float = 1.0
    word_weight: float = 1.0
    min_seconds: float = 0.15
    max_seconds: float = 1.6
    min_dbfs: float = -50.0
    max_clipped: float = 0.005
    yes_threshold: float | None = None


@dataclass(frozen=True)
class Heard:
    """What one utterance was taken for.

    Attributes:
        answer: ``"yes"``, ``"no"``, or ``None`` (never a yes).
        kind: ``answer``, ``unclear`` (speech that is not one clear yes or no: ask again), or ``ignored`` (too
            short, too quiet, or only noise: nothing was said to the robot).
        reason: Why, in words.
        words: The decoder's best path (the sound-alike or filler that won, for the record).
        seconds: The utterance's length.
        quiet: Ignored as too quiet to be speech (everything else, noise and clicks included, may have been a
            word: :class:`RunOn` counts it).
        started_at: When it began, at the latest (``time.monotonic``, :meth:`Utterances.date`; 0 when decided
            from a file): what was begun before a proposal was shown never answers it.
        ended_at: When the audio that ended it arrived.
    """

    answer: str | None
    kind: str
    reason: str
    words: str = ""
    seconds: float = 0.0
    quiet: bool = False
    started_at: float = 0.0
    ended_at: float = 0.0
    scores: WordScores | None = None

    def to_dict(self) -> dict[str, object]:
        return {
            "answer": self.answer,
            "kind": self.kind,
            "reason": self.reason,
            "words": self.words,
            "seconds": round(self.seconds, 2),
            "scores": None if self.scores is None else {k: round(v, 3) for k, v in asdict(self.scores).items()},
        }


def _model_dir() -> Path:
    from pocketsphinx import get_model_path

    return Path(get_model_path()) / "en-us"


def grammar(settings: VoiceSettings) -> str:
    """The JSGF grammar: one answer word, or one other word, or noise, with noise allowed around each. (A loop of
    words, to catch "not yes" as two words, split a plain "yes" into "yeah us": not used.)"""
    words = [w for w in dict.fromkeys((*SOUND_ALIKES, *OTHER_WORDS)) if w not in (YES, NO)]
    alternatives = " | ".join(_token(w) for w in words)
    return (
        "#JSGF V1.0; grammar answer; "
        f"public <utterance> = [<noise>] (/1/ {YES} | /1/ {NO} | /{settings.word_weight:g}/ <other> | "
        f"/{settings.filler_weight:g}/ <noise>) [<noise>]; "
        f"<other> = {alternatives}; <noise> = {' | '.join(FILLERS)};"
    )


def sphinx_allows_yes(words: str, p_yes: float, sure_yes: float = SURE_YES) -> bool:
    """pocketsphinx's best path ``words`` lets the classifier's yes (``p_yes``) stand: it heard nothing but noise,
    "yes" or one word it often hears a yes as (:data:`YES_LIKE`), or the classifier is surer than ``sure_yes`` and
    it heard no rival (:data:`RIVALS`)."""
    spoken = [w for w in words.split() if w not in FILLERS]
    if not spoken or spoken == [YES] or (len(spoken) == 1 and spoken[0] in YES_LIKE):
        return True
    return p_yes >= sure_yes and RIVALS.isdisjoint(spoken)


def _token(word: str) -> str:
    return word.replace("'", "_")


class YesNoRecognizer:
    """Decides what one utterance (int16 samples at 16 kHz) says: yes, no, unclear, or nothing.

    Not thread-safe (one pocketsphinx decoder): :class:`VoiceListener` gives each its own thread.

    Raises:
        DataFileError: If pocketsphinx or its model is missing.
    """

    def __init__(self, settings: VoiceSettings | None = None, net_path: str | Path | None = None) -> None:
        self.settings = settings or VoiceSettings()
        if self.settings.judges not in JUDGES:
            raise ConfigError(f"judges must be one of {', '.join(JUDGES)}, got {self.settings.judges!r}")
        if not 0 < self.settings.sure_yes <= 1:
            raise ConfigError(
                f"sure_yes must be in (0, 1] (1: pocketsphinx must always agree), got {self.settings.sure_yes}"
            )
        if self.settings.yes_threshold is not None and not 0 < self.settings.yes_threshold <= 1:
            raise ConfigError(f"yes_threshold must be in (0, 1], got {self.settings.yes_threshold}")
        self._net: WordNet | None = None
        self._keywords: KeywordJudge | None = None
        if self.settings.judges == "kws":
            self._keywords = KeywordJudge()
            self._net = WordNet(net_path or WEIGHTS)  # its parts check vetoes (docs/consent.md: what stayed)
            return
        try:
            from pocketsphinx import Decoder
        except ImportError as exc:  # pragma: no cover - a dependency of the package
            raise DataFileError("pocketsphinx", "not installed: pip install pocketsphinx") from exc
        model = _model_dir()
        if not (model / "en-us" / "mdef").exists():
            raise DataFileError(str(model), "pocketsphinx's US English model is missing")
        self._decoder = Decoder(
            hmm=str(model / "en-us"), dict=str(model / "cmudict-en-us.dict"), lm=None, loglevel="FATAL"
        )
        added = list(FILLERS.items())
        added += [(_token(w), self._decoder.lookup_word(w) or "") for w in (*SOUND_ALIKES, *OTHER_WORDS) if "'" in w]
        for i, (word, pronunciation) in enumerate(added):
            self._decoder.add_word(word, pronunciation, i == len(added) - 1)  # the last one commits them all
        self._decoder.add_jsgf_string("answer", grammar(self.settings).encode())
        self._decoder.activate_search("answer")
        self._net = None if self.settings.judges == "sphinx" else WordNet(net_path or WEIGHTS)

    @property
    def population_yes_threshold(self) -> float:
        """The p(yes) a yes needs for everyone (the keyword networks' agreement; the synthetic classifier's; 1
        with pocketsphinx alone: no p(yes) decides)."""
        if self._keywords is not None:
            return YES_THRESHOLD
        return 1.0 if self._net is None else self._net.yes_threshold

    def at_threshold(self, yes_threshold: float | None) -> YesNoRecognizer:
        """This recogniser (its decoder and networks shared: use one at a time) with a user's yes threshold."""
        other = copy.copy(self)
        other.settings = replace(self.settings, yes_threshold=yes_threshold)
        return other

    def hear(self, samples: np.ndarray) -> Heard:
        """What ``samples`` (one utterance, int16) say."""
        settings = self.settings
        x = np.asarray(samples)
        if x.dtype != np.int16 or x.ndim != 1:
            raise SourceError("audio must be one channel of 16-bit samples")
        seconds = len(x) / RATE
        level = _dbfs(x - np.mean(x, dtype=np.float64)) if len(x) else -np.inf  # a DC offset is not loudness
        if level < settings.min_dbfs:
            return Heard(None, "ignored", f"too quiet ({level:.0f} dBFS)", seconds=seconds, quiet=True)
        if seconds < settings.min_seconds:
            return Heard(None, "ignored", f"too short ({seconds:.2f} s)", seconds=seconds)
        # Clipped at any level, not only at full scale (found by the hostile review): a flat top, many samples at
        # the peak, where clean speech has a handful.
        magnitude = np.abs(x.astype(np.int32))
        peak = int(magnitude.max())
        clipped = float(np.mean(magnitude >= peak - max(peak // 500, 1)))
        if clipped > settings.max_clipped:
            return Heard(None, "unclear", f"distorted ({clipped:.1%} of samples clipped)", seconds=seconds)
        if seconds > settings.max_seconds:
            return Heard(None, "unclear", f"too long for one word ({seconds:.1f} s)", seconds=seconds)
        if self._keywords is not None:
            return self._hear_keywords(x, seconds)
        words = self._decode(x)
        said = " ".join("…" if w in FILLERS else w for w in words.split())
        if settings.judges == "sphinx":
            # Only the word alone: noise or unintelligible speech beside it ("not yes", "yes or no", "say yes") is
            # not a clear answer, however the decoder labels the rest.
            if words == YES and (parts := spoken_parts(x)) > 1:
                return Heard(None, "unclear", f"yes, but {parts} words with pauses between them", words, seconds)
            if words in (YES, NO):
                return Heard(words, "answer", words, words, seconds)
            if not words or all(w == "noise_" for w in words.split()):
                return Heard(None, "ignored", "no word, only noise", words[:60], seconds)
            return Heard(None, "unclear", f"heard {said[:40]!r}, not yes or no", words[:60], seconds)
        assert self._net is not None
        scores = self._net.scores(x)
        spoken = [w for w in words.split() if w not in FILLERS]
        agrees_no = not spoken or spoken == [NO] or (len(spoken) == 1 and spoken[0] in NO_LIKE)
        both = settings.judges == "net+sphinx"
        yes_threshold = self._net.yes_threshold if settings.yes_threshold is None else settings.yes_threshold
        if scores.yes >= yes_threshold:
            if (parts := spoken_parts(x)) > 1:
                return Heard(None, "unclear", f"yes-like, but {parts} words with pauses between them", words[:60],
                             seconds, scores=scores)  # fmt: skip
            if why := self._another_word(x):
                return Heard(None, "unclear", f"yes-like, but {why}", words[:60], seconds, scores=scores)
            if not both or sphinx_allows_yes(words, scores.yes, settings.sure_yes):
                return Heard(YES, "answer", f"yes ({scores.yes:.2f})", words[:60], seconds, scores=scores)
            return Heard(None, "unclear", f"yes-like, but decoded {said[:40]!r}", words[:60], seconds, scores=scores)
        if scores.no >= self._net.no_threshold and (agrees_no or not both):
            return Heard(NO, "answer", f"no ({scores.no:.2f})", words[:60], seconds, scores=scores)
        if scores.best() == "noise":
            return Heard(None, "ignored", "no word, only noise", words[:60], seconds, scores=scores)
        return Heard(None, "unclear", f"not a clear yes or no (decoded {said[:40]!r})", words[:60], seconds,
                     scores=scores)  # fmt: skip

    def _hear_keywords(self, x: np.ndarray, seconds: float) -> Heard:
        assert self._keywords is not None
        threshold = YES_THRESHOLD if self.settings.yes_threshold is None else self.settings.yes_threshold
        verdict = self._keywords.judge(x, threshold)
        other = max(0.0, 1.0 - verdict.p_yes - verdict.p_no - verdict.p_silence)
        scores = WordScores(verdict.p_yes, verdict.p_no, other, verdict.p_silence)
        said = word_seconds(x)
        if verdict.answer == YES and said > YES_SPEECH_SECONDS:
            return Heard(None, "unclear", f"yes-like ({verdict.p_yes:.2f}), but {said:.2f} s of speech: more than one "
                         "word", seconds=seconds, scores=scores)  # fmt: skip
        if verdict.answer == YES and (why := self._another_keyword(x) or self._another_word(x)):
            return Heard(None, "unclear", f"yes-like ({verdict.p_yes:.2f}), but {why}", seconds=seconds, scores=scores)
        return Heard(verdict.answer, verdict.kind, verdict.reason, seconds=seconds, scores=scores)

    def _another_keyword(self, x: np.ndarray) -> str:
        """Why the keyword networks' yes for ``x`` holds another word said in the same breath, if it does: its parts
        (:func:`split`, at each of :data:`CUTS`) heard alone. A part that is a no ("no yes", "yes no"); or, cut at
        :data:`LEAD`, an end that is a yes alone after a beginning that is a word ("not yes", "nah yes"). On real
        yeses the first never fired, the second did for 3 of 39 said in background noise at 20 and 10 dB
        (docs/consent.md)."""
        assert self._keywords is not None
        span = speech_span(x)
        for at in sorted({*CUTS, *END_CUTS, *START_CUTS}):
            parts = _cut(x, span, at)
            head, tail = (self._keywords.part(part) for part in parts)
            loud = len(parts[0]) > 0 and _dbfs(parts[0]) >= _dbfs(parts[1]) - HEAD_DB
            # quieter than the yes, only a word the networks name counts ("stop yes"): a slow yes's own beginning
            # alone is "unknown" to them, surely
            named = head.top != "unknown" and head.p_top >= WORD_AFTER
            word_before = head.top not in ("silence", YES) and (loud or named)
            if at in END_CUTS and tail.p_yes >= END_SURE_YES and word_before:
                return f"its end alone is a yes ({tail.p_yes:.2f}) after another word ({head.top})"
            after = len(parts[1]) > 0 and _dbfs(parts[1]) >= _dbfs(parts[0]) - HEAD_DB
            word_after = tail.top not in ("silence", YES) and tail.p_top >= WORD_AFTER
            if at in START_CUTS and head.p_yes >= END_SURE_YES and after and word_after:
                return f"its beginning alone is a yes ({head.p_yes:.2f}) before another word ({tail.top})"
            if at in CUTS and any(part.top == NO and part.p_no >= PART_NO for part in (head, tail)):
                return f"a no in it ({max(head.p_no, tail.p_no):.2f})"
        return ""

    def _another_word(self, x: np.ndarray) -> str:
        """Why the classifier's yes for ``x`` holds another word said in the same breath, if it does: judged on
        its parts (:func:`split`, at each of :data:`CUTS`)."""
        assert self._net is not None
        span = speech_span(x)
        for at in CUTS:
            head, tail = (self._net.scores(part) for part in _cut(x, span, at))
            if at == LEAD and tail.yes >= END_SURE_YES:
                return f"its end alone is a yes ({tail.yes:.2f}): a word before it"
            if head.no >= PART_NO or tail.no >= PART_NO:
                return f"a no in it ({max(head.no, tail.no):.2f})"
        return ""

    def _decode(self, x: np.ndarray) -> str:
        pad = np.zeros(RATE // 10, np.int16)  # the model expects silence around a word
        self._decoder.start_utt()
        self._decoder.process_raw(np.concatenate([pad, x, pad]).tobytes(), full_utt=True)
        self._decoder.end_utt()
        hypothesis = self._decoder.hyp()
        return hypothesis.hypstr.strip() if hypothesis is not None else ""


PAUSE_SECONDS = 0.12
"""A quieter stretch this long inside an utterance, with speech on both sides, parts two words (the voice detector
only splits at about a third of a second: "not [0.2 s] yes" came to it as one utterance, and the classifier took
it for a yes; found by a hostile review)."""
PAUSE_DB = 18.0
"""How far below the utterance's loud frames a pause is (speech under heavy noise has no such pause: there this
check finds nothing, and the classifier's other class must)."""


def spoken_parts(x: np.ndarray) -> int:
    """How many stretches of speech ``x`` holds, parted by pauses of :data:`PAUSE_SECONDS` (10 ms frames, their
    energy smoothed over 50 ms; a stretch at least 60 ms long)."""
    energy = _frame_energy(x)
    if len(energy) == 0:
        return 0
    loud = energy > np.percentile(energy, 95) - PAUSE_DB
    parts, run, gap = 0, 0, PAUSE_SECONDS * 100  # frames of the stretch under way, and since the last loud frame
    for frame_loud in loud:
        if frame_loud:
            if gap >= PAUSE_SECONDS * 100:
                run = 0  # a new stretch begins
            run += 1
            gap = 0
            if run == 6:
                parts += 1
        else:
            gap += 1
    return parts


def word_seconds(x: np.ndarray, db: float | None = None) -> float:
    """How long the loud part of ``x`` lasts: from its first to its last 10 ms frame within ``db`` of its loudest
    (as :func:`speech_span` does with 30 dB; closer, so that steady background noise under a word is not counted)."""
    energy = _frame_energy(x)
    if not len(energy):
        return 0.0
    loud = np.flatnonzero(energy > np.percentile(energy, 95) - (WORD_DB if db is None else db))
    return float(loud[-1] - loud[0] + 1) / 100 if len(loud) else 0.0


def _frame_energy(x: np.ndarray) -> np.ndarray:
    """The energy of each 10 ms frame of ``x`` in dB, the median of five frames: a click or a lip smack in a pause
    does not end it (the third review)."""
    hop = RATE // 100
    n = len(x) // hop
    if n == 0:
        return np.zeros(0)
    frames = x[: n * hop].astype(np.float64).reshape(n, hop)
    energy = 10 * np.log10(np.mean((frames - frames.mean(axis=1, keepdims=True)) ** 2, axis=1) + 1.0)
    return np.median(np.lib.stride_tricks.sliding_window_view(np.pad(energy, 2, mode="edge"), 5), axis=1)


LEAD = 0.35
"""Where an utterance is cut to judge its end alone (:func:`split`): this share of the way through its speech."""
CUTS = (LEAD, 0.5, 0.65)
"""Where it is cut to judge each part for a no: a no after a yes ("yes no" in one breath) lies in the last half or
third of the speech, and a no before it in the first (the hostile review of 2026-12-22: a cut at 35 % alone
falls inside the yes of "yes no")."""
SPEECH_DB = 30.0
"""Frames this far below the utterance's loudest are not speech (:func:`split`)."""
SPEECH_FRAMES = 6
"""And a stretch of louder frames shorter than this (10 ms frames) is a click, not speech: it does not move the
cuts (the same review: a 30 ms burst after a "no yes" moved the cut into the yes)."""
END_SURE_YES = 0.87
"""A yes whose end alone (after :data:`LEAD`) the classifier takes for a yes this surely had a word before it. The
end of a yes alone is its "es": just above the surest of 716 lone yeses of the tuning and held voices, clean and in
noise (0.857, in clicks at 5 dB; the next 0.83); the end of a "no yes" said in one breath is the whole "yes"
(0.94–0.99 on those voices)."""
PART_NO = 0.5
START_CUTS = (0.4, 0.5, 0.65, 0.8)
"""Where the keyword networks' beginning-alone check cuts: a yes, then a word about as loud ("yes left")."""
WORD_DB = 15.0
"""How close to its loudest a frame of a yes must be to count in its length (:func:`word_seconds`)."""
YES_SPEECH_SECONDS = 0.85
"""The longest a yes may last with the keyword networks (:func:`word_seconds`): speech_dev's 16 real yeses last
0.15–0.72 s; a phrase with a yes in it ("you said yes, not me") lasts longer (the hostile review: 53 of 528
synthetic phrases were a yes without this rule, 15 with it). A user who says yes more slowly is found by their
voice check."""
WORD_AFTER = 0.5
"""How surely the end after a yes must be a word for the beginning-alone check: a lone real yes's end (its "s", a
breath) is "unknown" at 0.29–0.49 (speech_dev's 16 yeses), a word said after it more."""
END_CUTS = (0.2, 0.3, LEAD, 0.5)
"""Where the keyword networks' end-alone check cuts (shares of the speech)."""
HEAD_DB = 3.0
"""With the keyword networks, a beginning counts as a word said before a yes only if it is about as loud as the
end (at most this many dB quieter): in background noise a yes's own beginning is mostly noise, which the
networks may call a word (measured on speech_dev's yeses and noes, clean and at 20 and 10 dB: without it, 3 of
39 real yeses were unclear; with it, none; 96 of 99 synthetic "no yes", "nah yes", "yes no", "not yes", "nope
yes" the networks took for yes are still caught, at both cuts of :data:`END_CUTS`)."""
"""A yes whose beginning or end alone, at any of :data:`CUTS`, the classifier takes for a no this surely holds a
no ("no yes", "yes no" in one breath; a lone yes's parts on those voices: at most 0.41)."""


def split(x: np.ndarray, at: float = LEAD) -> tuple[np.ndarray, np.ndarray]:
    """``x`` cut ``at`` (a share) of the way through its speech (:func:`speech_span`): its beginning and its end.
    A pause check (:func:`spoken_parts`) cannot part words said in one breath; the classifier can judge each part
    alone (found by the hostile review of 2026-12-21: it took a fast "no yes", one utterance, for a yes)."""
    return _cut(x, speech_span(x), at)


def speech_span(x: np.ndarray) -> tuple[int, int] | None:
    """Where the speech of ``x`` lies, in 10 ms frames: from its first stretch of at least :data:`SPEECH_FRAMES`
    loud frames to the end of its last (any loud frames where no stretch is that long; None for no frames)."""
    energy = _frame_energy(x)
    loud = energy > np.percentile(energy, 95) - SPEECH_DB if len(energy) else np.zeros(0, bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], loud.astype(np.int8), [0]])))
    stretches = [(int(i), int(j)) for i, j in zip(edges[::2], edges[1::2], strict=True)]
    long = [(i, j) for i, j in stretches if j - i >= SPEECH_FRAMES] or stretches
    return (long[0][0], long[-1][1]) if long else None


def _cut(x: np.ndarray, span: tuple[int, int] | None, at: float) -> tuple[np.ndarray, np.ndarray]:
    if span is None:
        return x[:0], x
    first, last = span
    cut = int(first + at * (last - first)) * (RATE // 100)
    return x[:cut], x[cut:]


def _dbfs(x: np.ndarray) -> float:
    rms = float(np.sqrt(np.mean(x.astype(np.float64) ** 2)))
    return 20 * np.log10(max(rms, 1e-9) / 32768)


def pcm_samples(chunk: bytes) -> np.ndarray:
    """The samples of one chunk of 16-bit little-endian PCM.

    Raises:
        SourceError: For an empty chunk, an odd number of bytes, or one over a second long.
    """
    if not isinstance(chunk, bytes | bytearray | memoryview):
        raise SourceError(f"an audio chunk must be bytes of 16-bit PCM, got {type(chunk).__name__}")
    if not len(chunk):
        raise SourceError("an audio chunk is empty")
    if len(chunk) % 2:
        raise SourceError(f"an audio chunk must be whole 16-bit samples, got {len(chunk)} bytes")
    if len(chunk) > MAX_CHUNK_BYTES:
        raise SourceError(f"an audio chunk may hold at most one second ({MAX_CHUNK_BYTES} bytes), got {len(chunk)}")
    return np.frombuffer(chunk, dtype="<i2").astype(np.int16)


def read_wav(path: str | Path) -> np.ndarray:
    """A WAV file's samples: 16 kHz, mono, 16-bit.

    Raises:
        DataFileError: If it is missing, not a WAV file, another format, or cut short (its header promises more
            samples than it holds: a recording that was never finished).
    """
    path = Path(path)
    try:
        with wave.open(str(path), "rb") as w:
            rate, channels, width, n = w.getframerate(), w.getnchannels(), w.getsampwidth(), w.getnframes()
            data = w.readframes(n)
    except FileNotFoundError as exc:
        raise DataFileError(str(path), "no such file") from exc
    except (wave.Error, EOFError, OSError) as exc:
        raise DataFileError(str(path), f"not a readable WAV file ({exc})") from exc
    if (rate, channels, width) != (RATE, 1, 2):
        raise DataFileError(
            str(path), f"expected 16 kHz mono 16-bit audio, got {rate} Hz, {channels} channel(s), {8 * width}-bit"
        )
    if len(data) < n * width * channels:
        held = len(data) // 2
        raise DataFileError(str(path), f"cut short: its header says {n} samples, it holds {held} (never finished?)")
    return np.frombuffer(data, dtype="<i2").astype(np.int16)


def wav_files(path: str | Path) -> list[Path]:
    """One WAV file, or the WAV files of a folder (sorted).

    Raises:
        DataFileError: If the path is missing or a folder has none.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() == ".wav")
        if not files:
            raise DataFileError(str(path), "no .wav files in this folder")
        return files
    if not path.exists():
        raise DataFileError(str(path), "no such file or folder")
    return [path]


class Utterances:
    """Finds utterances in a stream of samples: pocketsphinx's voice activity detector, a little audio kept from
    before speech starts, and a cut at :data:`MAX_UTTERANCE` seconds (speech that long is no one-word answer)."""

    MAX_UTTERANCE = 3.0
    ORIGIN_WINDOW = 30.0
    """Seconds of the stream's audio (not of arrival: a stall of any length keeps the bounds from before it) whose
    feeds' earliest bound dates the stream (:meth:`date`); after a gap in the audio, utterances are dated too early
    for this long."""

    def __init__(self) -> None:
        self._endpointer = self._detector()
        self._frame = self._endpointer.frame_bytes
        self._pending = b""
        self._speech: list[bytes] = []
        self.start = 0.0
        """Where the last utterance began, in seconds of the stream (of all samples fed)."""
        self.stop = 0.0
        """Where it ended: its start plus its length."""
        self.started_at = 0.0
        """When the last utterance began, by the clock of :meth:`feed`'s ``at`` (see :meth:`date`)."""
        self.ended_at = 0.0
        """When it ended, by the same clock: its start plus its length."""
        self._fed = 0  # samples fed so far
        self._origin = 0  # samples fed before the voice detector under way began
        self._next = 0  # where the next sample the detector gives back lies in the stream
        self._utterance_at = (0, 0.0)  # the utterance under way: its first sample, and when it was fed
        self._at = 0.0  # when the last samples were fed
        # (samples fed by then, the latest the stream can have begun by that feed) over the stream's last
        # ORIGIN_WINDOW seconds, the bounds rising from the first: the first is the window's least (a sliding minimum)
        self._bounds: collections.deque[tuple[int, float]] = collections.deque()
        self._bound = 0.0  # the last feed's bound
        self._dither = np.random.default_rng(0)

    @staticmethod
    def _detector() -> Endpointer:
        from pocketsphinx import Endpointer

        return Endpointer(window=0.3, ratio=0.9, sample_rate=RATE)

    def feed(self, samples: np.ndarray, at: float = 0.0) -> Iterator[np.ndarray]:
        """Add samples (one channel of int16, fed at time ``at``); yields each utterance that ended.

        Raises:
            SourceError: For anything but a one-dimensional int16 array (found by a hostile review: a column
                ``(n, 1)`` was broadcast against the dither into n × n samples, and floats were truncated to
                silence).
        """
        if not isinstance(samples, np.ndarray) or samples.ndim != 1 or samples.dtype != np.int16:
            shape = f"{samples.dtype} {samples.shape}" if isinstance(samples, np.ndarray) else type(samples).__name__
            raise SourceError(f"audio must be one channel of 16-bit samples (a 1-D int16 array), got {shape}")
        # A dither of one step: the detector misses a short word between stretches of digital silence (zeros, as
        # a browser's noise suppression gives and as synthetic speech has), and never does with a microphone's
        # hiss, however faint.
        dithered = samples.astype(np.int32) + self._dither.integers(-1, 2, len(samples))
        self._pending += np.clip(dithered, -32768, 32767).astype("<i2").tobytes()
        self._fed += len(samples)
        self._at = at
        bound = at - self._fed / RATE  # audio never arrives before it was said: the stream began by then
        while self._bounds and self._bounds[-1][1] >= bound:
            self._bounds.pop()
        self._bounds.append((self._fed, bound))
        while self._bounds[0][0] < self._fed - self.ORIGIN_WINDOW * RATE:
            self._bounds.popleft()
        self._bound = bound
        used = 0  # bytes of _pending given to the detector (cut once per call or utterance: a long chunk in one
        # piece was copied per frame, quadratic in its length)
        while len(self._pending) - used >= self._frame:
            frame = self._pending[used : used + self._frame]
            used += self._frame
            was = self._endpointer.in_speech
            speech = self._endpointer.process(frame)
            if speech is not None:
                if not was:  # the detector gives speech back a window late, from where it began
                    self._next = self._origin + round(self._endpointer.speech_start * RATE)
                if not self._speech:
                    self._utterance_at = (self._next, self.date(self._next))
                self._speech.append(speech)
                self._next += len(speech) // 2
            too_long = sum(map(len, self._speech)) >= 2 * RATE * self.MAX_UTTERANCE
            if (was and not self._endpointer.in_speech) or too_long:
                self._pending, used = self._pending[used:], 0  # as it stands here, should the caller stop reading
                yield from self._flush()
        self._pending = self._pending[used:]

    @property
    def fed_seconds(self) -> float:
        """The audio fed so far, in seconds: where the stream stands."""
        return self._fed / RATE

    @property
    def bound(self) -> float:
        """The latest the stream can have begun, by the last feed alone."""
        return self._bound

    @property
    def origin(self) -> float:
        """The latest the stream can have begun, by all the feeds of the window: what :meth:`date` counts from."""
        return self._bounds[0][1] if self._bounds else 0.0

    @property
    def lag(self) -> float:
        """How much later than the stream's own pace the last feed arrived, in seconds: about 0 for a live stream
        (its audio arrives as it is said), the length of the stall for audio held up on the way and sent in a
        burst, whatever its dating (found by a hostile review: a burst from a stream's first chunk on was dated
        too late by its arrival)."""
        return self._bound - self._bounds[0][1] if self._bounds else 0.0

    @property
    def in_speech(self) -> bool:
        """Whether an utterance is under way (begun, not yet ended)."""
        return bool(self._endpointer.in_speech or self._speech)

    def new_stream(self) -> Iterator[np.ndarray]:
        """The microphone started again: the utterance under way ends (:meth:`end`), and the stream's dating starts
        afresh (its samples keep counting on, so gaps between utterances are measured across the two)."""
        yield from self.end()
        self._bounds.clear()
        self._bound = 0.0

    def date(self, sample: int) -> float:
        """When sample ``sample`` of the stream was said, at the latest, by the clock of :meth:`feed`'s ``at``.

        Audio never arrives before it was said, so each feed bounds when the stream began: no later than the time
        it was fed less all the audio fed so far. The earliest such bound of the last :data:`ORIGIN_WINDOW` seconds
        dates every sample (one stream is continuous: a chunk for every stretch of time, silence included). A burst
        of audio held up on the way (a stalled network, a message of many seconds) is so dated back to when it was
        said, not to when it arrived (found by a hostile review: a yes said before a proposal came, in a burst, as
        if said after it). A sender that leaves gaps has its later audio dated earlier than it was said: it may
        answer nothing (never the other way); it starts a new stream after a pause instead (a fresh detector)."""
        if not self._bounds:
            return sample / RATE
        return self._bounds[0][1] + sample / RATE

    def end(self) -> Iterator[np.ndarray]:
        """The stream ended: the utterance under way, if any."""
        if self._endpointer.in_speech:
            # end_stream needs at least one sample: a stream that ended on a frame's edge gives it silence
            rest = self._endpointer.end_stream(self._pending[: self._frame] or bytes(self._frame))
            if rest is not None:
                if not self._speech:  # the rest of speech cut as too long just before (found by the third review)
                    self._utterance_at = (self._next, self.date(self._next))
                self._speech.append(rest)
                self._next += len(rest) // 2
        # A fresh detector from here: its clock starts at the stream's next sample (the one ended kept its own,
        # and speech it held back would come out of it later).
        self._pending = b""
        self._endpointer = self._detector()
        self._origin = self._fed
        yield from self._flush()

    def _flush(self) -> Iterator[np.ndarray]:
        if self._speech:
            data, self._speech = b"".join(self._speech), []
            seconds = len(data) / 2 / RATE
            first, fed_at = self._utterance_at
            self.start, self.stop = first / RATE, first / RATE + seconds
            self.started_at, self.ended_at = fed_at, fed_at + seconds
            yield np.frombuffer(data, dtype="<i2").astype(np.int16)


BEHIND_SECONDS = 1.0
"""A yes whose audio arrived later than this beyond its stream's pace (:attr:`Utterances.lag`: held up on the way,
sent in a burst) is unclear: when it was said is not known well enough to answer the proposal on screen."""

PACE_SECONDS = 1.0
"""A yes is decided once this much more of its stream has arrived at the pace it is said (within
:data:`PACE_SLACK_SECONDS`): audio arriving faster than it is said is a stream catching up after a stall, and the
yes is only dated (and its lateness known) once it has caught up (found by hostile reviews: a stream held up from
its first chunk had a yes said before a proposal dated after it, sent in a burst or at 1.6 times its pace)."""
PACE_SLACK_SECONDS = 0.15
ORIGIN_SETTLED_SECONDS = 0.05
"""And its stream's dating has settled: over that second, its origin (:attr:`Utterances.origin`) fell no more than
this (found by the third review: a stream catching up at 1.12 times its pace passes the pace's slack, and its
origin falls the whole time)."""

RUN_ON_SECONDS = 1.0
"""A yes that begins less than this after other speech ended is part of what was said before it (measured on the
stream's own samples from the detector's cut, which keeps about 0.2 s after a word: pauses of 0.5 s and 1 s
between words of espeak-ng and flite measure 0.27–0.36 s and 0.78–0.87 s)."""


class RunOn:
    """A yes is only a yes on its own: the voice detector splits speech at a pause of about a third of a second, so
    "not … yes" or "I don't know … yes" comes as two utterances, and the second alone would be a yes (found by a
    hostile review). A yes that begins within :data:`RUN_ON_SECONDS` of the end of any utterance loud enough to
    be speech (an answer, unclear, and also what was ignored as too short or as noise: the classifier's noise
    class took short words such as "never" and "nah", found by the second review) is unclear instead. Gaps are
    measured in the stream's samples (:attr:`Utterances.start`, :attr:`Utterances.stop`), not by when the audio
    arrived: a network stall between two words does not lengthen the pause."""

    def __init__(self) -> None:
        self._speech_ended: float | None = None
        self._lost_at: float | None = None

    def judge(self, heard: Heard, start: float, stop: float) -> Heard:
        """``heard`` as it stands after what came before it; ``start`` and ``stop`` in seconds of the stream."""
        before = self._speech_ended
        if not heard.quiet:
            self._speech_ended = stop if before is None else max(before, stop)
        if heard.answer == YES and before is not None and start - before < RUN_ON_SECONDS:
            gap = max(start - before, 0.0)
            what = "lost audio" if before == self._lost_at else "other speech"
            return replace(heard, answer=None, kind="unclear", reason=f"a yes {gap:.2f} s after {what}")
        return heard

    def skip(self, seconds: float) -> None:
        """``seconds`` of time passed between two samples with no audio (a new stream after a pause)."""
        if self._speech_ended is not None:
            self._speech_ended -= seconds
        if self._lost_at is not None:
            self._lost_at -= seconds

    def lost(self, at: float) -> None:
        """Audio was lost at ``at`` (seconds of the stream): it may have been a "not", so a yes right after it is
        unclear, as after speech (found by a hostile review: a flood of audio dropped the words before a yes)."""
        self._speech_ended = self._lost_at = at if self._speech_ended is None else max(self._speech_ended, at)


def _unclear(heard: Heard, why: str) -> Heard:
    return replace(heard, answer=None, kind="unclear", reason=f"yes-like, but {why}")


@dataclass(frozen=True)
class _Held:
    heard: Heard
    first: int  # the yes's first sample in the stream
    bound: float  # the bound of the feed that ended it
    since: float  # where the pace is being measured from, in seconds of the stream
    since_at: float  # and when that audio arrived
    since_origin: float  # and the stream's origin then


@dataclass(frozen=True)
class _Chunk:
    samples: np.ndarray
    at: float
    number: int
    new_stream: bool = False
    masked: bool = False
    masked_sound: bool = False  # masked, and there was sound under the mask


class VoiceListener:
    """Audio chunks in (any thread), decisions out (``on_heard``, called on the listener's own thread).

    Chunks wait in a bounded queue; when the decoder falls behind, the oldest audio is dropped (counted in
    :attr:`dropped`), never decoded late as an answer to a later proposal. Where audio was dropped the utterance
    under way ends and is never a yes, nor is a yes that begins right after (:meth:`RunOn.lost`).
    :attr:`cpu_seconds` and :attr:`audio_seconds` measure the decoder's cost.
    """

    def __init__(
        self,
        on_heard: Callable[[Heard], None],
        settings: VoiceSettings | None = None,
        recognizer: YesNoRecognizer | None = None,
        max_queue: int = 50,
    ) -> None:
        self.on_heard = on_heard
        self.recognizer = recognizer or YesNoRecognizer(settings)
        self.dropped = 0
        self._closed = False
        self.cpu_seconds = 0.0
        self.audio_seconds = 0.0
        self._queue: queue.Queue[_Chunk | None] = queue.Queue(max_queue)
        self._numbers = itertools.count()  # each chunk's: one missing where audio was dropped
        self._utterances = Utterances()
        self._run_on = RunOn()
        self._unfinished = 0  # chunks fed and neither decoded in full nor dropped
        self._held: list[_Held] = []  # yeses waiting for the stream to show its pace
        self._sound_at = -math.inf  # where in the stream the last chunk loud enough to be speech ended
        self._min_dbfs = (settings or getattr(self.recognizer, "settings", None) or VoiceSettings()).min_dbfs
        self._count_lock = threading.Lock()
        self.decoded_at = -math.inf
        """When the last chunk decoded in full arrived (``feed``'s ``at``)."""
        self.fed_at = -math.inf
        """When the last chunk fed arrived."""
        self._thread = threading.Thread(target=self._run, name="voice", daemon=True)
        self._thread.start()

    def feed(self, chunk: bytes, at: float | None = None, new_stream: bool = False, masked: bool = False) -> None:
        """One chunk of 16-bit little-endian PCM at 16 kHz, arrived at ``at`` (``time.monotonic``; by default now:
        a sender that cuts a long message into chunks dates each by the audio that follows it in the message).
        ``new_stream``: the microphone started again with this chunk (the utterance under way ends, the stream is
        dated afresh). ``masked``: the chunk is silence put in place of audio that is not the user's (the robot's
        own voice): a "not" may have been said under it, so it is treated as lost audio.

        Raises:
            SourceError: For a malformed chunk (see :func:`pcm_samples`); nothing of it is used.
        """
        if self._closed:
            raise SourceError("the voice listener is closed")
        at = time.monotonic() if at is None else at
        samples = pcm_samples(chunk)
        # masked: silence, whatever it holds (found by the second review: a yes inside was heard), and lost audio
        # where it held sound (a "not" may have been said over the robot's voice)
        loud = masked and _dbfs(samples - np.mean(samples, dtype=np.float64)) >= self._min_dbfs
        if masked:
            samples = np.zeros_like(samples)
        item = _Chunk(samples, at, next(self._numbers), new_stream, masked, loud)
        self.fed_at = max(self.fed_at, at)
        with self._count_lock:
            self._unfinished += 1
        while True:
            try:
                self._queue.put_nowait(item)
                return
            except queue.Full:
                try:
                    dropped = self._queue.get_nowait()
                    self.dropped += 1
                    if dropped is not None:
                        with self._count_lock:
                            self._unfinished -= 1
                except queue.Empty:
                    pass

    def flush(self) -> None:
        """The stream paused or ended: decide the utterance under way now."""
        with self._count_lock:
            self._unfinished += 1
        self._queue.put(_Chunk(np.zeros(0, np.int16), time.monotonic(), next(self._numbers)))

    def end_stalled(self) -> None:
        """A stream that stopped with an utterance under way (nothing more to decode): decide it now."""
        if not self._closed and self._unfinished <= 0 and self._utterances.in_speech:
            self.flush()

    @property
    def idle(self) -> bool:
        """Whether everything fed has been decoded and no utterance is under way."""
        return self._closed or (self._unfinished <= 0 and not self._utterances.in_speech)

    def caught_up(self, since: float) -> bool:
        """Whether everything that arrived by ``since`` has been decoded and no utterance is under way: what this
        microphone heard by then has been delivered."""
        return self.idle and (self._closed or self.decoded_at >= since)

    def close(self, wait: float = 5.0) -> None:
        """Stop listening: audio not yet decoded is dropped, and the thread ends after the utterance under way."""
        self._closed = True
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                break
        with contextlib.suppress(queue.Full):
            self._queue.put_nowait(None)
        self._thread.join(wait)

    def _run(self) -> None:
        expected = 0
        while True:
            item = self._queue.get()
            if item is None:
                return
            samples, fed_at = item.samples, item.at
            seconds = len(samples) / RATE
            if item.new_stream:  # what the last stream held is decided; pauses between words span the two
                self._deliver(self._utterances.new_stream(), fed_at)
                self._release(broken="its stream ended right after it")
                if self._sound_at > self._utterances.fed_seconds - RUN_ON_SECONDS:
                    # sound at the old stream's end that its detector had not yet taken for speech (a short "not"
                    # cut by the new stream, found by a hostile review): as lost audio
                    self._run_on.lost(self._sound_at)
                self._run_on.skip(max(fed_at - seconds - self.decoded_at, 0.0) if expected else 0.0)
                # and what came before the new stream's first sample is not known (audio the sender could not send,
                # found by the second review): a yes at once is unclear
                self._run_on.lost(self._utterances.fed_seconds)
            if item.number != expected:  # audio was dropped before this chunk: what was under way is cut there
                self._deliver(self._utterances.end(), fed_at, cut=True)
                self._release(broken="audio was lost right after it")
                self._run_on.lost(self._utterances.fed_seconds)
            if item.masked:  # as dropped audio: what was under way is cut, and a yes right after is unclear
                self._deliver(self._utterances.end(), fed_at, cut=True)
            expected = item.number + 1
            self.audio_seconds += seconds
            if len(samples) and _dbfs(samples - np.mean(samples, dtype=np.float64)) >= self._min_dbfs:
                self._sound_at = self._utterances.fed_seconds + seconds  # where this chunk will end
            self._deliver(
                self._utterances.end() if len(samples) == 0 else self._utterances.feed(samples, fed_at), fed_at
            )
            if item.masked:
                self._deliver(self._utterances.end(), fed_at, cut=True)
            if item.masked_sound:
                self._run_on.lost(self._utterances.fed_seconds)
            broken = "its stream ended right after it" if len(samples) == 0 else None
            self._release(fed_at, broken="audio was lost right after it" if item.masked_sound else broken)
            self.decoded_at = fed_at
            with self._count_lock:
                self._unfinished -= 1

    def _deliver(self, found: Iterator[np.ndarray], fed_at: float, cut: bool = False) -> None:
        """Decide each utterance ``found`` (the detector runs as it is iterated) and hand it on; ``cut``: audio was
        lost in it."""
        start = time.thread_time()
        for utterance in found:
            found_in = self._utterances
            try:
                heard = self._run_on.judge(self.recognizer.hear(utterance), found_in.start, found_in.stop)
                heard = replace(heard, started_at=found_in.started_at, ended_at=fed_at)
            except Exception:  # a decoder failure must not silence the listener: this utterance is lost
                log.exception("voice: an utterance could not be decoded")
                continue
            if cut and heard.answer == YES:
                heard = replace(heard, answer=None, kind="unclear", reason="yes-like, but audio was lost in it")
            self.cpu_seconds += time.thread_time() - start
            if heard.answer == YES:  # decided once the stream shows it is not catching up (:meth:`_release`)
                if len(self._held) >= 8:  # a stream that never keeps pace holds no more than this
                    self._hand_on(_unclear(self._held.pop(0).heard, "its stream never kept pace"))
                at, first = found_in.fed_seconds, round(found_in.start * RATE)
                self._held.append(_Held(heard, first, found_in.bound, at, fed_at, found_in.origin))
            else:
                if not heard.quiet:  # speech right after a yes ("yes … um, wait"; found by the third review)
                    self._release(broken="speech followed it")
                self._hand_on(heard)
            start = time.thread_time()
        self.cpu_seconds += time.thread_time() - start

    def _release(self, fed_at: float = 0.0, broken: str | None = None) -> None:
        """Decide the yeses held (:data:`PACE_SECONDS`): each once its stream has gone on at the pace it is said,
        dated then by all the stream's bounds, and unclear if it came late; all of them unclear if the stream was
        ``broken`` (ended, lost audio) before that."""
        waiting = []
        for held in self._held:
            heard = held.heard
            if broken:
                self._hand_on(replace(heard, answer=None, kind="unclear", reason=f"yes-like, but {broken}"))
                continue
            audio = self._utterances.fed_seconds - held.since
            if audio < PACE_SECONDS or self._utterances.in_speech:  # and what is being said after it is heard out
                waiting.append(held)
                continue
            origin = self._utterances.origin
            fast = audio - (fed_at - held.since_at) > PACE_SLACK_SECONDS
            if fast or held.since_origin - origin > ORIGIN_SETTLED_SECONDS:  # still catching up: look again
                waiting.append(replace(held, since=self._utterances.fed_seconds, since_at=fed_at, since_origin=origin))
                continue
            behind = held.bound - self._utterances.origin
            heard = replace(heard, started_at=self._utterances.date(held.first))
            if behind > BEHIND_SECONDS:
                heard = replace(heard, answer=None, kind="unclear", reason=f"yes-like, but it came {behind:.1f} s late")
            self._hand_on(heard)
        self._held = waiting

    def _hand_on(self, heard: Heard) -> None:
        try:
            self.on_heard(heard)
        except Exception:  # a failing consumer must not silence the listener
            log.exception("voice: a decision could not be delivered")


def hear_file(path: str | Path, recognizer: YesNoRecognizer | None = None) -> list[Heard]:
    """Every utterance of a WAV file, decided (with half a second of silence around it, as in a stream: the voice
    activity detector misses a word that starts at the file's first sample)."""
    return hear_samples(padded(read_wav(path)), recognizer)


def padded(samples: np.ndarray, seconds: float = 0.5) -> np.ndarray:
    """``samples`` with ``seconds`` of silence before and after."""
    pad = np.zeros(round(seconds * RATE), np.int16)
    return np.concatenate([pad, samples, pad])


def hear_samples(samples: np.ndarray, recognizer: YesNoRecognizer | None = None) -> list[Heard]:
    """Every utterance of a stream of samples (one channel of int16), decided as the live listener decides."""
    recognizer = recognizer or YesNoRecognizer()
    utterances, run_on = Utterances(), RunOn()
    heard = []
    for utterance in itertools.chain(utterances.feed(samples), utterances.end()):
        heard.append(run_on.judge(recognizer.hear(utterance), utterances.start, utterances.stop))
    return heard
