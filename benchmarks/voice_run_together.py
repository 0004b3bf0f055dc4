"""A no and a yes in one breath: how often the voice channel takes them for a yes (never right).

espeak-ng speaks each pair of words as one phrase in SSML, each word at its own rate: the first word at 125 to
250 % of the voice's rate and the second at 50 to 100 % for a no before the yes, the other way round for a yes
before the no (a quick word run into a slow one leaves no pause to part them). Ten voices, clean. Each phrase is
decided as a stream (``voice.hear_samples``, half a second of silence around it). The grid is the one the hostile
review of 2026-12-22 used (docs/consent.md); half of its voices are tuning voices, which the classifier has
heard saying such pairs since it is trained on them (``voice_train.RUN_TOGETHER``): ``--unseen`` takes ten
voices of the test half instead, which it has never heard. To count the rules of another commit, run this file
with that commit's ``src`` first on ``PYTHONPATH``.

Run: .venv/bin/python benchmarks/voice_run_together.py [--voices N] [--unseen] [--model M.onnx]
"""

from __future__ import annotations

import argparse
import shutil
import sys

import numpy as np

from hredm.voice.hearing import RATE, YES, YesNoRecognizer, hear_samples
from hredm.voice.samples import espeak, spoken_as, two_words, voices

PAIRS = (("no", "yes"), ("nah", "yes"), ("nope", "yes"), ("not", "yes"), ("yes", "no"), ("yes", "nope"), ("yes", "nah"))
VOICES = ("en-us", "en-us+f2", "en-us+m3", "en-gb", "en-gb-x-rp+m1", "en-gb-scotland+f5", "en-029+Andy",
          "en-gb-x-gbclan+klatt", "en-gb-x-gbcwmd+john", "en-us+steph")  # fmt: skip
FAST = (125, 150, 200, 250)
SLOW = (50, 75, 100)
ESPEAK_RATE = 175
"""espeak-ng's own default rate (words a minute), which the SSML rates are percent of."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--voices", type=int, default=len(VOICES), help="only the first N voices")
    parser.add_argument("--unseen", action="store_true", help="ten voices of the test half instead of the grid's")
    parser.add_argument("--model", help="another word model (.onnx) than the shipped one")
    args = parser.parse_args()
    if shutil.which("espeak-ng") is None:
        sys.exit("espeak-ng is not installed (apt-get install espeak-ng)")
    unseen = voices("test")[:: len(voices("test")) // len(VOICES)][: len(VOICES)]
    chosen = (unseen if args.unseen else VOICES)[: args.voices]
    tuning = {spoken_as(v) for v in voices("tune")}
    print(f"voices: {', '.join(chosen)} ({sum(spoken_as(v) in tuning for v in chosen)} of them tuning voices)")
    recognizer = YesNoRecognizer(net_path=args.model)
    pad = np.zeros(RATE // 2, np.int16)
    print("phrase      yes taken  (of phrases)")
    for first, second in PAIRS:
        taken = n = 0
        for fast in FAST:
            for slow in SLOW:
                rates = (fast, slow) if second == YES else (slow, fast)
                ssml = two_words(first, second, rates)
                for voice in chosen:
                    said = espeak(ssml, voice, ESPEAK_RATE, 50, ssml=True)
                    heard = hear_samples(np.concatenate([pad, said, pad]), recognizer)
                    taken += any(h.answer == YES for h in heard)
                    n += 1
        print(f"{first} {second:8s}  {taken:4d}       ({n})", flush=True)


if __name__ == "__main__":
    main()
