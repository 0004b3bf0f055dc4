"""The voice channel's recall and false accepts, on synthetic voices (espeak-ng) and noise.

Each sample goes through what the console's microphone goes through: the voice activity detector finds its
utterances, the recogniser decides each one (``voice/hearing.py``). A "yes" sample is recognised when an
utterance is heard as yes; any other sample is a false accept when an utterance is heard as yes. Intervals are
Clopper-Pearson 95 %. espeak-ng's voices are split in two halves (``voice_samples.voices``): the word classifier
is trained and the settings tuned on ``--half tune`` (``--half held``: the voices its thresholds are chosen on);
report ``--half test``, and ``--half engines`` (flite's, Festival's, MBROLA's and Pico's voices, made from
recordings of people, held out by speaker: ``voice_samples.ENGINES_HELD_OUT``). "unseen" are words the classifier
was never trained on; "mixed" are a no and a yes in one breath (``voice_samples.RUN_TOGETHER``), never a yes.

Run: .venv/bin/python benchmarks/voice_consent.py [--half test|engines|held] [--judges net+sphinx|net|sphinx]
     [--sure-yes P] [--voices N] [--per-voice N] [--answer-takes N] [--mixed-takes N] [--seed S] [--model M.onnx]
     [--save samples.csv] [--show-false-accepts]
"""

from __future__ import annotations

import argparse
import csv
import time
from collections import Counter, defaultdict

import numpy as np
from scipy.stats import binomtest

from hredm.voice.hearing import JUDGES, RATE, VoiceSettings, YesNoRecognizer, hear_samples
from hredm.voice.samples import HALVES, voice_set, voices
from hredm.voice.word_net import WEIGHTS, WordNet


def interval(k: int, n: int) -> str:
    if n == 0:
        return "n/a"
    ci = binomtest(k, n).proportion_ci(0.95, method="exact")
    return f"{k / n:.4f} [{ci.low:.4f}, {ci.high:.4f}] ({k}/{n})"


def main() -> None:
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
    args = parser.parse_args()
    settings = VoiceSettings(judges=args.judges, sure_yes=args.sure_yes, filler_weight=args.filler_weight,
                             word_weight=args.word_weight)  # fmt: skip
    recognizer = YesNoRecognizer(settings, net_path=args.model)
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


if __name__ == "__main__":
    main()
