"""Training the voice channel's word classifier (``voice_net``) on synthetic speech.

The set: espeak-ng's voices of the tuning half only (``voice_samples.voices("tune")``), each saying "yes" and "no"
many times and every word and phrase of :data:`TRAIN_OTHER` once, at random speeds and pitches, then changed as a
microphone and a room change speech: a little faster or slower, a tilted spectrum, some reverberation, noise of
every kind of ``voice_samples.NOISES`` at 30 to 0 dB; plus noises alone. Every clip goes through the same voice
activity detector as live audio, so the network sees what it will be given. A quarter of the tuning voices are
kept out of training: the yes threshold is the lowest one that takes no more than :data:`TARGET_FALSE_ACCEPT` of
their other clips for yes.

With ``engines`` (the shipped model: ``hredm voice train --engines``), also the voices of other synthesisers made
from recordings of people (``voice_samples.ENGINES_TRAIN``; four of them only for the thresholds), each several
times at random lengths and pitches. Words of ``voice_samples.HELD_OUT_WORDS`` are never trained on, and the test
half's voices and ``voice_samples.ENGINES_HELD_OUT`` never heard: the benchmark measures them. Needs torch (the
``train`` extra) and espeak-ng.
"""

from __future__ import annotations

import json
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from hredm.errors import ConfigError, DataFileError
from hredm.files import atomic_write_bytes
from hredm.voice import hearing as voice
from hredm.voice import samples as voice_samples
from hredm.voice.word_net import (
    CLASSES,
    FLOOR_DB,
    FRAMES,
    INPUTS,
    N_MELS,
    above_floor,
    features,
    mel_power,
    model_input,
)

YES_TEXTS = ("yes", "yes.", "yes!")
NO_TEXTS = ("no", "no.", "no!")
PHRASES = (
    "not yes", "yes or no", "say yes", "yes please", "oh yes", "yes yes", "no no", "not no", "no way", "oh no",
    "yeah", "yep", "yup", "okay", "sure", "uh huh", "hmm", "um", "er",
)  # fmt: skip
RUN_TOGETHER = (("yes", "no"), ("yes", "nah"), ("yes", "not"), ("yes", "no no"), ("no", "yes"), ("nah", "yes"),
                ("not", "yes"), ("no no", "yes"))  # fmt: skip
"""A yes and a no in one breath, learnt as "other". Each voice says them as plain text (as every phrase of
:data:`TRAIN_OTHER`), and espeak-ng's voices say :attr:`TrainSettings.mixed_takes` more of them with each word at
its own rate (:func:`run_together`). Pairs with "nope" are never trained on: ``voice_samples.RUN_TOGETHER``'s
"nope yes", and ``voice_run_together.py``'s "nope yes" and "yes nope", measure pairs the network has not heard."""
TRAIN_OTHER = tuple(
    dict.fromkeys(
        w
        for w in (
            *voice.SOUND_ALIKES,
            *voice.OTHER_WORDS,
            *voice_samples.OTHER_SPEECH,
            *PHRASES,
            *(" ".join(pair) for pair in RUN_TOGETHER),
        )
        if w not in (*YES_TEXTS, *NO_TEXTS) and w not in voice_samples.HELD_OUT_WORDS
    )
)
"""Every word and phrase the network learns to call "other"."""
HARD = ("yet", "yeah", "guess", "yesterday", "less", "yep", "yell", "says", "test", "this", "yes or no", "not yes",
        "know", "nope", "now", "go", "best", "guest", "Jeff", "years", "yours")  # fmt: skip
"""The words closest to yes or no (those most often taken for them): each voice says them
:attr:`TrainSettings.hard_takes` times more."""
TARGET_FALSE_ACCEPT = {"yes": 0.005, "no": 0.01}
"""The thresholds' aim on held-out tuning voices: at most the issue's target (one other clip in two hundred) taken
for yes by the classifier alone, on clips harder than the benchmark's (noise down to 0 dB); pocketsphinx's check
comes on top (docs/consent.md: 0.1 % chose a threshold of 0.94 that halved the recall on voices of other
synthesisers, for false accepts far below the target). A "no" that was not one only declines: one in a hundred."""


@dataclass(frozen=True)
class TrainSettings:
    """Attributes:
    answer_takes: Clips of "yes" (and of "no") per voice.
    noises: Clips of noise alone.
    epochs: Passes over the set.
    seed: Random seed of the set and the training.
    voices: Only the first this many voices of the tuning half (0: all; fewer for a quick try).
    other_share: The share of :data:`TRAIN_OTHER` each voice says (a random draw per voice and word).
    hard_takes: How many more times each voice says each word of :data:`HARD`.
    engines: Also train on the other synthesisers' training voices (``voice_samples.ENGINES_TRAIN``, those
        installed), each at random lengths and pitches; those of ``voice_samples.ENGINES_THRESHOLD`` join the
        held-out voices the thresholds are chosen on.
    engine_takes: How many times each of those voices says everything (it has no variants of its own).
    width: The network's channels, as a multiple of (16, 32, 64, 64) (the shipped model: 2).
    inputs: What the network is given (``voice_net.INPUTS``): the features alone, or also each band's level above
        its noise floor.
    feature_noise: The share of clips that get fresh noise at each pass, added to their features
        (:func:`add_noise`; 0: none).
    mixed_takes: How many pairs of :data:`RUN_TOGETHER` each espeak-ng voice says with each word at its own rate
        (:func:`run_together`), besides each pair once as plain text.
    """

    answer_takes: int = 16
    noises: int = 3000
    epochs: int = 14
    seed: int = 0
    voices: int = 0
    other_share: float = 0.6
    hard_takes: int = 3
    engines: bool = False
    engine_takes: int = 3
    width: int = 1
    inputs: str = "mel"
    feature_noise: float = 0.0
    mixed_takes: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.feature_noise <= 1:
            raise ConfigError(f"feature_noise must be in [0, 1], got {self.feature_noise}")
        if self.mixed_takes < 0:
            raise ConfigError(f"mixed_takes must be 0 or more, got {self.mixed_takes}")
        if not 1 <= self.width <= 8:
            raise ConfigError(f"width must be in [1, 8], got {self.width}")
        if self.inputs not in INPUTS:
            raise ConfigError(f"inputs must be one of {', '.join(INPUTS)}, got {self.inputs!r}")


def augment(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One clip as a microphone in a room might hear it (int16 in, int16 out)."""
    from scipy.signal import fftconvolve, lfilter, resample_poly

    y = x.astype(np.float64)
    if rng.random() < 0.5:  # a little faster or slower (and higher or lower)
        factor = int(rng.integers(92, 109))
        y = resample_poly(y, 100, factor)
    if rng.random() < 0.5:  # a tilted spectrum: a cheap or muffled microphone
        a = float(rng.uniform(-0.9, 0.9))
        y = lfilter([1.0, -a], [1.0], y) if a > 0 else lfilter([1.0 + a], [1.0, a], y)
    if rng.random() < 0.3:  # a room's reverberation
        rt60 = float(rng.uniform(0.1, 0.6))
        t = np.arange(int(rt60 * voice.RATE)) / voice.RATE
        ir = rng.standard_normal(len(t)) * np.exp(-6.9 * t / rt60)
        ir[0] = 1.0 / float(rng.uniform(0.3, 1.0))
        y = fftconvolve(y, ir / np.abs(ir).sum() * 3)[: len(y) + len(t) // 2]
    peak = np.abs(y).max() or 1.0
    y = y / peak * 32767 * 10 ** (float(rng.uniform(-30, -1)) / 20)
    lead, tail = np.zeros(int(rng.integers(1600, 8000))), np.zeros(int(rng.integers(1600, 8000)))
    y = np.concatenate([lead, y, tail])
    clip = np.clip(np.round(y), -32768, 32767).astype(np.int16)
    snr = (None, 30.0, 20.0, 10.0, 5.0, 0.0)[int(rng.integers(6))]
    floor = rng.standard_normal(len(clip)) * float(rng.uniform(2, 30))  # every microphone hisses a little
    if snr is not None:
        kind = voice_samples.NOISES[int(rng.integers(len(voice_samples.NOISES) - 1))]
        clip = voice_samples.mix(clip, kind, snr, rng)
    return np.clip(clip + floor, -32768, 32767).astype(np.int16)


def utterance(x: np.ndarray) -> np.ndarray | None:
    """The one utterance the voice detector finds in a clip, or None (none, or several)."""
    finder = voice.Utterances()
    found = [*finder.feed(x), *finder.end()]
    return found[0] if len(found) == 1 else None


def build_set(
    voices: list[str], settings: TrainSettings, rng: np.random.Generator, noises: int
) -> tuple[np.ndarray, np.ndarray]:
    """Features (n, 40, 120) and labels (index of :data:`CLASSES`) for these voices and ``noises`` noise clips."""
    xs: list[np.ndarray] = []
    ys: list[int] = []

    def add(audio: np.ndarray, label: int) -> None:
        found = utterance(augment(audio, rng))
        if found is not None and len(found) / voice.RATE <= voice.VoiceSettings.max_seconds:
            xs.append(features(found))
            ys.append(label)

    for v in voices:
        wanted: list[tuple[str, int]] = []
        for label, texts, takes in ((0, YES_TEXTS, settings.answer_takes), (1, NO_TEXTS, settings.answer_takes)):
            wanted += [(texts[int(rng.integers(len(texts)))], label) for _ in range(takes)]
        wanted += [(text, 2) for text in TRAIN_OTHER if rng.random() < settings.other_share]
        wanted += [(text, 2) for text in HARD * settings.hard_takes]
        for audio, (_, label) in zip(_spoken([text for text, _ in wanted], v, rng), wanted, strict=True):
            add(audio, label)
        if ":" not in v:
            for _ in range(settings.mixed_takes):
                first, second = RUN_TOGETHER[int(rng.integers(len(RUN_TOGETHER)))]
                add(run_together(first, second, v, rng), 2)
    for _ in range(noises):
        kind = voice_samples.NOISES[int(rng.integers(len(voice_samples.NOISES)))]
        clip = voice_samples.noise(kind, float(rng.uniform(0.3, 1.5)), rng, float(rng.uniform(-45, -10)))
        found = utterance(clip)
        if found is not None:
            xs.append(features(found[: int(voice.VoiceSettings.max_seconds * voice.RATE)]))
            ys.append(3)
    return np.stack(xs), np.asarray(ys, dtype=np.int64)


def run_together(first: str, second: str, v: str, rng: np.random.Generator) -> np.ndarray:
    """``first`` run into ``second`` by espeak-ng's voice ``v``, each word at its own rate (SSML): half the time
    the no quick (125 to 250 %) and the yes slow (50 to 100 %), which leaves no pause between them (the hostile
    review of 2026-12-22), else both at 60 to 200 %."""
    if rng.random() < 0.5:
        quick, slow = int(rng.integers(125, 251)), int(rng.integers(50, 101))
        rates = (slow, quick) if first == voice.YES else (quick, slow)
    else:
        rates = (int(rng.integers(60, 201)), int(rng.integers(60, 201)))
    ssml = voice_samples.two_words(first, second, rates)
    return voice_samples.espeak(ssml, v, int(rng.integers(120, 231)), int(rng.integers(10, 91)), ssml=True)


def _spoken(texts: list[str], v: str, rng: np.random.Generator) -> list[np.ndarray]:
    """Each text said by voice ``v`` at a random speed and pitch."""
    if v.startswith("mbrola:"):  # espeak-ng's prosody on recorded diphones: its pitch can move as far as espeak's
        items = [(t, float(rng.uniform(0.67, 1.6)), float(rng.uniform(0.4, 1.6))) for t in texts]
    elif ":" in v:  # another synthesiser: longer or shorter, a little higher or lower (resampled)
        items = [(t, float(rng.uniform(0.73, 1.45)), float(rng.uniform(0.9, 1.1))) for t in texts]
    else:
        return [voice_samples.espeak(t, v, int(rng.integers(100, 241)), int(rng.integers(10, 91))) for t in texts]
    return voice_samples.synthesise_many(items, v)


def _network(width: int = 1, channels: int = 1):
    import torch
    from torch import nn

    c1, c2, c3 = 16 * width, 32 * width, 64 * width

    def block(cin: int, cout: int) -> nn.Sequential:
        return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU())

    class Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.body = nn.Sequential(
                block(channels, c1), nn.MaxPool2d(2), block(c1, c2), nn.MaxPool2d(2), block(c2, c3), nn.MaxPool2d(2),
                block(c3, c3),
            )  # fmt: skip
            self.head = nn.Linear(2 * c3, len(CLASSES))

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            h = self.body(x)
            pooled = torch.cat([h.mean(dim=(2, 3)), h.amax(dim=(2, 3))], dim=1)
            return self.head(pooled)

    return Net()


NOISE_SNRS = (-5.0, 10.0)
"""The signal-to-noise ratios (dB) of the noise :func:`add_noise` adds at each pass: uniform between these.
Added to the features, noise is milder than mixed into the samples at the same ratio: for the shipped
classifier, the mean p of the right answer for 24 words of the held voices (yes and no) was 0.77 with features
noised at 0 dB, 0.80 with samples mixed at 5 dB (0.91 and 0.88 at 10 dB)."""


NOISE_MARGIN = 20
"""Frames of noise alone :func:`add_noise` may add on each side of an utterance (0.2 s)."""


def noise_bank(
    rng: np.random.Generator, per_kind: int = 30, kinds: tuple[str, ...] = voice_samples.NOISES[:-1]
) -> np.ndarray:
    """Noises of each of ``kinds`` (every kind of ``voice_samples.NOISES`` but silence), as mel band powers
    (n, 168 frames, 40), each scaled so that added to the mel powers of an utterance whose mean power (over its
    frames, summed over bands) is 1 it gives what mixing the noise into the word's samples at 0 dB SNR gives. The
    scale is measured on a word of a tuning voice for each noise: its spectrum differs from the noise's,
    pre-emphasis weighs them differently, and the detector's cut holds silence around the word that the word's RMS
    does not."""
    tune = voice_samples.voices("tune")
    profiles = []
    for kind in kinds:
        for _ in range(per_kind):
            text = ("yes", "no", "hello", "later", "guess")[int(rng.integers(5))]
            word = voice_samples.espeak(text, tune[int(rng.integers(len(tune)))], int(rng.integers(100, 241)),
                                        int(rng.integers(10, 91)))  # fmt: skip
            level = 20 * np.log10(max(float(np.sqrt(np.mean(word.astype(np.float64) ** 2))), 1e-9) / 32768)
            noise = voice_samples.noise(kind, 1.7, rng, level)
            found = utterance(np.concatenate([np.zeros(4000, np.int16), word, np.zeros(4000, np.int16)]))
            if found is not None:  # the utterance as the detector cuts it: what add_noise measures
                profiles.append(mel_power(noise)[:170] / mel_power(found).sum(axis=1).mean())
    return np.stack(profiles)


def add_noise(f: np.ndarray, bank: np.ndarray, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """Features ``f`` (40, 160) of one utterance with a noise of ``bank`` (:func:`noise_bank`) under it at
    ``snr_db``: its power added to the utterance's in each mel band and frame, then the features made again
    (in dB below the loudest, floored at 80 dB). The detector cuts noisy speech longer (about 0.15 s more on
    each side for white noise at 0 to 10 dB): up to :data:`NOISE_MARGIN` frames of the window on each side of the
    utterance are added to it, noise alone; the rest of the window stays silence."""
    speech = ~(f == -1.0).all(axis=0)
    if not speech.any():
        return f
    first, last = np.flatnonzero(speech)[[0, -1]]
    level = (10.0 ** (f[:, first : last + 1].astype(np.float64) * FLOOR_DB / 10)).sum(axis=0).mean()
    margin = min(int(rng.integers(0, NOISE_MARGIN + 1)), int(first), FRAMES - 1 - int(last))
    speech[first - margin : last + margin + 1] = True
    n = int(speech.sum())
    power = 10.0 ** (f[:, speech].astype(np.float64) * FLOOR_DB / 10)  # relative to the loudest
    profile = bank[int(rng.integers(len(bank)))]
    at = int(rng.integers(0, len(profile) - n + 1))
    power = power + profile[at : at + n].T * level * 10 ** (-snr_db / 10)
    db = 10 * np.log10(power)
    out = f.copy()
    out[:, speech] = np.clip(db - db.max(), -FLOOR_DB, 0.0) / FLOOR_DB
    return out


def _spec_augment(x, rng: np.random.Generator, bank: np.ndarray | None = None, noised: float = 0.0):
    import torch

    x = x.clone()
    bands = torch.arange(N_MELS, dtype=torch.float32)
    for i in range(len(x)):
        if bank is not None and rng.random() < noised:  # fresh noise at each pass (the first channel: the features)
            snr = float(rng.uniform(*NOISE_SNRS))
            x[i, 0] = torch.from_numpy(add_noise(x[i, 0].numpy(), bank, snr, rng).astype(np.float32))
            if x.shape[1] == 2:
                x[i, 1] = torch.from_numpy(above_floor(x[i, 0].numpy()))
        # A longer or shorter vocal tract (VTLP): the mel bands stretched by up to 12 %, so that the network
        # does not learn a few speakers' formants
        where = (bands * float(rng.uniform(0.88, 1.12))).clamp(0, N_MELS - 1)
        low = where.floor().long()
        high = (low + 1).clamp(max=N_MELS - 1)
        share = (where - low)[:, None]
        x[i] = x[i][:, low] * (1 - share) + x[i][:, high] * share
        f0, t0 = int(rng.integers(0, N_MELS - 6)), int(rng.integers(0, FRAMES - 12))
        x[i, :, f0 : f0 + int(rng.integers(0, 6)), :] = -1.0
        x[i, :, :, t0 : t0 + int(rng.integers(0, 12))] = -1.0
    return x


def train(
    out: str | Path,
    settings: TrainSettings | None = None,
    progress: Callable[[str], None] = print,
    cache: str | Path | None = None,
) -> dict[str, object]:
    """Build the set, train, choose the thresholds, export ``out`` (ONNX). Returns the metadata written.
    ``cache``: a file (``.npz``) the set is kept in, and read from when it exists (for another training of the
    same set: change of settings other than ``epochs`` and ``width`` needs a new one)."""
    import onnx
    import torch
    from torch import nn

    settings = settings or TrainSettings()
    if voice_samples.shutil.which("espeak-ng") is None:
        raise ConfigError("espeak-ng is not installed (apt-get install espeak-ng)")
    torch.manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    tune = voice_samples.voices("tune")[: settings.voices or None]
    held = tune[3::4]  # as voice_samples.voices("held")
    fit = [v for v in tune if v not in held]
    started = time.monotonic()
    if cache is not None and Path(cache).is_file():
        with np.load(cache) as saved:
            x_fit, y_fit, x_held, y_held = (saved[k] for k in ("x_fit", "y_fit", "x_held", "y_held"))
        progress(f"set: read from {cache}")
    else:
        x_fit, y_fit = build_set(fit, settings, rng, settings.noises)
        x_held, y_held = build_set(held, settings, rng, settings.noises // 3)
        if cache is not None:
            np.savez_compressed(cache, x_fit=x_fit, y_fit=y_fit, x_held=x_held, y_held=y_held)
    threshold = voice_samples.engines_available("threshold") if settings.engines else []
    engines = [v for v in voice_samples.engines_available("train") if v not in threshold] if settings.engines else []
    extra = None if cache is None else Path(cache).with_name(f"{Path(cache).stem}-engines{settings.engine_takes}.npz")
    if engines:  # the other synthesisers' voices, each several times (they have no variants); cached apart
        saved = dict(np.load(extra)) if extra is not None and extra.is_file() else {}
        for chosen, name in ((engines, "fit"), (threshold, "held")):
            if f"x_{name}" in saved:
                x_more, y_more = saved[f"x_{name}"], saved[f"y_{name}"]
            else:
                x_more, y_more = build_set(chosen * settings.engine_takes, replace(settings, other_share=1.0), rng, 0)
                saved[f"x_{name}"], saved[f"y_{name}"] = x_more, y_more
            if name == "fit":
                x_fit, y_fit = np.concatenate([x_fit, x_more]), np.concatenate([y_fit, y_more])
            else:
                x_held, y_held = np.concatenate([x_held, x_more]), np.concatenate([y_held, y_more])
            progress(f"and {len(y_more)} clips of {', '.join(chosen)} ({name}), {time.monotonic() - started:.0f} s")
        if extra is not None and not extra.is_file():
            np.savez_compressed(extra, **saved)
    progress(f"set: {len(y_fit)} clips from {len(fit)} voices, {len(y_held)} from {len(held)} held-out voices "
             f"({np.bincount(y_fit, minlength=4).tolist()} / {np.bincount(y_held, minlength=4).tolist()} "
             f"yes/no/other/noise), {time.monotonic() - started:.0f} s")  # fmt: skip
    channels = 1 if settings.inputs == "mel" else 2
    model = _network(settings.width, channels)
    weights = torch.tensor(len(y_fit) / (4 * np.maximum(np.bincount(y_fit, minlength=4), 1)), dtype=torch.float32)
    loss_fn = nn.CrossEntropyLoss(weight=weights, label_smoothing=0.05)
    optimizer = torch.optim.AdamW(model.parameters(), lr=2e-3, weight_decay=1e-3)
    steps = settings.epochs * int(np.ceil(len(y_fit) / 64))
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimizer, max_lr=2e-3, total_steps=steps)
    x_fit, x_held = model_input(x_fit, settings.inputs), model_input(x_held, settings.inputs)
    xt, yt = torch.from_numpy(x_fit), torch.from_numpy(y_fit)
    bank = noise_bank(np.random.default_rng(settings.seed + 1)) if settings.feature_noise > 0 else None
    for epoch in range(settings.epochs):
        model.train()
        order = torch.from_numpy(rng.permutation(len(yt)))
        total = 0.0
        for i in range(0, len(order), 64):
            batch = order[i : i + 64]
            loss = loss_fn(model(_spec_augment(xt[batch], rng, bank, settings.feature_noise)), yt[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
            total += float(loss.detach()) * len(batch)
        p_held = _probabilities(model, x_held)
        accuracy = float(np.mean(p_held.argmax(1) == y_held))
        progress(f"epoch {epoch + 1}: loss {total / len(yt):.3f}, held-out accuracy {accuracy:.3f}")
    p_held = _probabilities(model, x_held)
    yes_threshold, yes_recall, yes_fa = _threshold(p_held[:, 0], y_held == 0, TARGET_FALSE_ACCEPT["yes"])
    no_threshold, no_recall, no_fa = _threshold(p_held[:, 1], y_held == 1, TARGET_FALSE_ACCEPT["no"])
    info: dict[str, object] = {
        "format": "hredm.yesno-model",
        "classes": list(CLASSES),
        "yes_threshold": yes_threshold,
        "no_threshold": no_threshold,
        "inputs": settings.inputs,
        "held_out": {"voices": len(held) + len(threshold), "clips": len(y_held), "yes_recall": yes_recall,
                     "yes_false_accept": yes_fa, "no_recall": no_recall, "no_false_accept": no_fa},
        "trained_on": {"voices": len(fit), "clips": len(y_fit), "engine": "espeak-ng", "half": "tune",
                       "other_voices": engines, "threshold_voices": threshold},
        "settings": {"answer_takes": settings.answer_takes, "hard_takes": settings.hard_takes,
                     "noises": settings.noises, "epochs": settings.epochs, "seed": settings.seed,
                     "engines": settings.engines, "engine_takes": settings.engine_takes, "width": settings.width,
                     "inputs": settings.inputs, "feature_noise": settings.feature_noise,
                     "mixed_takes": settings.mixed_takes},
    }  # fmt: skip
    progress(f"thresholds: yes {yes_threshold:.3f} (held-out recall {yes_recall:.3f}, false accept {yes_fa:.4f}), "
             f"no {no_threshold:.3f} (recall {no_recall:.3f})")  # fmt: skip
    model.eval()
    example = torch.zeros(1, channels, N_MELS, FRAMES)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "yesno.onnx"
        torch.onnx.export(model, (example,), str(path), input_names=["features"], output_names=["logits"], dynamo=False)
        proto = onnx.load(str(path))
    _set_info(proto, info)
    atomic_write_bytes(out, proto.SerializeToString())
    return info


def _set_info(proto, info: dict[str, object]) -> None:
    """Make ``info`` the model's hredm metadata (what :class:`voice_net.WordNet` reads), in place of any before."""
    keep = [(p.key, p.value) for p in proto.metadata_props if p.key != "hredm_yesno"]
    del proto.metadata_props[:]
    for key, value in [*keep, ("hredm_yesno", json.dumps(info))]:
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value


def _probabilities(model, x: np.ndarray) -> np.ndarray:
    import torch

    model.eval()
    with torch.no_grad():
        logits = torch.cat([model(torch.from_numpy(x[i : i + 256])) for i in range(0, len(x), 256)])
    return torch.softmax(logits, 1).numpy()


def _threshold(p: np.ndarray, positive: np.ndarray, target: float) -> tuple[float, float, float]:
    """The lowest threshold (≥ 0.5) whose false accept among the negatives is at most the target; its recall and
    false accept."""
    negatives = np.sort(p[~positive])[::-1]
    allowed = int(np.floor(target * len(negatives)))
    threshold = max(0.5, float(negatives[allowed]) + 1e-6 if allowed < len(negatives) else 0.5)
    recall = float(np.mean(p[positive] >= threshold)) if positive.any() else 0.0
    return round(threshold, 6), recall, float(np.mean(p[~positive] >= threshold))


def held_out_clips(cache: str | Path, engine_takes: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The clips a training with ``cache`` chose its thresholds on: features (n, 40, 160) and labels (the
    held-out tuning voices of ``cache``, and the other synthesisers' threshold voices cached beside it).

    Raises:
        DataFileError: If either file is missing or not a set of ours.
    """
    cache = Path(cache)
    extra = cache.with_name(f"{cache.stem}-engines{engine_takes}.npz")
    xs, ys = [], []
    for path in (cache, extra):
        try:
            with np.load(path) as saved:
                xs.append(saved["x_held"])
                ys.append(saved["y_held"])
        except FileNotFoundError as exc:
            raise DataFileError(str(path), "no such set (hredm voice train --engines --cache writes it)") from exc
        except (KeyError, ValueError, OSError) as exc:
            raise DataFileError(str(path), f"not a set of hredm voice train ({exc})") from exc
        x, y = xs[-1], ys[-1]
        if x.ndim != 3 or x.shape[1:] != (N_MELS, FRAMES) or y.shape != (len(x),):
            raise DataFileError(str(path), f"held-out clips of shape {x.shape} and labels {y.shape}: not a set of ours")
        if not np.isfinite(x).all() or not np.isin(y, np.arange(len(CLASSES))).all():
            raise DataFileError(str(path), "held-out clips with values that are not finite, or unknown labels")
    x, y = np.concatenate(xs), np.concatenate(ys)
    for label, needed in (("yes", 50), ("no", 50)):
        positives = int(np.sum(y == CLASSES.index(label)))
        if positives < needed or len(y) - positives < 1 / TARGET_FALSE_ACCEPT[label]:
            raise DataFileError(str(cache), f"too few held-out clips to choose the {label} threshold on "
                                f"({positives} of {label}, {len(y) - positives} others)")  # fmt: skip
    return x, y


def ensemble(
    members: list[str | Path],
    out: str | Path,
    cache: str | Path,
    progress: Callable[[str], None] = print,
    engine_takes: int = 3,
) -> dict[str, object]:
    """One model from several: the mean of their probabilities, in one ONNX graph that :class:`voice_net.WordNet`
    loads as it loads one (it gives them what each takes, ``mel+floor``). The thresholds are chosen anew, as
    :func:`train` chooses them, on the held-out clips of ``cache`` (:func:`held_out_clips`): the members must
    have been trained on that set (``engine_takes`` as they were), and none on its held-out voices. Returns the
    metadata written; nothing is written when anything fails.

    Raises:
        DataFileError: If a member is not a model of ours, the set is missing or too small, or the merged model
            cannot run or gives probabilities that are not finite.
        ConfigError: For fewer than two members.
    """
    import onnx
    from onnx import TensorProto, compose, helper

    from hredm.voice.word_net import WordNet

    if len(members) < 2:
        raise ConfigError(f"an ensemble needs at least two models, got {len(members)}")
    nets = [WordNet(path) for path in members]  # each checked as the recogniser checks it
    x_held, y_held = held_out_clips(cache, engine_takes)
    graphs, nodes = [], []
    shape = [1, 2, N_MELS, FRAMES]
    slice_args = [
        helper.make_tensor(name, TensorProto.INT64, [1], [value])
        for name, value in (("first_channel", 0), ("one_channel", 1), ("channel_axis", 1))
    ]
    for k, (path, net) in enumerate(zip(members, nets, strict=True)):
        model = compose.add_prefix(onnx.load(str(path)), f"m{k}_")
        graph = model.graph
        if net.inputs == "mel":
            nodes.append(helper.make_node("Slice", ["features", "first_channel", "one_channel", "channel_axis"],
                                          [graph.input[0].name]))  # fmt: skip
        else:
            nodes.append(helper.make_node("Identity", ["features"], [graph.input[0].name]))
        nodes.extend(graph.node)
        nodes.append(helper.make_node("Softmax", [graph.output[0].name], [f"m{k}_p"], axis=1))
        graphs.append(graph)
    nodes.append(helper.make_node("Sum", [f"m{k}_p" for k in range(len(nets))], ["p_sum"]))
    scale = helper.make_tensor("one_over_n", TensorProto.FLOAT, [], [1.0 / len(nets)])
    nodes.append(helper.make_node("Mul", ["p_sum", "one_over_n"], ["p_mean"]))
    nodes.append(helper.make_node("Log", ["p_mean"], ["logits"]))
    initializers = [*slice_args, scale, *(i for g in graphs for i in g.initializer)]
    graph = helper.make_graph(
        nodes,
        "yesno_ensemble",
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, shape)],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, len(CLASSES)])],
        initializers,
    )
    first = onnx.load(str(members[0]))
    proto = helper.make_model(graph, opset_imports=first.opset_import, ir_version=first.ir_version)
    onnx.checker.check_model(proto)
    info: dict[str, object] = {"format": "hredm.yesno-model", "classes": list(CLASSES), "inputs": "mel+floor",
                               "yes_threshold": 0.5, "no_threshold": 0.5}  # fmt: skip
    _set_info(proto, info)
    with tempfile.TemporaryDirectory() as tmp:
        trial = Path(tmp) / "ensemble.onnx"
        trial.write_bytes(proto.SerializeToString())
        merged = WordNet(trial)
        try:
            p_held = np.stack([merged.probabilities(f) for f in x_held])
        except Exception as exc:  # onnxruntime's own untyped errors: members whose graphs do not go together
            raise DataFileError(str(members[0]), f"the models could not be run as one ({exc})") from exc
    if not np.isfinite(p_held).all():
        raise DataFileError(str(cache), "the merged model gives probabilities that are not finite on its clips")
    yes_threshold, yes_recall, yes_fa = _threshold(p_held[:, 0], y_held == 0, TARGET_FALSE_ACCEPT["yes"])
    no_threshold, no_recall, no_fa = _threshold(p_held[:, 1], y_held == 1, TARGET_FALSE_ACCEPT["no"])
    info.update(
        yes_threshold=yes_threshold,
        no_threshold=no_threshold,
        held_out={"clips": len(y_held), "yes_recall": yes_recall, "yes_false_accept": yes_fa,
                  "no_recall": no_recall, "no_false_accept": no_fa},
        members=[{"file": Path(path).name, "inputs": net.inputs, **{k: net.info[k] for k in ("settings", "trained_on")
                  if k in net.info}} for path, net in zip(members, nets, strict=True)],
    )  # fmt: skip
    progress(f"thresholds: yes {yes_threshold:.3f} (held-out recall {yes_recall:.3f}, false accept {yes_fa:.4f}), "
             f"no {no_threshold:.3f} (recall {no_recall:.3f})")  # fmt: skip
    _set_info(proto, info)
    atomic_write_bytes(out, proto.SerializeToString())
    return info


def with_thresholds(
    model: str | Path, out: str | Path, yes: float | None = None, no: float | None = None, why: str = ""
) -> dict[str, object]:
    """A copy of word model ``model`` at ``out`` with other thresholds (``None``: as they were), and ``why`` (how
    they were chosen) kept in its metadata beside the ones before. Returns the metadata written; nothing is
    written when anything fails.

    A lower yes threshold takes more yeses, and more words that are not yes: choose it on the voices thresholds
    are chosen on (``benchmarks/voice_judges.py --yes-threshold`` on a ``--half held`` run), and measure the test
    halves after.

    Raises:
        ConfigError: For a threshold outside (0.5, 1) (below 0.5 another class can be likelier than the one taken),
            or neither given.
        DataFileError: If ``model`` is not a model of ours.
    """
    import onnx

    from hredm.voice.word_net import WordNet

    if yes is None and no is None:
        raise ConfigError("give a yes threshold, a no threshold, or both")
    for name, value in (("yes", yes), ("no", no)):
        if value is not None and not 0.5 <= value < 1:
            raise ConfigError(f"the {name} threshold must be in [0.5, 1), got {value}")
    net = WordNet(model)  # checked as the recogniser checks it
    info = dict(net.info)
    before = {"yes": net.yes_threshold, "no": net.no_threshold}
    info["yes_threshold"] = before["yes"] if yes is None else float(yes)
    info["no_threshold"] = before["no"] if no is None else float(no)
    previous = info.get("thresholds_changed")
    info["thresholds_changed"] = [*(previous if isinstance(previous, list) else []), {"before": before, "why": why}]
    proto = onnx.load(str(model))
    _set_info(proto, info)
    atomic_write_bytes(out, proto.SerializeToString())
    return info
