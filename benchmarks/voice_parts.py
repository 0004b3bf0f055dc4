"""What the parts check sees: its scores on lone yeses and on a no and a yes in one breath, for one word model.

The recogniser cuts an utterance the classifier took for yes at ``voice.CUTS`` and scores each part alone
(``YesNoRecognizer._another_word``): the yes is unclear if its end after ``voice.LEAD`` is a yes with
``voice.END_SURE_YES`` or more, or any part a no with ``voice.PART_NO`` or more. Both values are chosen on lone
yeses of voices that may be tuned on (``--half tune`` and ``--half held``, never the test halves): each just
above the highest a lone yes gives. This prints, for lone yeses (each voice ``--takes`` times, at a random speed
and pitch, clean or in a random noise at a random level, as ``voice_samples.voice_set`` makes them) and for
``voice_samples.RUN_TOGETHER`` (each voice once), the highest and the 99th percentile of each score, and how many
of each the shipped values make unclear. Only utterances the classifier takes for yes count: those are the ones
checked.

Run: .venv/bin/python benchmarks/voice_parts.py [--half tune|held] [--takes N] [--model M.onnx] [--seed S]
"""

from __future__ import annotations

import argparse

import numpy as np

from hredm.voice import hearing as voice
from hredm.voice import samples as voice_samples
from hredm.voice.word_net import WEIGHTS, WordNet


def part_scores(net: WordNet, x: np.ndarray) -> tuple[float, float]:
    """The end's p(yes) after ``voice.LEAD``, and the highest p(no) of any part at any cut."""
    end_yes, part_no = 0.0, 0.0
    for at in voice.CUTS:
        head, tail = (net.scores(part) for part in voice.split(x, at))
        if at == voice.LEAD:
            end_yes = tail.yes
        part_no = max(part_no, head.no, tail.no)
    return end_yes, part_no


def spoken(text: str, name: str, rng: np.random.Generator) -> np.ndarray:
    """As ``voice_samples.voice_set`` says a word: a random speed and pitch, clean or in a random noise."""
    stretch, pitch = float(rng.uniform(0.73, 1.45)), float(rng.uniform(0.6, 1.4))
    if ":" in name and not name.startswith("mbrola:"):
        pitch = 1 + (pitch - 1) / 4
    audio = voice_samples.synthesise(text, name, stretch, pitch)
    snr = voice_samples.SNRS[int(rng.integers(len(voice_samples.SNRS)))]
    if snr is not None:
        kind = voice_samples.NOISES[int(rng.integers(len(voice_samples.NOISES) - 1))]
        audio = voice_samples.mix(audio, kind, snr, rng)
    return audio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--half", choices=("tune", "held"), default="held")
    parser.add_argument("--takes", type=int, default=6, help="lone yeses per voice")
    parser.add_argument("--model", help="another word model (.onnx) than the shipped one")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    net = WordNet(args.model or WEIGHTS)
    rng = np.random.default_rng(args.seed)
    pad = np.zeros(voice.RATE // 2, np.int16)
    found: dict[str, list[tuple[float, float]]] = {"lone yes": [], "mixed": []}
    for name in voice_samples.voices(args.half):
        said = [("lone yes", "yes")] * args.takes + [("mixed", text) for text in voice_samples.RUN_TOGETHER]
        for kind, text in said:
            finder = voice.Utterances()
            audio = np.concatenate([pad, spoken(text, name, rng), pad])
            for x in [*finder.feed(audio), *finder.end()]:
                if net.scores(x).yes >= net.yes_threshold:
                    found[kind].append(part_scores(net, x))
    print(f"model {args.model or WEIGHTS} (yes threshold {net.yes_threshold:.3f}), {args.half} voices")
    print(f"values: END_SURE_YES {voice.END_SURE_YES}, PART_NO {voice.PART_NO}")
    for kind, scores in found.items():
        if not scores:
            print(f"{kind:8s}: no utterance taken for yes")
            continue
        end_yes, part_no = np.array(scores).T
        made_unclear = int(np.sum((end_yes >= voice.END_SURE_YES) | (part_no >= voice.PART_NO)))
        print(f"{kind:8s}: {len(scores)} taken for yes; "
              f"end's yes max {end_yes.max():.3f} (99 % {np.quantile(end_yes, 0.99):.3f}), "
              f"part's no max {part_no.max():.3f} (99 % {np.quantile(part_no, 0.99):.3f}); "
              f"made unclear {made_unclear}")  # fmt: skip


if __name__ == "__main__":
    main()
