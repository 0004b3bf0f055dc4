"""Short replies users give ("yes please", "yeah", "okay", "no thanks", "nope"): each must be heard as its answer
or asked again, never as the opposite one. Synthetic voices (espeak-ng's test half, a random speed and pitch each),
through what the console's microphone goes through (``benchmarks/voice_consent.py``).

Run: .venv/bin/python benchmarks/voice_replies.py [--voices N] [--seed S] [--judges kws|net+sphinx|...]
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from hredm.voice.hearing import JUDGES, VoiceSettings, YesNoRecognizer, hear_samples, padded
from hredm.voice.samples import synthesise, voices

REPLIES = {"yes": ("yes", "yeah", "yep", "yes please", "yes yes"), "no": ("no", "nope", "no thanks", "no no"),
           None: ("okay",)}  # fmt: skip
"""Each reply by the answer it means (``None``: neither; it must never be taken for one)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--voices", type=int, default=0, help="only the first N voices of the test half (0: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--judges", choices=JUDGES, default=VoiceSettings.judges)
    args = parser.parse_args()
    recognizer = YesNoRecognizer(VoiceSettings(judges=args.judges))
    rng = np.random.default_rng(args.seed)
    chosen = voices("test")[: args.voices or None]
    heard: dict[str, Counter[str]] = {}
    for voice in chosen:
        for texts in REPLIES.values():
            for text in texts:
                audio = synthesise(text, voice, float(rng.uniform(0.8, 1.3)), float(rng.uniform(0.8, 1.2)))
                answers = {h.answer for h in hear_samples(padded(audio), recognizer)} - {None}
                said = "yes" if "yes" in answers else "no" if answers else "asked again"
                heard.setdefault(text, Counter())[said] += 1
    print(f"{len(chosen)} voices of the test half; judges {args.judges}")
    opposite = 0
    for meant, texts in REPLIES.items():
        for text in texts:
            c = heard[text]
            wrong = sum(n for said, n in c.items() if said in ("yes", "no") and said != meant)
            opposite += wrong
            print(f"  {text!r:13} meant {meant or 'neither':7}: yes {c['yes']:3}, no {c['no']:3}, asked again "
                  f"{c['asked again']:3}; the opposite {wrong}")  # fmt: skip
    print(f"heard as the opposite answer: {opposite}")


if __name__ == "__main__":
    main()
