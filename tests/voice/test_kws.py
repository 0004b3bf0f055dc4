"""The MLPerf Tiny keyword model: hredm's numpy front end against TensorFlow's (``data/mlperf_mfcc_reference.npz``,
made by ``tools/kws_mlperf_reference.py``) and against hand-checked properties, the ONNX network against TFLite on
real clips (``../shared``; skipped where it or ai-edge-litert is absent), clips without signal and other bad clips,
and the clear errors for a missing, corrupt or foreign model."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from types import ModuleType
from typing import Any, cast

import numpy as np
import pytest

from hredm.errors import DataFileError
from hredm.voice import mfcc as front
from hredm.voice.hearing import read_wav
from hredm.voice.kws import WEIGHTS, KeywordNet, KeywordScores, windows

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = Path(__file__).with_name("data") / "mlperf_mfcc_reference.npz"
SHARED = ROOT.parent / "shared"
SPEECH = SHARED / "data" / "speech_dev"
TFLITE = SHARED / "models" / "kws" / "mlperf_tiny_ds_cnn" / "kws_ref_model_float32.tflite"
TOLERANCE = 1e-4
RATE = 16_000
needs_speech = pytest.mark.skipif(not SPEECH.is_dir(), reason="the speech_dev clips in ../shared are not here")
needs_tflite = pytest.mark.skipif(not TFLITE.is_file(), reason="the MLPerf TFLite file in ../shared is not here")


@pytest.fixture(scope="module")
def net() -> KeywordNet:
    return KeywordNet()


@pytest.fixture(scope="module")
def real_clips() -> list[tuple[str, np.ndarray]]:
    """Every word clip of speech_dev: (path relative to it, samples)."""
    if not SPEECH.is_dir():
        pytest.skip("the speech_dev clips in ../shared are not here")
    paths = [p for word in ("yes", "no", "other") for p in sorted((SPEECH / word).glob("*.wav"))]
    return [(str(p.relative_to(SPEECH)), read_wav(p)) for p in paths]


def _mfcc(x: np.ndarray) -> np.ndarray:
    f = front.mfcc(x)
    assert f is not None
    return f


def _converter() -> ModuleType:
    spec = importlib.util.spec_from_file_location("convert_kws", ROOT / "tools" / "convert_kws.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --- the front end -----------------------------------------------------------------------------------------------


@needs_speech
def test_front_end_matches_tensorflow_on_real_clips(net: KeywordNet) -> None:
    """TensorFlow 2.22 ran upstream's front end on 107 real clips: hredm's MFCCs agree to float32 rounding, and the
    network's outputs from either to 1e-4."""
    with np.load(REFERENCE) as ref:
        names, expected, matrix = list(ref["names"]), ref["mfcc"], ref["mel_matrix"]
    assert len(names) >= 100 and expected.shape == (len(names), front.FRAMES, front.COEFFICIENTS)
    assert np.abs(front.mel_matrix() - matrix).max() < 1e-5
    ours = [front.mfcc(read_wav(SPEECH / n)) for n in names]
    assert all(f is not None for f in ours)
    got = np.stack([f for f in ours if f is not None])
    assert np.abs(got - expected).max() < 1e-3 * max(1.0, float(np.abs(expected).max()))  # MFCCs reach about 120
    p_ours, _ = net.run(got)
    p_theirs, _ = net.run(expected)
    assert float(np.abs(p_ours - p_theirs).max()) < TOLERANCE


def test_window_dct_and_mel_bands_as_tensorflow_defines_them() -> None:
    from scipy.fft import dct

    assert np.allclose(front.hann_window(), np.hanning(front.WINDOW + 1)[:-1])  # periodic: 481 points, last dropped
    expected_dct = dct(np.eye(front.N_MELS), type=2, norm=None, axis=0).T[:, : front.COEFFICIENTS] / math.sqrt(80)
    assert np.allclose(front.dct_matrix(), expected_dct)
    m = front.mel_matrix()
    assert m.shape == (257, 40) and not m[0].any()  # the DC bin weighs nothing
    # by hand: mel(20 Hz) = 31.7486, mel(4000 Hz) = 2146.0756, 51.5690 mel apart; bin 1 (31.25 Hz) at 49.2218 mel
    assert m[1, 0] == pytest.approx((49.2218 - 31.7486) / 51.5690, abs=1e-4)
    assert not m[129:].any() and m[:128].sum(axis=1)[3:].min() > 0  # nothing above 4 kHz (bin 128)


def test_frames_scaling_and_length() -> None:
    click = np.zeros(RATE, np.int16)
    click[8000] = 20_000
    f = _mfcc(click)
    assert f.shape == (49, 10) and f.dtype == np.float32
    quiet = np.array([40 * math.log(1e-6) / math.sqrt(20)] + [0.0] * 9)  # a frame of zeros: log(1e-6) in every band
    # sample 8000 lies in frames 24 (at 320 of 480) and 25 (at 0, where the periodic window is 0): only 24 hears it
    loud = [i for i in range(49) if not np.allclose(f[i], quiet, atol=1e-4)]
    assert loud == [24]
    rng = np.random.default_rng(0)
    x = (rng.standard_normal(RATE) * 3000).astype(np.int16)
    fx = _mfcc(x)
    assert np.allclose(_mfcc(x.astype(np.float64) / 32768), fx, atol=1e-5)  # int16 and float in [-1, 1]
    assert np.allclose(_mfcc(x // 4), fx, atol=0.05)  # divided by its maximum: the level does not matter
    padded = _mfcc(np.concatenate([x[:9000], np.zeros(7000, np.int16)]))
    assert np.array_equal(_mfcc(x[:9000]), padded)  # shorter: zeros at the end
    assert np.array_equal(_mfcc(np.concatenate([x, x[:5000]])), fx)  # longer: its first second


def test_divides_by_the_largest_sample_not_the_largest_magnitude() -> None:
    rng = np.random.default_rng(1)
    x = rng.standard_normal(RATE) * 2000
    x = np.where(x > 0, x / 2, x)  # the negative half twice as large: max|x| = -min(x) = 2 max(x), near enough
    ratio = -x.min() / x.max()
    a, b = _mfcc(x / 32768), _mfcc(-x / 32768)
    # -x divided by its maximum is x divided by `ratio` times x's: every band lower by ln(ratio), in c0 only
    assert np.allclose(a[:, 0] - b[:, 0], 40 * math.log(ratio) / math.sqrt(20), atol=1e-3)
    assert np.allclose(a[:, 1:], b[:, 1:], atol=1e-3)


# --- the network against TFLite ----------------------------------------------------------------------------------


@needs_tflite
def test_onnx_matches_tflite_on_real_clips(net: KeywordNet, real_clips: list[tuple[str, np.ndarray]]) -> None:
    """hredm's MFCCs into TFLite (the file's weights, dequantised: TFLite runs it in float) against the whole ONNX
    path, on every speech_dev clip; and the published file under TFLite's hybrid kernels, which quantise each
    layer's input to int8 on the fly, agrees on every argmax but only to a few hundredths in probability."""
    pytest.importorskip("ai_edge_litert", reason="ai-edge-litert is not installed (the dev extras)")
    convert = _converter()
    clips = np.stack([np.pad(x, (0, max(0, RATE - len(x))))[:RATE] for _, x in real_clips])
    features, judged = front.mfcc_batch(clips)
    assert judged.sum() >= 100
    ours = np.array([s.values for s, ok in zip(net.batch(clips), judged, strict=True) if ok])
    exact = convert.run_tflite(convert.float_tflite(TFLITE), features[judged][..., None])
    assert float(np.abs(ours - exact).max()) < TOLERANCE
    hybrid = convert.run_tflite(TFLITE.read_bytes(), features[judged][..., None])
    assert (hybrid.argmax(1) == ours.argmax(1)).mean() >= 0.99  # measured: all 560 (ai-edge-litert 2.4.1)
    assert float(np.median(np.abs(hybrid - ours).max(axis=1))) < 1e-3


@needs_tflite
def test_the_shipped_model_is_what_the_converter_writes(tmp_path: Path) -> None:
    pytest.importorskip("ai_edge_litert", reason="ai-edge-litert is not installed (the dev extras)")
    onnx = pytest.importorskip("onnx")
    from onnx import numpy_helper

    model = _converter().Converter(TFLITE).convert()
    shipped = onnx.load(WEIGHTS)
    assert [n.op_type for n in model.graph.node] == [n.op_type for n in shipped.graph.node]
    ours = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    theirs = {t.name: numpy_helper.to_array(t) for t in shipped.graph.initializer}
    assert ours.keys() == theirs.keys() and all(np.array_equal(ours[k], theirs[k]) for k in ours)
    assert {p.key: p.value for p in model.metadata_props} == {p.key: p.value for p in shipped.metadata_props}


# --- scores ------------------------------------------------------------------------------------------------------


@needs_speech
def test_hears_real_yes_and_no(net: KeywordNet, real_clips: list[tuple[str, np.ndarray]]) -> None:
    """Measured: 16 of 16 yeses, 15 of 15 noes, 1 of 530 other words taken as yes (benchmarks/kws_speech_dev.py)."""
    scores = {name: net.probabilities(x) for name, x in real_clips}
    for s in scores.values():
        assert math.isclose(sum(s.values), 1.0, abs_tol=1e-4) and all(math.isfinite(v) for v in s.values)
    assert sum(s.label == "yes" for n, s in scores.items() if n.startswith("yes/")) >= 15
    assert sum(s.label == "no" for n, s in scores.items() if n.startswith("no/")) >= 14
    assert sum(s.label == "yes" for n, s in scores.items() if n.startswith("other/")) <= 3


@needs_speech
def test_an_utterance_shows_each_word_in_its_own_windows(net: KeywordNet) -> None:
    yes = next(read_wav(p) for p in sorted((SPEECH / "yes").glob("*.wav")) if len(read_wav(p)) == RATE)
    no = next(read_wav(p) for p in sorted((SPEECH / "no").glob("*.wav")) if len(read_wav(p)) == RATE)
    result = net.utterance(np.concatenate([yes, no]))
    assert len(result.windows) == 11 and result.starts[0] == 0.0 and result.starts[-1] == pytest.approx(1.0)
    assert result.windows[0].label == "yes" and result.windows[-1].label == "no"
    assert result.best("yes").yes > 0.9 and result.best("no").no > 0.9
    embedding = net.embedding(yes)
    assert embedding is not None and embedding.shape == (net.width,) and np.isfinite(embedding).all()


def test_windows_of_any_length() -> None:
    x = np.arange(1, 4801, dtype=np.int16)  # 0.3 s
    (clip,), (start,) = windows(x)
    assert start == 0.0 and np.array_equal(clip[:4800], x) and not clip[4800:].any()  # upstream's padding
    (clip,), (start,) = windows(x, placement="centre")
    assert start == pytest.approx(-5600 / RATE) and np.array_equal(clip[5600:10400], x)
    clips, starts = windows(np.ones(27_200, np.int16))  # 1.7 s: every 0.1 s, the last ending with it
    assert clips.shape == (8, RATE) and starts == pytest.approx([i / 10 for i in range(8)])
    clips, starts = windows(np.ones(28_000, np.int16))  # 1.75 s: one more, at its end
    assert len(starts) == 9 and starts[-1] == pytest.approx(0.75)
    with pytest.raises(ValueError, match="step"):
        windows(x, step=0)
    with pytest.raises(ValueError, match="placement"):
        windows(x, placement=cast(Any, "middle"))


def _bad_clips() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(2)
    t = np.arange(RATE) / RATE
    sine = np.sin(2 * np.pi * 440 * t)
    return {
        "all zero": np.zeros(RATE, np.int16),
        "empty": np.zeros(0, np.int16),
        "all negative": np.clip(-3000 + rng.normal(0, 500, RATE), -32768, -1).astype(np.int16),
        "constant -300": np.full(RATE, -300, np.int16),
        "idle hiss (peak under the floor)": rng.normal(0, 3, RATE).astype(np.int16),
        "quiet hiss": rng.normal(0, 30, RATE).astype(np.int16),
        "not finite": np.where(t > 0.5, np.nan, sine),
        "clipped noise": np.clip(rng.normal(0, 30_000, RATE), -32768, 32767).astype(np.int16),
        "clipped tone": np.clip(sine * 90_000, -32768, 32767).astype(np.int16),
        "square wave": np.where(sine > 0, 32767, -32768).astype(np.int16),
        "0.3 s noise": rng.normal(0, 2000, 4800).astype(np.int16),
        "1.7 s noise": rng.normal(0, 2000, 27_200).astype(np.int16),
    }


UNJUDGED = {"all zero", "empty", "all negative", "constant -300", "idle hiss (peak under the floor)", "not finite"}


@pytest.mark.parametrize("name", list(_bad_clips()))
def test_bad_clips_are_finite_and_never_yes(net: KeywordNet, name: str) -> None:
    x = _bad_clips()[name]
    for scores in (net.probabilities(x), *net.utterance(x).windows):
        assert all(math.isfinite(v) for v in scores.values) and math.isclose(sum(scores.values), 1.0, abs_tol=1e-4)
        assert scores.label != "yes" and scores.yes < 0.1
        assert scores.judged == (name not in UNJUDGED)
    if name in UNJUDGED:  # never given to the network: silence, said plainly
        assert front.mfcc(x) is None and net.embedding(x) is None
        assert net.probabilities(x).silence == 1.0


@needs_speech
def test_real_bad_clips_are_never_yes(net: KeywordNet) -> None:
    stop = read_wav(SPEECH / "other" / "stop_7014b07e_nohash_0_v0.02.wav")  # a DC offset: every sample negative
    assert stop.max() < 0 and not net.probabilities(stop).judged
    for path in sorted((SPEECH / "no").glob("*.wav"))[:5]:
        no = read_wav(path).astype(np.int64)
        loud = np.clip(no * 20, -32768, 32767).astype(np.int16)
        middle = len(no) // 2
        rng = np.random.default_rng(3)
        long = np.concatenate([no, rng.normal(0, 300, 11_200)]).astype(np.int16)
        for x in (loud, no[middle - 2400 : middle + 2400].astype(np.int16), long):
            assert all(s.label != "yes" for s in net.utterance(x).windows), path.name


# --- the model file ----------------------------------------------------------------------------------------------


def test_the_shipped_model_says_what_it_is(net: KeywordNet) -> None:
    assert net.classes[:10] == ("down", "go", "left", "no", "off", "on", "right", "stop", "up", "yes")
    assert net.classes[10:] == ("silence", "unknown") and net.width == 64
    assert "1afd2c98" in net.info["source"] and net.info["licence"].startswith("Apache-2.0")
    assert net.info["sample_rate"] == "16000"
    assert (WEIGHTS.parent / "LICENSE-mlperf-tiny.md").read_text().lstrip().startswith("Apache License")


def _with_metadata(tmp_path: Path, **changes: str | None) -> Path:
    onnx = pytest.importorskip("onnx")
    model = onnx.load(WEIGHTS)
    props = {p.key: p.value for p in model.metadata_props}
    for key, value in changes.items():
        if value is None:
            props.pop(key, None)
        else:
            props[key] = value
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, props)
    out = tmp_path / "changed.onnx"
    onnx.save(model, out)
    return out


def test_classes_come_from_the_models_metadata(net: KeywordNet, tmp_path: Path) -> None:
    classes = list(net.classes)
    i, j = classes.index("yes"), classes.index("no")
    classes[i], classes[j] = classes[j], classes[i]
    swapped = KeywordNet(_with_metadata(tmp_path, classes=json.dumps(classes)))
    rng = np.random.default_rng(4)
    x = (rng.standard_normal(RATE) * 1000).astype(np.int16)
    a, b = net.probabilities(x), swapped.probabilities(x)
    assert swapped.classes == tuple(classes) and a.values == b.values
    assert b.yes == a.no and b.no == a.yes
    with pytest.raises(KeyError, match="no class 'maybe'"):
        a.p("maybe")
    assert isinstance(a, KeywordScores) and set(a.as_dict()) == set(net.classes)


def test_a_missing_corrupt_or_foreign_model_gets_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="keyword model not found") as missing:
        KeywordNet(tmp_path / "none.onnx")
    assert missing.value.path.name == "none.onnx"
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(DataFileError, match="not a readable ONNX model") as junk:
        KeywordNet(tmp_path / "junk.onnx")
    assert "junk.onnx" in str(junk.value)
    with pytest.raises(DataFileError, match="no JSON 'classes'"):
        KeywordNet(_with_metadata(tmp_path, classes=None))
    with pytest.raises(DataFileError, match="lack yes"):
        KeywordNet(_with_metadata(tmp_path, classes=json.dumps([f"c{i}" for i in range(12)])))
    with pytest.raises(DataFileError, match="probabilities"):
        KeywordNet(_with_metadata(tmp_path, classes=json.dumps(["yes", "no", "silence", "unknown"])))
