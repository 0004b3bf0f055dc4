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
    from hredm.interaction.voice_samples import espeak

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
