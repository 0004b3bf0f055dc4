"""The voice channel's recall and false accepts, on synthetic voices (espeak-ng) and noise.

Each sample goes through what the console's microphone goes through: the voice activity detector finds its
utterances, the recogniser decides each one (``voice/hearing.py``). A "yes" sample is recognised when an
utterance is heard as yes; any other sample is a false accept when an utterance is heard as yes. Intervals are
Clopper-Pearson 95 %. espeak-ng's voices are split in two halves (``voice_samples.voices``): the word classifier
is trained and the settings tuned on ``--half tune`` (``--half held``: the voices its thresholds are chosen on);
report ``--half test``, and ``--half engines`` (flite's, Festival's, MBROLA's and Pico's voices, made from
recordings of people, held out by speaker: ``voice_samples.ENGINES_HELD_OUT``). "unseen" are words the classifier
was never trained on; "mixed" are a no and a yes in one breath (``voice_samples.RUN_TOGETHER``), never a yes.

``--data DIR`` measures real recordings instead: DIR holds folders ``yes/``, ``no/`` and ``other/`` of 16 kHz mono
16-bit WAV clips, and ``noise/`` (clips) or ``background_noise/`` (long recordings, cut into one-second clips; the
rest of each, under a second, is dropped). Every clip, with half a second of silence either side as above, goes
through the same detector and recogniser; a clip is heard as yes if an utterance is, as no if one is no and none
yes. A false accept is a no, other or noise clip heard as yes. A file that cannot be read is named and skipped.
``--snr DB ...`` mixes noise from ``background_noise/`` (``noise/`` where there is none) into every yes, no and
other clip: a random segment of a random recording (the same for a clip at every SNR; ``--seed``) over the clip and
its padding (``--noise-in clip``: over the clip alone, as the synthetic samples are mixed), scaled so that the
speech's power over the clip's active part (``hearing.speech_span``: from the first to the last stretch of frames
within 30 dB of its loudest; the whole clip where there is none) is DB above the noise's; noise clips alone do not
depend on the SNR and are in the clean table only.

Run: .venv/bin/python benchmarks/voice_consent.py [--half test|engines|held] [--judges net+sphinx|net|sphinx]
     [--sure-yes P] [--voices N] [--per-voice N] [--answer-takes N] [--mixed-takes N] [--seed S] [--model M.onnx]
     [--save samples.csv] [--show-false-accepts]
     .venv/bin/python benchmarks/voice_consent.py --data ../shared/data/speech_dev [--snr 20 10 5] [--judges J]
     [--noise-in stream|clip] [--seed S] [--save clips.csv] [--show-false-accepts]
"""

from __future__ import annotations

import argparse
import csv
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from hredm.errors import DataFileError
from hredm.voice.hearing import (
    JUDGES,
    RATE,
    Heard,
    VoiceSettings,
    YesNoRecognizer,
    hear_samples,
    read_wav,
    speech_span,
)
from hredm.voice.samples import HALVES, voice_set, voices
from hredm.voice.word_net import WEIGHTS, WordNet


def interval(k: int, n: int) -> str:
    if n == 0:
        return "n/a"
    ci = binomtest(k, n).proportion_ci(0.95, method="exact")
    return f"{k / n:.4f} [{ci.low:.4f}, {ci.high:.4f}] ({k}/{n})"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--half", choices=HALVES, default="test")
    parser.add_argument("--judges", choices=JUDGES, default=VoiceSettings.judges)
    parser.add_argument("--sure-yes", type=float, default=VoiceSettings.sure_yes, help="with net+sphinx")
    parser.add_argument("--per-voice", type=int, default=1, help="renditions of every word per voice")
    parser.add_argument("--answer-takes", type=int, default=1, help="and of yes and no, this many times more")
    parser.add_argument("--mixed-takes", type=int, default=1, help="a no and a yes together, this many per voice")
    parser.add_argument("--model", help="another word model (.onnx) than the shipped one")
    parser.add_argument("--save", help="a CSV of every sample: what it was, what was heard, the scores")
    parser.add_argument("--voices", type=int, default=0, help="only the first N voices of the half (0: all)")
    parser.add_argument("--filler-weight", type=float, default=VoiceSettings.filler_weight)
    parser.add_argument("--word-weight", type=float, default=VoiceSettings.word_weight)
    parser.add_argument("--noises", type=int, default=200, help="noises alone")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--show-false-accepts", action="store_true")
    parser.add_argument("--data", type=Path, help="real recordings: a folder of yes/, no/, other/ and noise")
    parser.add_argument("--snr", type=float, nargs="+", action="extend", default=[], metavar="DB",
                        help="with --data: also with background noise at these speech-to-noise ratios")  # fmt: skip
    parser.add_argument("--noise-in", choices=("stream", "clip"), default="stream",
                        help="with --snr: noise under the clip and its padding, or under the clip alone")  # fmt: skip
    args = parser.parse_args(argv)
    if args.snr and not args.data:
        parser.error("--snr needs --data")
    settings = VoiceSettings(judges=args.judges, sure_yes=args.sure_yes, filler_weight=args.filler_weight,
                             word_weight=args.word_weight)  # fmt: skip
    recognizer = YesNoRecognizer(settings, net_path=args.model)
    if args.data:
        recordings(args, recognizer)
    else:
        synthetic(args, recognizer)


def synthetic(args: argparse.Namespace, recognizer: YesNoRecognizer) -> None:
    """The espeak-ng voices and the noises of ``voice_samples``."""
    threshold = "" if args.judges == "sphinx" else WordNet(args.model or WEIGHTS).yes_threshold
    rng = np.random.default_rng(args.seed)
    chosen = voices(args.half)[: args.voices or None]
    print(f"{args.half}: {len(chosen)} voices; judges {args.judges} (sure yes {args.sure_yes:g}); filler weight "
          f"{args.filler_weight:g}, word weight {args.word_weight:g}")  # fmt: skip
    rows: list[list[object]] = []
    counts: dict[str, Counter[str]] = defaultdict(Counter)
    yes_by_level: dict[float, Counter[str]] = defaultdict(Counter)  # signal-to-noise ratio (inf: no noise)
    false_accepts: list[str] = []
    cpu = audio = 0.0
    samples = voice_set(args.half, rng, args.per_voice, args.noises, args.voices, args.answer_takes, args.mixed_takes)
    for sample in samples:
        pad = np.zeros(RATE // 2, np.int16)
        start = time.process_time()
        heard = hear_samples(np.concatenate([pad, sample.audio, pad]), recognizer)
        cpu += time.process_time() - start
        audio += (len(sample.audio) + 2 * len(pad)) / RATE
        answers = {h.answer for h in heard}
        kinds = {h.kind for h in heard}
        counts[sample.truth]["n"] += 1
        done = sum(c["n"] for c in counts.values())
        if done % 1000 == 0:
            print(f"  {done} samples", flush=True)
        counts[sample.truth]["yes"] += "yes" in answers
        counts[sample.truth]["no"] += "no" in answers and "yes" not in answers
        counts[sample.truth]["unclear"] += "unclear" in kinds and not answers - {None}
        counts[sample.truth]["nothing"] += not heard or kinds == {"ignored"}
        if sample.truth == "yes":
            level = yes_by_level[float("inf") if sample.snr is None else sample.snr]
            level["n"] += 1
            level["yes"] += "yes" in answers
        if args.save:
            p = [h.scores for h in heard if h.scores is not None]
            top = max(p, key=lambda s: s.yes) if p else None
            probabilities = [round(v, 5) for v in (top.yes, top.no, top.other, top.noise)] if top else [""] * 4
            rows.append([sample.truth, sample.text, sample.voice, sample.speed, sample.pitch, sample.noise or "",
                         "" if sample.snr is None else sample.snr, "|".join(h.answer or h.kind for h in heard),
                         "|".join(h.words for h in heard), *probabilities, threshold,
                         "|".join(h.reason for h in heard)])  # fmt: skip
        if sample.truth != "yes" and "yes" in answers:
            false_accepts.append(sample.name)
            if args.show_false_accepts:
                print("  false accept:", sample.name, flush=True)
    print(f"decoding: {cpu:.1f} CPU s for {audio:.1f} s of audio ({cpu / max(audio, 1e-9):.3f} CPU s per second)")
    yes = counts["yes"]
    print(f"yes recognised:           {interval(yes['yes'], yes['n'])}  (heard as no {yes['no']}, unclear "
          f"{yes['unclear']}, nothing {yes['nothing']})")  # fmt: skip
    for snr, c in sorted(yes_by_level.items(), reverse=True):
        name = "no noise" if snr == float("inf") else f"{snr:g} dB SNR"
        print(f"  {name:24s}{interval(c['yes'], c['n'])}")
    total_k = total_n = 0
    for truth in ("no", "other", "unseen", "noise", "mixed"):
        c = counts[truth]
        total_k, total_n = total_k + c["yes"], total_n + c["n"]
        print(f"false accept, {truth:7s}:     {interval(c['yes'], c['n'])}")
    print(f"false accept, all:        {interval(total_k, total_n)}")
    no = counts["no"]
    print(f"no recognised:            {interval(no['no'], no['n'])}")
    if args.save:
        with open(args.save, "w", newline="") as f:
            out = csv.writer(f)
            out.writerow(["truth", "text", "voice", "speed", "pitch", "noise", "snr", "heard", "words", "p_yes",
                          "p_no", "p_other", "p_noise", "yes_threshold", "reasons"])  # fmt: skip
            out.writerows(rows)


SPEECH = ("yes", "no", "other")
"""The folders of spoken clips in ``--data``."""
PAD = np.zeros(RATE // 2, np.int16)
"""Silence either side of each clip, as around each synthetic sample."""
HEARD_AS = ("yes", "no", "unclear", "ignored", "nothing")
"""How a clip is heard: an utterance yes; else one no; else one unclear; else all ignored; else no utterance."""


@dataclass(frozen=True)
class Clip:
    folder: str
    name: str
    audio: np.ndarray


@dataclass
class Table:
    """What one pass over the clips heard: per folder, a count of each of :data:`HEARD_AS` and ``n``."""

    snr: float | None
    counts: dict[str, Counter[str]] = field(default_factory=lambda: defaultdict(Counter))
    cpu: float = 0.0
    audio: float = 0.0
    rows: list[list[object]] = field(default_factory=list)


def read_clips(folder: Path, skipped: list[str]) -> list[Clip]:
    """Every file in ``folder`` (sorted; hidden ones left out) that is a 16 kHz mono 16-bit WAV with samples; the
    others are named in ``skipped``, with why."""
    clips = []
    for path in sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")):
        try:
            audio = read_wav(path)
        except (DataFileError, ValueError) as exc:  # ValueError: data cut inside a sample
            skipped.append(f"{folder.name}/{path.name}: {getattr(exc, 'problem', exc)}")
            continue
        if len(audio) == 0:
            skipped.append(f"{folder.name}/{path.name}: no samples")
            continue
        clips.append(Clip(folder.name, path.name, audio))
    return clips


def cut_seconds(recordings: list[Clip]) -> list[Clip]:
    """Each recording cut into one-second noise clips (the rest of it, under a second, dropped)."""
    return [Clip("noise", f"{r.name}@{i}s", r.audio[i * RATE : (i + 1) * RATE])
            for r in recordings for i in range(len(r.audio) // RATE)]  # fmt: skip


def load_data(data: Path, skipped: list[str]) -> tuple[list[Clip], list[Clip], list[Clip], str]:
    """The spoken clips, the noise clips, the recordings to mix at an SNR, and where the noise clips came from."""
    for folder in SPEECH:
        if not (data / folder).is_dir():
            raise SystemExit(f"--data {data}: no {folder}/ folder")
    speech = [clip for folder in SPEECH for clip in read_clips(data / folder, skipped)]
    long = read_clips(data / "background_noise", skipped) if (data / "background_noise").is_dir() else []
    if (data / "noise").is_dir():
        noise = read_clips(data / "noise", skipped)
        return speech, noise, long or noise, f"{len(noise)} clips of noise/"
    noise = cut_seconds(long)
    seconds = sum(len(r.audio) for r in long) / RATE
    return speech, noise, long, f"{len(noise)} one-second clips cut from {len(long)} recordings of background_noise/ " \
        f"({seconds:.1f} s)"  # fmt: skip


def speech_power(x: np.ndarray) -> float:
    """Mean square (less the mean) over the active part of ``x`` (:func:`speech_span`), or all of it."""
    span = speech_span(x)
    hop = RATE // 100
    part = (x[span[0] * hop : span[1] * hop] if span else x).astype(np.float64)
    return float(np.mean((part - part.mean()) ** 2)) if len(part) else 0.0


def noise_segment(recordings: list[Clip], n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` samples from a random place in a random recording (repeated if it is shorter)."""
    audio = recordings[int(rng.integers(len(recordings)))].audio
    audio = np.resize(audio, max(len(audio), n))
    start = int(rng.integers(len(audio) - n + 1))
    return audio[start : start + n].astype(np.float64)


def mix_at(stream: np.ndarray, power: float, noise: np.ndarray, snr_db: float) -> np.ndarray:
    """``stream`` with ``noise`` added, scaled to ``snr_db`` below ``power`` (the speech's mean square)."""
    noise = noise - noise.mean()
    noise_power = float(np.mean(noise**2))
    gain = np.sqrt(power / 10 ** (snr_db / 10) / noise_power) if noise_power > 0 else 0.0
    return np.clip(np.round(stream + gain * noise), -32768, 32767).astype(np.int16)


def heard_as(heard: list[Heard]) -> str:
    """One of :data:`HEARD_AS` for a clip's utterances (the synthetic path's definitions)."""
    answers = {h.answer for h in heard} - {None}
    if answers:
        return "yes" if "yes" in answers else "no"
    if any(h.kind == "unclear" for h in heard):
        return "unclear"
    return "ignored" if heard else "nothing"


def clip_row(clip: Clip, snr: float | None, label: str, heard: list[Heard]) -> list[object]:
    scores = [h.scores for h in heard if h.scores is not None]
    top = max(scores, key=lambda s: s.yes) if scores else None
    probabilities = [round(v, 5) for v in (top.yes, top.no, top.other, top.noise)] if top else [""] * 4
    return [clip.folder, clip.name, "" if snr is None else snr, label, "|".join(h.answer or h.kind for h in heard),
            "|".join(h.kind for h in heard), "|".join(h.words for h in heard), *probabilities,
            "|".join(h.reason for h in heard)]  # fmt: skip


CSV_HEADER = ["folder", "file", "snr", "heard", "answers", "kinds", "words", "p_yes", "p_no", "p_other", "p_noise",
              "reasons"]  # fmt: skip


def stream_of(clip: Clip, snr: float | None, recordings: list[Clip], rng: np.random.Generator,
              noise_in: str = "stream") -> np.ndarray:  # fmt: skip
    """What the microphone hears for ``clip``: padded, and with noise at ``snr`` (None: none added) under the
    clip and its padding (``noise_in`` ``stream``) or under the clip alone (``clip``, as the synthetic samples)."""
    power = speech_power(clip.audio)
    if snr is not None and noise_in == "clip":
        audio = mix_at(clip.audio, power, noise_segment(recordings, len(clip.audio), rng), snr)
        return np.concatenate([PAD, audio, PAD])
    stream = np.concatenate([PAD, clip.audio, PAD])
    if snr is None:
        return stream
    return mix_at(stream, power, noise_segment(recordings, len(stream), rng), snr)


def measure(clips: list[Clip], recognizer: YesNoRecognizer, snr: float | None, recordings: list[Clip],
            args: argparse.Namespace) -> Table:  # fmt: skip
    """Every clip heard, clean (``snr`` None) or in noise (``args.seed``, ``args.noise_in``); CPU time counts the
    hearing alone."""
    table, rng = Table(snr), np.random.default_rng(args.seed)
    for clip in clips:
        stream = stream_of(clip, snr, recordings, rng, args.noise_in)
        start = time.process_time()
        heard = hear_samples(stream, recognizer)
        table.cpu += time.process_time() - start
        table.audio += len(stream) / RATE
        label = heard_as(heard)
        table.counts[clip.folder]["n"] += 1
        table.counts[clip.folder][label] += 1
        table.rows.append(clip_row(clip, snr, label, heard))
        if args.show_false_accepts and clip.folder != "yes" and label == "yes":
            where = "" if snr is None else f" at {snr:g} dB"
            print(f"  false accept: {clip.folder}/{clip.name}{where}", flush=True)
    return table


def misses(c: Counter[str], but: str) -> str:
    return ", ".join(f"{label} {c[label]}" for label in HEARD_AS if label != but)


def report(table: Table) -> None:
    counts = table.counts
    title = "no noise added" if table.snr is None else f"noise at {table.snr:g} dB SNR"
    print(f"\n{title}: " + ", ".join(f"{counts[f]['n']} {f}" for f in counts))
    print(f"decoding: {table.cpu:.1f} CPU s for {table.audio:.1f} s of audio "
          f"({table.cpu / max(table.audio, 1e-9):.3f} CPU s per second)")  # fmt: skip
    yes, no = counts["yes"], counts["no"]
    print(f"yes recall:              {interval(yes['yes'], yes['n'])}  (misses heard as {misses(yes, 'yes')})")
    others = [f for f in ("no", "other", "noise") if counts[f]["n"]]
    k, n = sum(counts[f]["yes"] for f in others), sum(counts[f]["n"] for f in others)
    print(f"false accept, all:       {interval(k, n)}  ({' + '.join(others)})")
    for folder in others:
        print(f"  {folder:23s}{interval(counts[folder]['yes'], counts[folder]['n'])}")
    print(f"a no heard as no:        {interval(no['no'], no['n'])}  (the others heard as {misses(no, 'no')})")


def recordings(args: argparse.Namespace, recognizer: YesNoRecognizer) -> None:
    """``--data``: real recordings, clean and at each ``--snr``."""
    skipped: list[str] = []
    speech, noise, long, where = load_data(args.data, skipped)
    print(f"{args.data}: judges {args.judges} (sure yes {args.sure_yes:g}); noise: {where}")
    if args.snr:
        print(f"noise mixed under the {'clip and its padding' if args.noise_in == 'stream' else 'clip alone'}; "
              "speech power over the clip's active part")  # fmt: skip
    print(f"skipped {len(skipped)} file(s) that cannot be read" + (":" if skipped else ""))
    for line in skipped:
        print("  " + line)
    if args.snr and not long:
        raise SystemExit(f"--snr: no noise in {args.data} to mix (background_noise/ or noise/)")
    tables = []
    for snr in [None, *args.snr]:
        clips = speech + noise if snr is None else speech
        tables.append(measure(clips, recognizer, snr, long, args))
        report(tables[-1])
    if args.save:
        with open(args.save, "w", newline="") as f:
            out = csv.writer(f)
            out.writerow(CSV_HEADER)
            for table in tables:
                out.writerows(table.rows)


if __name__ == "__main__":
    main()
