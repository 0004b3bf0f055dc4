"""The keyword model (``hredm.voice.kws``) on real recordings: ``speech_dev``'s yeses, noes, other words and noise.

Counts, by the argmax of the twelve classes: the yeses taken as yes (of 16), the non-yes clips taken as yes (15
noes, 530 other words, and 10 one-second windows evenly spread over each of the 6 background recordings), the
noes taken as no. Prints p(yes) of every yes, the highest p(yes) of the non-yes clips, the CPU time a clip takes
(front end and network, one clip at a time, one thread) and a 2 s utterance in windows. With ``ai-edge-litert``
installed, the same counts for the published TFLite file under TFLite's own (hybrid) kernels, beside hredm's.

Then short utterances: each word clip cut to its speech (``hearing.speech_span``) with ``--margin`` seconds kept
on either side, placed in its one-second window at the start (upstream's padding, hredm's default) or centred.

Run: .venv/bin/python benchmarks/kws_speech_dev.py [--data ../shared/data/speech_dev] [--margin 0.05 0.3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from hredm.voice.hearing import read_wav, speech_span
from hredm.voice.kws import PLACEMENTS, KeywordNet, KeywordScores
from hredm.voice.mfcc import SAMPLES, mfcc_batch

NOISE_WINDOWS = 10


def load(data: Path) -> list[tuple[str, str, np.ndarray]]:
    """(truth, name, samples) of every clip: the word folders' clips, then windows of the noise recordings."""
    clips = []
    for word in ("yes", "no", "other"):
        for path in sorted((data / word).glob("*.wav")):
            clips.append((word, path.name, read_wav(path)))
    for path in sorted((data / "background_noise").glob("*.wav")):
        x = read_wav(path)
        for start in np.linspace(0, len(x) - SAMPLES, NOISE_WINDOWS).astype(int):
            clips.append(("noise", f"{path.name}@{start / 16000:.1f}s", x[start : start + SAMPLES]))
    return clips


def truth_class(truth: str, name: str, classes: tuple[str, ...]) -> str:
    """The class a clip should get among the model's twelve: its word, "unknown" for a word outside them,
    "silence" for noise."""
    word = name.split("_")[0] if truth == "other" else truth
    return "silence" if truth == "noise" else word if word in classes else "unknown"


def accuracy(wanted: list[str], scores: list[KeywordScores]) -> str:
    right = sum(s.label == w for w, s in zip(wanted, scores, strict=True))
    log_p = np.mean([np.log(max(s.p(w), 1e-9)) for w, s in zip(wanted, scores, strict=True)])
    return f"{right}/{len(wanted)} of the twelve classes right, mean log p(right class) {log_p:.3f}"


def counts(truths: list[str], labels: list[str]) -> str:
    yes = sum(t == "yes" and lab == "yes" for t, lab in zip(truths, labels, strict=True))
    false = sum(t != "yes" and lab == "yes" for t, lab in zip(truths, labels, strict=True))
    no = sum(t == "no" and lab == "no" for t, lab in zip(truths, labels, strict=True))
    n_yes, n_no = truths.count("yes"), truths.count("no")
    return f"yes {yes}/{n_yes}, non-yes taken as yes {false}/{len(truths) - n_yes}, no taken as no {no}/{n_no}"


def tflite_labels(path: Path, clips: list[np.ndarray], classes: tuple[str, ...]) -> list[str] | None:
    try:
        from ai_edge_litert.interpreter import Interpreter
    except ImportError:
        return None
    interpreter = Interpreter(model_path=str(path), num_threads=1)
    interpreter.allocate_tensors()
    (given,), (result,) = interpreter.get_input_details(), interpreter.get_output_details()
    features, judged = mfcc_batch(np.stack([np.pad(c, (0, max(0, SAMPLES - len(c))))[:SAMPLES] for c in clips]))
    labels = []
    for f, ok in zip(features, judged, strict=True):
        if not ok:
            labels.append("silence")
            continue
        interpreter.set_tensor(given["index"], f[None, ..., None])
        interpreter.invoke()
        labels.append(classes[int(np.argmax(interpreter.get_tensor(result["index"])[0]))])
    return labels


def cut(x: np.ndarray, margin: float) -> np.ndarray:
    """``x`` cut to its speech, ``margin`` seconds kept on either side."""
    span = speech_span(x)
    if span is None:
        return x
    keep = round(margin * 16000)
    return x[max(0, span[0] * 160 - keep) : span[1] * 160 + keep]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared/data/speech_dev")
    parser.add_argument("--margin", type=float, nargs="+", default=[0.05, 0.3])
    parser.add_argument("--tflite", type=Path, help="the published TFLite file, to compare (default: beside data)")
    args = parser.parse_args()
    net = KeywordNet()
    clips = load(args.data)
    truths = [t for t, _, _ in clips]
    print(f"{len(clips)} clips from {args.data}: " + ", ".join(f"{t} {truths.count(t)}" for t in dict.fromkeys(truths)))

    start = time.process_time()
    scores = [net.probabilities(x) for _, _, x in clips]
    per_clip = (time.process_time() - start) / len(clips)
    labels = [s.label for s in scores]
    print(f"\nhredm (numpy front end + ONNX): {counts(truths, labels)}")
    wanted = [truth_class(t, n, net.classes) for t, n, _ in clips]
    print(f"  {accuracy(wanted, scores)}")
    print(f"  clips without signal (never judged, taken as silence): {sum(not s.judged for s in scores)}")
    print(f"  CPU per clip: {1000 * per_clip:.2f} ms (front end and network, one clip a call, one thread)")
    tflite = args.tflite or args.data.parents[1] / "models/kws/mlperf_tiny_ds_cnn/kws_ref_model_float32.tflite"
    theirs = tflite_labels(tflite, [x for _, _, x in clips], net.classes) if tflite.is_file() else None
    if theirs is not None:
        print(f"published TFLite file under ai-edge-litert (hybrid kernels): {counts(truths, theirs)}")
        print(f"  argmax differs from hredm's on {sum(a != b for a, b in zip(labels, theirs, strict=True))} clips")

    yes = sorted(s.yes for t, s in zip(truths, scores, strict=True) if t == "yes")
    print("\np(yes) of the yeses:", " ".join(f"{p:.3f}" for p in yes))
    print(f"  min {yes[0]:.3f}, median {np.median(yes):.3f}")
    false = sorted(
        ((s.yes, s.label, n) for (t, n, _), s in zip(clips, scores, strict=True) if t != "yes"), reverse=True
    )
    print("highest p(yes) of the non-yes clips:")
    for p, label, name in false[:8]:
        print(f"  {p:.3f}  {label:8s} {name}")

    whole = [x for t, _, x in clips if t in ("yes", "no") and len(x) == SAMPLES]
    utterance = np.concatenate([whole[0], whole[-1]])  # a yes, then a no
    start = time.process_time()
    for _ in range(20):
        result = net.utterance(utterance)
    cost = (time.process_time() - start) / 20
    print(f"\na 2 s utterance (a yes, then a no): {len(result.windows)} windows every 0.1 s, {1000 * cost:.1f} ms CPU "
          f"({cost / (len(utterance) / 16000):.4f} CPU s per second of audio)")  # fmt: skip
    print("  windows' labels:", " ".join(result.labels()))

    words = [(t, truth_class(t, n, net.classes), x) for t, n, x in clips if t != "noise"]
    for margin in args.margin:
        short = [(t, w, cut(x, margin)) for t, w, x in words]
        lengths = np.array([len(x) / 16000 for _, _, x in short])
        print(f"\nwords cut to their speech ± {margin} s (median {np.median(lengths):.2f} s, "
              f"{(lengths < 1).sum()} of {len(short)} shorter than 1 s):")  # fmt: skip
        for placement in PLACEMENTS:
            got = [net.utterance(x, placement=placement).windows[0] for _, _, x in short]
            print(f"  {placement:6s}: {counts([t for t, _, _ in short], [s.label for s in got])}")
            print(f"          {accuracy([w for _, w, _ in short], got)}")


if __name__ == "__main__":
    main()
