"""ARM's DS-CNN keyword spotter (``hredm.voice.arm_kws``) on real recordings: ``../shared/data/speech_dev``.

Each clip's argmax class: how many of the 16 yeses it takes for yes, how many of the 15 noes for no, how many of
the 545 other clips (no + other words) for yes, and of one-second pieces cut end to end from the background
recordings (dishes, a cat, an exercise bike, a running tap, pink and white noise); then the CPU time a clip
takes (``time.process_time``: the numpy front end and the network, one clip at a time, one thread).

Most of these clips' speakers fall in Speech Commands' *training* split (the split is a hash of the speaker id,
``which_set`` of upstream_input_data.py, 10 % validation, 10 % testing), and the model was trained on v0.01's
training split, with the same background recordings mixed in: the v0.01 clips of training-split speakers were
probably in its training set. The counts are also given for the held-out speakers alone (validation + testing).

Run: .venv/bin/python benchmarks/arm_kws_speech_dev.py [--model M.onnx] [--data DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import re
import time
from pathlib import Path

import numpy as np

from hredm.voice import tf_mfcc
from hredm.voice.arm_kws import WEIGHTS, ArmKws

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "speech_dev"


def held_out(name: str) -> bool:
    """Whether the clip's speaker is in Speech Commands' validation or testing split (``which_set``, 10 % + 10 %)."""
    speaker = re.sub(r"_nohash_.*$", "", name).split("_")[-1]
    share = (int(hashlib.sha1(speaker.encode()).hexdigest(), 16) % 2**27) * (100.0 / (2**27 - 1))
    return share < 20.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=WEIGHTS)
    parser.add_argument("--data", type=Path, default=DATA)
    args = parser.parse_args()
    kws = ArmKws(args.model)
    yes, no = kws.classes.index("yes"), kws.classes.index("no")
    paths = {w: sorted((args.data / w).glob("*.wav")) for w in ("yes", "no", "other")}
    clips = {w: [tf_mfcc.decode_wav(p)[0] for p in ps] for w, ps in paths.items()}
    noise = []
    for path in sorted((args.data / "background_noise").glob("*.wav")):
        audio, _ = tf_mfcc.decode_wav(path)
        noise.extend(audio[i : i + 16_000] for i in range(0, len(audio) - 15_999, 16_000))
    clips["noise"] = noise

    kws.probabilities(clips["yes"][0])  # warm up
    argmax: dict[str, np.ndarray] = {}
    times = []
    for word, audios in clips.items():
        out = []
        for audio in audios:
            started = time.process_time()
            p = kws.probabilities(audio)
            times.append(time.process_time() - started)
            out.append(int(p.argmax()))
        argmax[word] = np.array(out)

    def count(word: str, label: int) -> str:
        return f"{int((argmax[word] == label).sum())} of {len(argmax[word])}"

    non_yes = np.concatenate([argmax["no"], argmax["other"]])
    print(f"model: {args.model.name}  front end: {kws.front_end.to_dict()}")
    print(f"yes taken as yes: {count('yes', yes)}")
    print(f"no taken as no: {count('no', no)} (as yes: {count('no', yes)})")
    print(f"no + other words taken as yes: {int((non_yes == yes).sum())} of {len(non_yes)}")
    print(f"other words taken as yes: {count('other', yes)}; as no: {count('other', no)}")
    print(f"1 s of background noise taken as yes: {count('noise', yes)}; as no: {count('noise', no)}")
    for word in ("yes", "no", "other"):  # the same, for the held-out speakers alone
        argmax[f"{word} held out"] = argmax[word][[held_out(p.name) for p in paths[word]]]
    held_non_yes = np.concatenate([argmax["no held out"], argmax["other held out"]])
    print(
        f"held-out speakers only: yes as yes {count('yes held out', yes)}, no as no {count('no held out', no)}, "
        f"no + other as yes {int((held_non_yes == yes).sum())} of {len(held_non_yes)}"
    )
    ms = 1e3 * np.array(times)
    print(
        f"CPU per clip (front end + network, 1 thread): median {np.median(ms):.2f} ms, mean {ms.mean():.2f} ms, "
        f"95th percentile {np.percentile(ms, 95):.2f} ms over {len(ms)} clips"
    )


if __name__ == "__main__":
    main()
