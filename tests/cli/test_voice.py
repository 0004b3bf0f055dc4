"""``hredm voice hear``: what the voice channel takes recordings for; bad paths and files get clear errors."""

import shutil
import wave

import numpy as np
import pytest
from typer.testing import CliRunner

from hredm.cli.main import app

runner = CliRunner()


def write_wav(path, samples, rate=16_000):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(samples.astype("<i2").tobytes())


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_a_folder_of_recordings_is_heard(tmp_path):
    from hredm.voice.samples import espeak

    gap = np.zeros(8000, np.int16)
    write_wav(tmp_path / "a.wav", np.concatenate([gap, espeak("yes", "en-us+f2", 150, 50), gap]))
    write_wav(tmp_path / "b.wav", np.concatenate([gap, espeak("maybe", "en-us+f2", 150, 50), gap]))
    write_wav(tmp_path / "c.wav", np.zeros(16000, np.int16))
    result = runner.invoke(app, ["voice", "hear", str(tmp_path)])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith("a.wav: yes") and lines[1].startswith("b.wav: unclear")
    assert lines[2] == "c.wav: no speech found"


def test_bad_recordings_get_clear_errors(tmp_path):
    result = runner.invoke(app, ["voice", "hear", str(tmp_path / "missing.wav")])
    assert result.exit_code == 1 and "no such file or folder" in result.output
    result = runner.invoke(app, ["voice", "hear", str(tmp_path)])
    assert result.exit_code == 1 and "no .wav files" in result.output
    write_wav(tmp_path / "cd.wav", np.zeros(4410, np.int16), rate=44_100)
    result = runner.invoke(app, ["voice", "hear", str(tmp_path / "cd.wav")])
    assert result.exit_code == 1 and "expected 16 kHz mono 16-bit audio, got 44100 Hz" in result.output


def fake_set(path, n=400, seed=0):
    """A set in the shape ``hredm voice train --cache`` writes (random features: enough to choose thresholds on)."""
    rng = np.random.default_rng(seed)
    x = np.clip(rng.standard_normal((n, 40, 160)) * 0.3 - 0.5, -1, 0).astype(np.float32)
    y = np.arange(n) % 4
    np.savez(path, x_fit=x, y_fit=y, x_held=x, y_held=y)
    np.savez(path.with_name(f"{path.stem}-engines3.npz"), x_fit=x[:5], y_fit=y[:5], x_held=x[:5], y_held=y[:5])


def test_an_ensemble_of_models_is_one_model_the_recogniser_loads(tmp_path):
    pytest.importorskip("onnx")
    from hredm.voice.word_net import WEIGHTS, WordNet

    fake_set(tmp_path / "set.npz")
    out = tmp_path / "both.onnx"
    result = runner.invoke(
        app, ["voice", "ensemble", str(WEIGHTS), str(WEIGHTS), "--cache", str(tmp_path / "set.npz"), "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert "thresholds: yes" in result.output and out.is_file()
    one, both = WordNet(), WordNet(out)
    assert both.inputs == "mel+floor" and len(both.info["members"]) == 2  # type: ignore[arg-type]
    word = (np.random.default_rng(1).standard_normal(8000) * 3000).astype(np.int16)
    assert both.scores(word).yes == pytest.approx(one.scores(word).yes, abs=1e-6)  # the mean of two the same


def test_an_ensemble_needs_two_models_and_their_set(tmp_path):
    from hredm.voice.word_net import WEIGHTS

    out = tmp_path / "both.onnx"
    result = runner.invoke(
        app, ["voice", "ensemble", str(WEIGHTS), "--cache", str(tmp_path / "s.npz"), "--out", str(out)]
    )
    assert result.exit_code == 1 and "needs at least two models, got 1" in result.output
    result = runner.invoke(
        app, ["voice", "ensemble", str(WEIGHTS), str(WEIGHTS), "--cache", str(tmp_path / "s.npz"), "--out", str(out)]
    )
    assert result.exit_code == 1 and "no such set" in result.output
    (tmp_path / "junk.onnx").write_bytes(b"junk")
    fake_set(tmp_path / "s.npz")
    result = runner.invoke(
        app, ["voice", "ensemble", str(WEIGHTS), str(tmp_path / "junk.onnx"), "--cache", str(tmp_path / "s.npz"),
              "--out", str(out)],
    )  # fmt: skip
    assert result.exit_code == 1 and "not a readable ONNX model" in result.output
    (tmp_path / "s.npz").write_bytes(b"not a set")
    result = runner.invoke(
        app, ["voice", "ensemble", str(WEIGHTS), str(WEIGHTS), "--cache", str(tmp_path / "s.npz"), "--out", str(out)]
    )
    assert result.exit_code == 1 and "not a set of hredm voice train" in result.output
    fake_set(tmp_path / "s.npz", n=120)  # 30 clips of yes: too few to choose a threshold on
    result = runner.invoke(
        app, ["voice", "ensemble", str(WEIGHTS), str(WEIGHTS), "--cache", str(tmp_path / "s.npz"), "--out", str(out)]
    )
    assert result.exit_code == 1 and "too few held-out clips to choose the yes threshold" in result.output
    fake_set(tmp_path / "s.npz")
    with np.load(tmp_path / "s.npz") as saved:
        x, y = saved["x_held"].copy(), saved["y_held"]
    x[3, 0, 0] = np.nan
    np.savez(tmp_path / "s.npz", x_fit=x, y_fit=y, x_held=x, y_held=y)
    result = runner.invoke(
        app, ["voice", "ensemble", str(WEIGHTS), str(WEIGHTS), "--cache", str(tmp_path / "s.npz"), "--out", str(out)]
    )
    assert result.exit_code == 1 and "not finite" in result.output
    np.savez(tmp_path / "s.npz", x_fit=x, y_fit=y, x_held=x[:, :, :100], y_held=y)
    result = runner.invoke(
        app, ["voice", "ensemble", str(WEIGHTS), str(WEIGHTS), "--cache", str(tmp_path / "s.npz"), "--out", str(out)]
    )
    assert result.exit_code == 1 and "held-out clips of shape (400, 40, 100)" in result.output
    assert not out.exists()  # nothing half-written


def test_a_model_is_copied_with_other_thresholds_and_bad_ones_are_refused(tmp_path):
    pytest.importorskip("onnx")
    from hredm.voice.word_net import WEIGHTS, WordNet

    out = tmp_path / "low.onnx"
    result = runner.invoke(app, ["voice", "threshold", str(WEIGHTS), "--yes", "0.5", "--why", "replay", "--out",
                                 str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    shipped, low = WordNet(), WordNet(out)
    assert low.yes_threshold == 0.5 and low.no_threshold == shipped.no_threshold
    before = shipped.info.get("thresholds_changed", [])
    assert low.info["thresholds_changed"] == [  # the ones before are kept, with why
        *before,  # type: ignore[misc]
        {"before": {"yes": shipped.yes_threshold, "no": shipped.no_threshold}, "why": "replay"},
    ]
    word = (np.random.default_rng(1).standard_normal(8000) * 3000).astype(np.int16)
    assert low.scores(word) == shipped.scores(word)  # the same network
    again = tmp_path / "again.onnx"
    for args, message in (
        (["--yes", "0.3"], "the yes threshold must be in [0.5, 1), got 0.3"),
        (["--no", "1"], "the no threshold must be in [0.5, 1), got 1.0"),
        ([], "give a yes threshold, a no threshold, or both"),
    ):
        result = runner.invoke(app, ["voice", "threshold", str(WEIGHTS), *args, "--out", str(again)])
        assert result.exit_code == 1 and message in result.output, result.output
    (tmp_path / "junk.onnx").write_bytes(b"junk")
    result = runner.invoke(app, ["voice", "threshold", str(tmp_path / "junk.onnx"), "--yes", "0.9", "--out", str(out)])
    assert result.exit_code == 1 and "not a readable ONNX model" in result.output
    assert not again.exists() and WordNet(out).yes_threshold == 0.5  # nothing written, nothing lost
