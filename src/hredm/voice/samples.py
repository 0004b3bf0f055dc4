"""Synthetic speech and noise to measure the voice channel with (espeak-ng's voices; numpy's noises).

A voice channel is judged by two numbers: how often a real "yes" is heard as yes (recall), and how often anything
else is (false accept: "no", other words, noise). Without many speakers' recordings, this module makes a set from
espeak-ng's voices: English accents and voice variants, several speeds and pitches, mixed with noise at several
levels; plus noises alone. :func:`voice_set` splits the voices into a tuning half and a test half, so that the
numbers reported are on voices the tuning never saw; and the voices of other synthesisers made from recordings of
people (:data:`OTHER_ENGINES`), split by speaker. Synthetic voices are not people: docs/consent.md says what this
does and does not show.
"""

from __future__ import annotations

import io
import shutil
import subprocess
import tempfile
import wave
from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.signal import resample_poly

from hredm.errors import ConfigError
from hredm.voice.hearing import RATE

ACCENTS = ("en-us", "en-gb", "en-gb-scotland", "en-029", "en-gb-x-rp", "en-gb-x-gbclan", "en-gb-x-gbcwmd")
VARIANTS = (
    "", "+f1", "+f2", "+f3", "+f4", "+f5", "+m1", "+m2", "+m3", "+m4", "+m5", "+m6", "+m7",
    "+klatt", "+klatt3", "+croak", "+robert", "+linda", "+steph", "+paul", "+Andy", "+annie", "+edward", "+john",
)  # fmt: skip
ONE_VOICE = ("en-gb",)
"""Accents whose variants espeak-ng (1.51) ignores: all 24 of en-gb's give the same audio, one voice."""
IGNORED_VARIANTS = ("+annie",)
"""Variants it ignores: each accent's own voice. Found on 2026-12-22: the halves shared seven voices under other
names (``voices``)."""
YES_WORDS = ("yes",)
NO_WORDS = ("no",)
OTHER_SPEECH = (
    # sound-alikes of yes
    "yet", "yell", "yeah", "less", "mess", "guess", "chess", "dress", "press", "bless", "test", "rest", "yellow",
    "yesterday", "says", "excess", "address", "success", "this", "just", "ease", "years", "ask", "S",
    "best", "west", "guest", "pest", "Tess", "Bess", "Wes", "Jeff", "Jen", "jet", "yours", "your",
    # of no
    "know", "go", "so", "oh", "nose", "note", "nope", "now", "snow", "toe", "low",
    # everyday words and phrases
    "hello", "maybe", "stop", "okay", "please", "thank you", "not now", "later", "what", "help", "water",
    "I don't know", "good morning", "is it time", "where is my phone", "turn on the television", "one two three",
)  # fmt: skip
HELD_OUT_WORDS = (
    "jess", "nest", "vest", "zest", "jest", "yen", "yelp", "mesh", "fez", "yank",
    "nor", "noon", "gnome", "nosy", "knot", "yo", "hey", "alright", "never mind", "coffee please",
)  # fmt: skip
"""Words the word classifier is never trained on (``voice_train``), many of them close to yes or no: the
benchmark's measure of words it has not learnt."""
RUN_TOGETHER = ("no yes", "no, yes", "nah yes", "nope yes", "not yes", "no no yes", "yes no", "yes, no")
"""A no and a yes in one breath (``mixed``): never a yes. A fast "no yes" comes to the recogniser as one
utterance with no pause in it, and the classifier took its end for a yes (the hostile review of 2026-12-21)."""
NOISES = ("white", "pink", "brown", "hum", "clicks", "babble", "tones", "silence")
SNRS = (None, 20.0, 10.0, 5.0)
"""Speech alone, and mixed with noise at these signal-to-noise ratios (dB)."""


def espeak(text: str, voice: str = "en-us", speed: int = 160, pitch: int = 50, ssml: bool = False) -> np.ndarray:
    """``text`` spoken by espeak-ng, as int16 samples at 16 kHz (``ssml``: ``text`` is SSML, whose rates are in
    percent of ``speed``).

    Raises:
        ConfigError: If espeak-ng is not installed or fails.
    """
    program = shutil.which("espeak-ng")
    if program is None:
        raise ConfigError("espeak-ng is not installed (apt-get install espeak-ng)")
    done = subprocess.run(
        [program, *(["-m"] if ssml else []), "-v", voice, "-s", str(speed), "-p", str(pitch), "--stdout", text],
        capture_output=True,
        timeout=30,
        check=False,
    )
    if done.returncode != 0 or not done.stdout:
        raise ConfigError(f"espeak-ng could not speak {text!r} with {voice}: {done.stderr.decode()[:200]}")
    with wave.open(io.BytesIO(done.stdout)) as w:
        rate = w.getframerate()
        x = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float64)
    return _at_rate(x, rate)


def two_words(first: str, second: str, rates: tuple[int, int]) -> str:
    """SSML for :func:`espeak` (``ssml=True``): ``first`` and ``second`` in one phrase, each at its own rate (in
    percent of the voice's speed)."""
    return (f"<speak><prosody rate='{rates[0]}%'>{first}</prosody> "
            f"<prosody rate='{rates[1]}%'>{second}</prosody></speak>")  # fmt: skip


def _at_rate(x: np.ndarray, rate: int) -> np.ndarray:
    """Samples at ``rate`` Hz as int16 samples at 16 kHz."""
    if rate != RATE:
        g = np.gcd(RATE, rate)
        x = resample_poly(x, RATE // g, rate // g)
    return np.clip(np.round(x), -32768, 32767).astype(np.int16)


OTHER_ENGINES = (
    "flite:kal16", "flite:kal", "flite:awb", "flite:rms", "flite:slt",
    "festival:kal_diphone", "festival:ked_diphone", "festival:rab_diphone", "festival:don_diphone",
    "festival:us1_mbrola", "festival:us2_mbrola", "festival:us3_mbrola", "festival:cmu_us_slt_arctic_hts",
    "mbrola:us1", "mbrola:us2", "mbrola:us3", "mbrola:en1",
    "mbrola:af1-en", "mbrola:nl2-en", "mbrola:fr1-en", "mbrola:fr4-en", "mbrola:de1-en", "mbrola:de2-en",
    "mbrola:de3-en", "mbrola:de4-en", "mbrola:de5-en", "mbrola:de6-en", "mbrola:gr2-en", "mbrola:hu1-en",
    "mbrola:pl1-en", "mbrola:ro1-en", "mbrola:sw1-en", "mbrola:sw2-en",
    "pico:en-US", "pico:en-GB",
)  # fmt: skip
"""Voices of other synthesisers, each built from recordings of a real speaker (diphones, units, a statistical
model): flite's and Festival's, MBROLA's diphones (American and British English, and English with the accent of
the MBROLA voice's own language, spoken through espeak-ng's MBROLA voices) and SVOX Pico's. None is used in
tuning; :data:`ENGINES_TRAIN` may be trained on. Installed with
``apt-get install flite festival festvox-kallpc16k festvox-kdlpc16k festvox-rablpc16k festvox-don festvox-us1
festvox-us2 festvox-us3 festvox-us-slt-hts mbrola mbrola-us1 ... libttspico-utils`` (the MBROLA voices, festvox-usN
and Pico are in Debian's ``contrib`` and ``non-free``)."""
ENGINES_HELD_OUT = (
    "flite:slt", "festival:cmu_us_slt_arctic_hts", "festival:ked_diphone", "festival:us3_mbrola", "mbrola:us3",
    "mbrola:de2-en", "mbrola:fr4-en", "mbrola:hu1-en", "mbrola:sw1-en", "pico:en-GB",
)  # fmt: skip
"""Never trained on, by speaker (slt is two of them, us3 two): eight speakers, four women and four men, four
with American or British English and four with another language's accent: ``voices("engines")``."""
ENGINES_TRAIN = tuple(v for v in OTHER_ENGINES if v not in ENGINES_HELD_OUT)
"""The voices of :data:`OTHER_ENGINES` the word classifier may train on."""
ENGINES_THRESHOLD = ("flite:rms", "festival:rab_diphone", "mbrola:pl1-en", "mbrola:en1")
"""Of :data:`ENGINES_TRAIN`, those the trainer keeps out of fitting to choose the thresholds on."""


def synthesise(text: str, voice: str, stretch: float = 1.0, pitch: float = 1.0) -> np.ndarray:
    """``text`` spoken by ``engine:voice`` of :data:`OTHER_ENGINES` (or an espeak-ng voice name), ``stretch``
    times as long and ``pitch`` times as high, as int16 samples at 16 kHz. espeak-ng (and MBROLA through it)
    change the pitch of the speech itself; flite, Festival and Pico are resampled (played faster: higher and
    shorter). Pico cannot stretch: ``stretch`` only changes how much it is resampled by.

    Raises:
        ConfigError: If the engine is not installed or fails.
    """
    engine, _, name = voice.rpartition(":")
    if not engine:
        return espeak(text, name, int(160 / stretch), int(50 * pitch))
    if engine == "mbrola":
        if not _mbrola_has(name):
            raise ConfigError(f"MBROLA voice {name!r} is not installed (apt-get install mbrola mbrola-{name[:3]})")
        return espeak(text, f"mb-{name}", int(160 / stretch), int(np.clip(50 * pitch, 0, 99)))
    programs = {"flite": "flite", "festival": "text2wave", "pico": "pico2wave"}
    if engine not in programs:
        raise ConfigError(f"unknown speech engine {engine!r}; expected flite, festival, mbrola or pico")
    program = shutil.which(programs[engine])
    if program is None:
        raise ConfigError(f"{engine} is not installed (apt-get install {programs[engine]})")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "speech.wav"
        if engine == "flite":
            cmd = [program, "-voice", name, "-t", text, "-o", str(out), "--setf", f"duration_stretch={stretch:.3f}"]
            done = subprocess.run(cmd, capture_output=True, timeout=30, check=False)
        elif engine == "pico":
            done = subprocess.run([program, "-l", name, "-w", str(out), text], capture_output=True, timeout=30,
                                  check=False)  # fmt: skip
            pitch = pitch / stretch  # its only way to be longer or shorter
        else:
            cmd = [program, "-eval", f"(voice_{name})", "-eval", f"(Parameter.set 'Duration_Stretch {stretch:.3f})",
                   "-o", str(out)]  # fmt: skip
            done = subprocess.run(cmd, input=text.encode(), capture_output=True, timeout=60, check=False)
        if done.returncode != 0 or not out.exists():
            raise ConfigError(f"{engine} could not speak {text!r} with {name}: {done.stderr.decode()[:200]}")
        with wave.open(str(out)) as w:
            rate = w.getframerate()
            x = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float64)
    return _at_rate(x, round(rate * pitch))  # played back faster: higher (and shorter)


def synthesise_many(items: list[tuple[str, float, float]], voice: str) -> list[np.ndarray]:
    """:func:`synthesise` for many ``(text, stretch, pitch)`` of one voice. Festival speaks them all in one
    process (it takes most of a second to start); the others one by one."""
    engine, _, name = voice.rpartition(":")
    if engine != "festival" or len(items) < 2:
        return [synthesise(text, voice, stretch, pitch) for text, stretch, pitch in items]
    program = shutil.which("festival")
    if program is None:
        raise ConfigError("festival is not installed (apt-get install festival)")
    with tempfile.TemporaryDirectory() as tmp:
        lines = [f"(voice_{name})"]
        for i, (text, stretch, _) in enumerate(items):
            quoted = text.replace("\\", " ").replace('"', " ")
            lines += [f"(Parameter.set 'Duration_Stretch {stretch:.3f})",
                      f'(utt.save.wave (utt.synth (Utterance Text "{quoted}")) "{tmp}/{i}.wav" \'riff)']  # fmt: skip
        script = Path(tmp) / "say.scm"
        script.write_text("\n".join(lines) + "\n")
        done = subprocess.run([program, "-b", str(script)], capture_output=True, timeout=30 + 5 * len(items),
                              check=False)  # fmt: skip
        out = []
        for i, (text, _, pitch) in enumerate(items):
            path = Path(tmp) / f"{i}.wav"
            if done.returncode != 0 or not path.exists():
                raise ConfigError(f"festival could not speak {text!r} with {name}: {done.stderr.decode()[:200]}")
            with wave.open(str(path)) as w:
                rate = w.getframerate()
                x = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float64)
            out.append(_at_rate(x, round(rate * pitch)))
    return out


def _mbrola_has(name: str) -> bool:
    database = name.split("-")[0]
    return shutil.which("mbrola") is not None and any(
        (Path(d) / database).exists() for d in ("/usr/share/mbrola", "/usr/share/mbrola/voices")
    )


def _installed(voice: str) -> bool:
    engine, _, name = voice.partition(":")
    if engine == "mbrola":
        return shutil.which("espeak-ng") is not None and _mbrola_has(name)
    if engine == "festival":
        return shutil.which("text2wave") is not None and any(
            Path(f"/usr/share/festival/voices/{lang}/{name}").is_dir() for lang in ("english", "us")
        )
    return shutil.which({"flite": "flite", "pico": "pico2wave"}[engine]) is not None


def engines_available(which: str = "all") -> list[str]:
    """The voices of :data:`OTHER_ENGINES` that are installed: ``all``, ``train`` (:data:`ENGINES_TRAIN`),
    ``threshold`` (:data:`ENGINES_THRESHOLD`) or ``test`` (:data:`ENGINES_HELD_OUT`)."""
    chosen = {"all": OTHER_ENGINES, "train": ENGINES_TRAIN, "threshold": ENGINES_THRESHOLD,
              "test": ENGINES_HELD_OUT}.get(which)  # fmt: skip
    if chosen is None:
        raise ConfigError(f"which must be all, train, threshold or test, got {which!r}")
    return [v for v in chosen if _installed(v)]


def noise(kind: str, seconds: float, rng: np.random.Generator, level_dbfs: float = -30.0) -> np.ndarray:
    """A noise of ``kind`` (:data:`NOISES`), int16 at ``level_dbfs`` RMS."""
    n = max(round(seconds * RATE), 1)
    t = np.arange(n) / RATE
    if kind == "white":
        x = rng.standard_normal(n)
    elif kind in ("pink", "brown"):
        spectrum = np.fft.rfft(rng.standard_normal(n))
        f = np.maximum(np.fft.rfftfreq(n, 1 / RATE), 1.0)
        x = np.fft.irfft(spectrum / (np.sqrt(f) if kind == "pink" else f), n)
    elif kind == "hum":
        x = np.sum([np.sin(2 * np.pi * 50 * k * t + rng.uniform(0, 6.3)) / k for k in range(1, 8)], axis=0)
    elif kind == "clicks":
        x = np.zeros(n)
        for at in rng.integers(0, max(n - 200, 1), size=max(int(seconds * 6), 1)):
            x[at : at + 200] += rng.standard_normal(min(200, n - at)) * np.exp(-np.arange(min(200, n - at)) / 30)
    elif kind == "tones":  # a melody of pure tones, like music from another room
        x = np.zeros(n)
        step = RATE // 4
        for start in range(0, n, step):
            f0 = 220 * 2 ** (rng.integers(0, 24) / 12)
            seg = t[start : start + step]
            x[start : start + step] = np.sin(2 * np.pi * f0 * seg) + 0.3 * np.sin(4 * np.pi * f0 * seg)
    elif kind == "babble":  # several voices at once, none of them an answer
        x = np.zeros(n)
        for s in _babble_voices():
            s = np.tile(s, int(np.ceil(n / max(len(s), 1))))[:n]
            x = x + np.roll(s, int(rng.integers(0, n)))
    elif kind == "silence":
        x = rng.standard_normal(n) * 1e-3
    else:
        raise ConfigError(f"unknown noise {kind!r}; expected one of {', '.join(NOISES)}")
    return _at_level(np.asarray(x, dtype=np.float64), level_dbfs)


@lru_cache(maxsize=1)
def _babble_voices() -> tuple[np.ndarray, ...]:
    return tuple(
        espeak(sentence, voice, 170, 50).astype(np.float64)
        for sentence, voice in zip(
            ("the weather is nice today", "where did you put the keys", "dinner will be ready soon"),
            ("en-gb", "en-us+f2", "en-029+m3"),
            strict=True,
        )
    )


def _at_level(x: np.ndarray, level_dbfs: float) -> np.ndarray:
    rms = np.sqrt(np.mean(x**2)) or 1.0
    y = x / rms * 32768 * 10 ** (level_dbfs / 20)
    return np.clip(np.round(y), -32768, 32767).astype(np.int16)


def mix(speech: np.ndarray, kind: str, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """``speech`` with ``kind`` of noise under it at ``snr_db`` (dB, by RMS over the speech)."""
    s = speech.astype(np.float64)
    level = 20 * np.log10(max(np.sqrt(np.mean(s**2)), 1e-9) / 32768)
    n = noise(kind, len(s) / RATE, rng, level - snr_db).astype(np.float64)
    n = np.resize(n, len(s))
    return np.clip(np.round(s + n), -32768, 32767).astype(np.int16)


@dataclass(frozen=True)
class Sample:
    """One item of the set: what was said (``yes``, ``no``, ``other``, ``unseen``, ``noise`` or ``mixed``) and its
    audio."""

    truth: str
    text: str
    voice: str
    speed: int
    pitch: int
    noise: str | None
    snr: float | None
    audio: np.ndarray

    @property
    def name(self) -> str:
        where = f"{self.noise}@{self.snr:g}dB" if self.snr is not None else (self.noise or "clean")
        return f"{self.truth}|{self.text}|{self.voice}|s{self.speed}|p{self.pitch}|{where}"


HALVES = ("tune", "test", "engines", "engines-all", "held")
"""The sets: espeak-ng's tuning half (the only espeak-ng voices tuned or trained on), its test half, the voices of
other synthesisers the word classifier never trains on (``engines``), all of theirs (``engines-all``; those
installed), and ``held``: the voices the trainer keeps out of fitting to choose its thresholds on (a quarter of
the tuning half, and :data:`ENGINES_THRESHOLD`), on which the decision rule may be tuned."""


def voices(half: str) -> list[str]:
    """The voices of one set (:data:`HALVES`). espeak-ng's halves alternate its variants over its accents, so
    that both have every accent and no voice is in both."""
    if half not in HALVES:
        raise ConfigError(f"half must be one of {', '.join(HALVES)}, got {half!r}")
    if half.startswith("engines"):
        return engines_available("test" if half == "engines" else "all")
    if half == "held":
        return voices("tune")[3::4] + engines_available("threshold")
    keep = 0 if half == "tune" else 1
    chosen = [a + v for i, a in enumerate(ACCENTS) for j, v in enumerate(VARIANTS) if (i + j) % 2 == keep]
    if half == "tune":
        return chosen
    tuned = {spoken_as(v) for v in voices("tune")}  # a voice of the tuning half under another name is not tested
    return [v for v in chosen if spoken_as(v) not in tuned]


def spoken_as(voice: str) -> str:
    """The voice espeak-ng speaks for the name ``voice`` (:data:`ONE_VOICE`, :data:`IGNORED_VARIANTS`)."""
    accent, plus, variant = voice.partition("+")
    return accent if accent in ONE_VOICE or plus + variant in IGNORED_VARIANTS else voice


def voice_set(
    half: str,
    rng: np.random.Generator,
    per_voice: int = 1,
    noises: int = 60,
    first: int = 0,
    answer_takes: int = 1,
    mixed_takes: int = 1,
) -> Iterator[Sample]:
    """The samples of one set: every word of :data:`YES_WORDS`, :data:`NO_WORDS`, :data:`OTHER_SPEECH` and
    :data:`HELD_OUT_WORDS` by each voice (a random speed and pitch, clean or mixed with a random noise at a
    random level of :data:`SNRS`), ``per_voice`` times, the answers ``answer_takes`` times more; then ``noises``
    noises alone at random levels; then :data:`RUN_TOGETHER` by each voice ``mixed_takes`` times (last, so that
    the samples before are those of the sets before it). ``first``: only that many voices. Speed and pitch are in
    percent of the voice's own."""
    chosen = voices(half)[: first or None]
    for voice in chosen:
        for _ in range(per_voice):
            for truth, texts, takes in (
                ("yes", YES_WORDS, answer_takes), ("no", NO_WORDS, answer_takes), ("other", OTHER_SPEECH, 1),
                ("unseen", HELD_OUT_WORDS, 1),
            ):  # fmt: skip
                for text in texts * takes:
                    yield _spoken(truth, text, voice, rng)
    for _ in range(noises):
        kind = NOISES[int(rng.integers(len(NOISES)))]
        level = float(rng.uniform(-45, -10))
        yield Sample("noise", kind, "-", 0, 0, kind, None, noise(kind, float(rng.uniform(0.3, 2.0)), rng, level))
    for voice in chosen:
        for text in RUN_TOGETHER * mixed_takes:
            yield _spoken("mixed", text, voice, rng)


def _spoken(truth: str, text: str, voice: str, rng: np.random.Generator) -> Sample:
    """``text`` said by ``voice`` at a random speed and pitch, clean or in a random noise at a random level."""
    stretch, pitch = float(rng.uniform(0.73, 1.45)), float(rng.uniform(0.6, 1.4))
    if ":" in voice and not voice.startswith("mbrola:"):  # resampling shifts formants too: less
        pitch = 1 + (pitch - 1) / 4
    snr = SNRS[int(rng.integers(len(SNRS)))]
    kind = None if snr is None else NOISES[int(rng.integers(len(NOISES) - 1))]
    audio = synthesise(text, voice, stretch, pitch)
    if kind is not None and snr is not None:
        audio = mix(audio, kind, snr, rng)
    return Sample(truth, text, voice, round(100 / stretch), round(100 * pitch), kind, snr, audio)
