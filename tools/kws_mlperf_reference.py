"""Reference MFCCs of the MLPerf Tiny keyword model's front end, computed by TensorFlow itself (dev only).

hredm computes this front end in numpy (``hredm.voice.mfcc``). This script is what its test
(``tests/voice/test_kws.py``) compares against: upstream's ``get_preprocess_audio_func`` (mlcommons/tiny
``1afd2c98``, ``keyword_spotting/get_dataset.py``, feature type ``mfcc``, not training: no noise) run on real
clips, op for op: int16 samples cast to float32, divided by ``reduce_max``, zero-padded at the end to 16,000, the
no-op time shift (pad 2, slice from 2), ``tf.signal.stft(480, 320, hann_window)``, ``abs``,
``linear_to_mel_weight_matrix(40, 257, 16000, 20, 4000)``, ``log(+1e-6)``, ``mfccs_from_log_mel_spectrograms``,
the first 10. It saves each clip's MFCCs (float32) with the clip's path relative to the data folder (no audio),
and TensorFlow's mel weight matrix.

The clips: all of ``yes/`` and ``no/``, every 7th of ``other/`` (by name), leaving out any whose largest sample is
not positive (upstream divides by it; hredm refuses such clips).

TensorFlow is not a dependency of hredm: run this with a throwaway virtual environment, e.g.::

    python3 -m venv /tmp/tfvenv && /tmp/tfvenv/bin/pip install tensorflow-cpu numpy
    /tmp/tfvenv/bin/python tools/kws_mlperf_reference.py

(the fixture in the repository was made with tensorflow-cpu 2.22.0 on x86-64).
"""

from __future__ import annotations

import argparse
import os
import wave
from pathlib import Path

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

import numpy as np
import tensorflow as tf

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "speech_dev"
OUT = ROOT / "tests" / "voice" / "data" / "mlperf_mfcc_reference.npz"
EVERY_OTHER = 7


def read(path: Path) -> np.ndarray:
    with wave.open(str(path), "rb") as w:
        assert (w.getframerate(), w.getnchannels(), w.getsampwidth()) == (16000, 1, 2), path
        return np.frombuffer(w.readframes(w.getnframes()), "<i2").astype(np.int16)


def upstream_mfcc(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """get_dataset.py's front end for one clip (``desired_samples`` 16000, 30 ms / 20 ms, 10 coefficients)."""
    wav = tf.cast(tf.constant(samples), tf.float32)
    wav = wav / tf.reduce_max(wav)
    wav = tf.pad(wav, [[0, 16000 - tf.shape(wav)[-1]]])
    padded = tf.pad(wav, tf.constant([[2, 2]], tf.int32), mode="CONSTANT")
    sliced = tf.slice(padded, tf.constant([2], tf.int32), [16000])
    stfts = tf.signal.stft(sliced, frame_length=480, frame_step=320, fft_length=None, window_fn=tf.signal.hann_window)
    spectrograms = tf.abs(stfts)
    matrix = tf.signal.linear_to_mel_weight_matrix(40, stfts.shape[-1], 16000, 20.0, 4000.0)
    mel = tf.tensordot(spectrograms, matrix, 1)
    log_mel = tf.math.log(mel + 1e-6)
    mfccs = tf.signal.mfccs_from_log_mel_spectrograms(log_mel)[..., :10]
    return tf.reshape(mfccs, [49, 10]).numpy(), matrix.numpy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA, help="speech_dev folder (yes/, no/, other/)")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    paths = [*sorted((args.data / "yes").glob("*.wav")), *sorted((args.data / "no").glob("*.wav"))]
    paths += sorted((args.data / "other").glob("*.wav"))[::EVERY_OTHER]
    names, features, matrix = [], [], None
    for path in paths:
        x = read(path)
        if x.max() <= 0:
            continue
        f, matrix = upstream_mfcc(x)
        names.append(str(path.relative_to(args.data)))
        features.append(f)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        args.out,
        names=np.array(names),
        mfcc=np.stack(features).astype(np.float32),
        mel_matrix=np.asarray(matrix, np.float32),
        tensorflow=np.array(tf.__version__),
    )
    print(f"wrote {args.out}: {len(names)} clips, TensorFlow {tf.__version__}")


if __name__ == "__main__":
    main()
