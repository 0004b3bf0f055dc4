"""ARM's DS-CNN keyword spotter without TensorFlow: hredm's numpy front end and the ONNX network against
TensorFlow's own outputs (``data/arm_ds_cnn_reference.npz``, made by ``tools/arm_kws_reference.py``) on real
clips (``../shared/data/speech_dev``; those tests are skipped where it is absent)."""

from __future__ import annotations

import io
import json
import math
import wave
from pathlib import Path

import numpy as np
import pytest

from hredm.errors import DataFileError
from hredm.voice import tf_mfcc
from hredm.voice.arm_kws import CLASSES, WEIGHTS, ArmKws

REFERENCE = Path(__file__).with_name("data") / "arm_ds_cnn_reference.npz"
SPEECH = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "speech_dev"
TOLERANCE = 1e-4


@pytest.fixture(scope="module")
def kws() -> ArmKws:
    return ArmKws()


def _wav(samples: np.ndarray, rate: int = 16_000, channels: int = 1) -> bytes:
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.asarray(samples, dtype="<i2").tobytes())
    return buf.getvalue()


@pytest.mark.skipif(not SPEECH.is_dir(), reason="the speech_dev clips in ../shared are not here")
def test_matches_tensorflow_on_real_clips(kws: ArmKws) -> None:
    with np.load(REFERENCE) as ref:
        names, expected, labels = list(ref["names"]), ref["probabilities"], tuple(ref["labels"])
        assert str(ref["size"]) == "L"
    assert labels == kws.classes == CLASSES and len(names) >= 100
    features = np.stack([kws.features(tf_mfcc.decode_wav(SPEECH / n)[0]) for n in names])
    got, embedding = kws.run(features)
    assert got.shape == expected.shape and embedding.shape == (len(names), 276)
    assert float(np.abs(got - expected).max()) < TOLERANCE
    assert (got.argmax(1) == expected.argmax(1)).all()


@pytest.mark.skipif(not SPEECH.is_dir(), reason="the speech_dev clips in ../shared are not here")
def test_hears_yes_and_no(kws: ArmKws) -> None:
    """Most real yeses and noes (15 of 16 and 15 of 15 measured; ``benchmarks/arm_kws_speech_dev.py``)."""
    for word in ("yes", "no"):
        heard = []
        for path in sorted((SPEECH / word).glob("*.wav")):
            p = kws.probabilities(tf_mfcc.decode_wav(path)[0])
            assert math.isclose(float(p.sum()), 1.0, abs_tol=1e-5)
            heard.append(kws.classes[int(p.argmax())])
        assert heard.count(word) >= len(heard) - 2, heard


def test_metadata_and_shapes(kws: ArmKws) -> None:
    assert kws.front_end == tf_mfcc.FrontEnd()  # what the graph's ops said: 640/320 samples, 40 bands, 10 coefficients
    assert kws.front_end.frames == 49
    probabilities, embedding = kws.run(np.zeros((3, 49, 10), np.float32))
    assert probabilities.shape == (3, 12) and embedding.shape == (3, 276)
    import onnxruntime as ort

    meta = ort.InferenceSession(str(WEIGHTS), providers=["CPUExecutionProvider"]).get_modelmeta().custom_metadata_map
    assert json.loads(meta["classes"]) == list(CLASSES)
    assert "8151349b" in meta["source"] and meta["licence"].startswith("Apache-2.0")
    weights = WEIGHTS.parent
    assert (weights / "kws_arm_ds_cnn_l.md").is_file() and (weights / "LICENSE-arm-ml-kws.md").is_file()


def test_silence_is_silence(kws: ArmKws) -> None:
    p = kws.probabilities(np.zeros(16_000, np.float32))  # every mel band at the floor: log(1e-12)
    assert kws.classes[int(p.argmax())] == "_silence_"


def test_refuses_other_rates_and_other_files(kws: ArmKws, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="16000 Hz"):
        kws.features(np.zeros(8000, np.float32), rate=8000)
    with pytest.raises(DataFileError, match="the ARM keyword-spotting model not found"):
        ArmKws(tmp_path / "missing.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(DataFileError, match="not a readable ONNX model"):
        ArmKws(tmp_path / "junk.onnx")


def test_decode_wav_like_decodewav() -> None:
    samples = np.array([0, 1, -1, 32767, -32768, 16384], dtype=np.int16)
    audio, rate = tf_mfcc.decode_wav(_wav(samples))
    assert rate == 16_000 and audio.dtype == np.float32
    np.testing.assert_array_equal(audio, samples.astype(np.float32) / 32768)
    padded, _ = tf_mfcc.decode_wav(_wav(samples), desired_samples=10)
    np.testing.assert_array_equal(padded[6:], 0.0)
    cut, _ = tf_mfcc.decode_wav(_wav(samples), desired_samples=4)
    assert len(cut) == 4
    stereo, _ = tf_mfcc.decode_wav(_wav(np.array([5, 7, 6, 8], np.int16), channels=2))
    np.testing.assert_array_equal(stereo * 32768, [5, 6])  # the first channel


def test_spectrogram_frames_and_window() -> None:
    x = np.random.default_rng(0).standard_normal(16_000).astype(np.float32)
    s = tf_mfcc.audio_spectrogram(x, 640, 320)
    assert s.shape == (49, 513) and s.dtype == np.float32  # only whole windows; FFT of 1024
    frame = x[320:960].astype(np.float64) * (0.5 - 0.5 * np.cos(2 * np.pi * np.arange(640) / 640))
    np.testing.assert_allclose(s[1], np.abs(np.fft.rfft(frame, 1024)) ** 2, rtol=1e-6)
    assert tf_mfcc.audio_spectrogram(x[:600], 640, 320).shape == (0, 513)
    np.testing.assert_allclose(tf_mfcc.audio_spectrogram(x, 640, 320, magnitude_squared=False) ** 2, s, rtol=1e-5)


def _filterbank_as_written(spectrum: np.ndarray, rate: float, channels: int, low: float, high: float) -> np.ndarray:
    """``MfccMelFilterbank`` loop by loop (Initialize, then Compute), for one frame."""

    def mel(f: float) -> float:
        return 1127.0 * math.log(1.0 + f / 700.0)

    n = len(spectrum)
    centres = [mel(low) + (mel(high) - mel(low)) / (channels + 1) * (i + 1) for i in range(channels + 1)]
    hz = 0.5 * rate / (n - 1)
    start, end = int(1.5 + low / hz), int(high / hz)
    mapper, channel = [-2] * n, 0
    for i in range(n):
        if start <= i <= end:
            while centres[channel] < mel(i * hz) and channel < channels:
                channel += 1
            mapper[i] = channel - 1
    weights = [0.0] * n
    for i in range(start, end + 1):
        c = mapper[i]
        if c >= 0:
            weights[i] = (centres[c + 1] - mel(i * hz)) / (centres[c + 1] - centres[c])
        else:
            weights[i] = (centres[0] - mel(i * hz)) / (centres[0] - mel(low))
    out = [0.0] * channels
    for i in range(start, end + 1):
        v = math.sqrt(spectrum[i])
        if mapper[i] >= 0:
            out[mapper[i]] += v * weights[i]
        if mapper[i] + 1 < channels:
            out[mapper[i] + 1] += v - v * weights[i]
    return np.array(out)


@pytest.mark.parametrize(
    ("bins", "rate", "channels", "low", "high"),
    [(513, 16000, 40, 20, 4000), (257, 16000, 40, 20, 7600), (129, 8000, 20, 300, 3800)],
)
def test_mel_filterbank_as_tensorflow_writes_it(bins: int, rate: float, channels: int, low: float, high: float) -> None:
    spectrum = np.random.default_rng(bins).random(bins) ** 4
    start, end, w = tf_mfcc.mel_weights(bins, rate, channels, low, high)
    np.testing.assert_allclose(
        np.sqrt(spectrum[start : end + 1]) @ w, _filterbank_as_written(spectrum, rate, channels, low, high), rtol=1e-12
    )


def test_dct_and_floor() -> None:
    d = tf_mfcc.dct_matrix(40, 10)
    assert d.shape == (40, 10)
    np.testing.assert_allclose(d[:, 0], math.sqrt(2 / 40))  # no 1/sqrt(2) for the first coefficient
    np.testing.assert_allclose(d[3, 2], math.sqrt(2 / 40) * math.cos(math.pi / 40 * 2 * 3.5))
    silent = tf_mfcc.mfcc(np.zeros((2, 513), np.float32), 16000, dct_coefficient_count=10)
    np.testing.assert_allclose(silent[:, 0], math.log(1e-12) * 40 * math.sqrt(2 / 40), rtol=1e-6)
    np.testing.assert_allclose(silent[:, 1:], 0.0, atol=1e-4)
