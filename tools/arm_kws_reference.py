"""Reference outputs of ARM's DS-CNN keyword-spotting graphs, computed by TensorFlow itself (dev only).

hredm runs these models without TensorFlow: a numpy copy of the graph's front end
(``hredm.voice.tf_mfcc``) and the network as ONNX (``tools/convert_arm_kws.py``). This script is what their
test (``tests/voice/test_arm_kws.py``) compares against: it feeds each clip's WAV bytes to the frozen graph
(``wav_data`` → ``DecodeWav`` → ``AudioSpectrogram`` → ``Mfcc`` → DS-CNN → ``labels_softmax``) and saves the
12 probabilities of every clip, with the clip's path relative to the data folder (no audio).

TensorFlow is not a dependency of hredm: run this with a throwaway virtual environment, e.g.::

    python3 -m venv /tmp/tfvenv && /tmp/tfvenv/bin/pip install tensorflow-cpu numpy
    /tmp/tfvenv/bin/python tools/arm_kws_reference.py --size L

(the fixture in the repository was made with tensorflow-cpu 2.22.0 on x86-64).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

import numpy as np
import tensorflow as tf

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
MODELS = SHARED / "models" / "kws" / "arm_ds_cnn"
DATA = SHARED / "data" / "speech_dev"
WORDS = ("yes", "no", "other")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=("S", "M", "L"), default="L")
    parser.add_argument("--data", type=Path, default=DATA, help="speech_dev folder (yes/, no/, other/)")
    parser.add_argument("--out", type=Path, default=None, help="default: tests/voice/data/arm_ds_cnn_reference.npz")
    args = parser.parse_args()
    out = args.out or ROOT / "tests" / "voice" / "data" / "arm_ds_cnn_reference.npz"

    graph_def = tf.compat.v1.GraphDef()
    graph_def.ParseFromString((MODELS / f"DS_CNN_{args.size}.pb").read_bytes())
    graph = tf.Graph()
    with graph.as_default():
        tf.compat.v1.import_graph_def(graph_def, name="")
    config = tf.compat.v1.ConfigProto(intra_op_parallelism_threads=1, inter_op_parallelism_threads=1)
    clips = sorted(p for word in WORDS for p in (args.data / word).glob("*.wav"))
    names, probabilities = [], []
    with tf.compat.v1.Session(graph=graph, config=config) as session:
        for path in clips:
            (p,) = session.run("labels_softmax:0", {"wav_data:0": path.read_bytes()})
            names.append(path.relative_to(args.data).as_posix())
            probabilities.append(p)
    labels = (MODELS / "labels.txt").read_text().split()
    np.savez_compressed(
        out,
        names=np.array(names),
        probabilities=np.array(probabilities, dtype=np.float32),
        labels=np.array(labels),
        size=np.array(args.size),
        tensorflow=np.array(tf.__version__),
    )
    print(f"{len(names)} clips, DS_CNN_{args.size}, TensorFlow {tf.__version__} -> {out}")


if __name__ == "__main__":
    main()
