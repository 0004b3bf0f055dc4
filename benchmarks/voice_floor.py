"""The lowest per-user yes threshold a voice check may adapt to (``voice/check.py``'s ``FLOOR``), measured on real
recordings: the lowest threshold at which real non-yes clips (no, other words, noise; clean and with background
noise at each ``--snr``) are taken for yes no more often than at the population's threshold.

Each clip goes through what the microphone goes through (``benchmarks/voice_consent.py``: half a second of
silence around it, noise under the clip and its padding), and is heard at every threshold of ``--thresholds``.

Run: .venv/bin/python benchmarks/voice_floor.py --data ../shared/data/speech_dev [--snr 20 10 5]
     [--thresholds 0.5 0.45 ...] [--seed S]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from hredm.voice.hearing import YesNoRecognizer, hear_samples
from voice_consent import interval, load_data, stream_of


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="folders yes/, no/, other/ and noise")
    parser.add_argument("--snr", type=float, nargs="+", default=[20.0, 10.0, 5.0], metavar="DB")
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.5, 0.45, 0.4, 0.35, 0.3, 0.25, 0.2])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    skipped: list[str] = []
    speech, noise, recordings, _ = load_data(args.data, skipped)
    recognizer = YesNoRecognizer()
    population = recognizer.population_yes_threshold
    thresholds = sorted({population, *args.thresholds}, reverse=True)
    hearers = {t: recognizer.at_threshold(t) for t in thresholds}
    false = {t: 0 for t in thresholds}
    yes = {t: 0 for t in thresholds}
    negatives = positives = 0
    for snr in (None, *args.snr):
        rng = np.random.default_rng(args.seed)
        for clip in speech + (noise if snr is None else []):
            stream = stream_of(clip, snr, recordings, rng)
            for t, hearer in hearers.items():
                said = "yes" in {h.answer for h in hear_samples(stream, hearer)}
                (yes if clip.folder == "yes" else false)[t] += said
            positives += clip.folder == "yes"
            negatives += clip.folder != "yes"
    print(f"{args.data}: clean and at {', '.join(f'{s:g}' for s in args.snr)} dB; {negatives} non-yes clips, "
          f"{positives} yes clips; skipped {len(skipped)}")  # fmt: skip
    for t in thresholds:
        mark = "  (the population's)" if t == population else ""
        print(f"  threshold {t:.2f}: false accept {interval(false[t], negatives)}, yes {interval(yes[t], positives)}"
              f"{mark}")  # fmt: skip
    floor = min(t for t in thresholds if t <= population and false[t] <= false[population]
                and all(false[u] <= false[population] for u in thresholds if t <= u <= population))  # fmt: skip
    print(f"lowest threshold whose false accepts are no more than the population's: {floor:.2f}")


if __name__ == "__main__":
    main()
