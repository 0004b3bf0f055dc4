"""``benchmarks/voice_consent.py --data``: real recordings (a few clips of ``../shared/data/speech_dev``, skipped
where it is absent) and files that cannot be read, counted and named, never a crash."""

import csv
import importlib.util
import re
import sys
import wave
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from hredm.voice.hearing import RATE, read_wav

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data" / "speech_dev"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason="the speech recordings in ../shared are not here")


@pytest.fixture(scope="module")
def benchmark():
    spec = importlib.util.spec_from_file_location("voice_consent", ROOT / "benchmarks" / "voice_consent.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        del sys.modules[spec.name]


def write_wav(path, samples, rate=RATE, channels=1):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(samples.astype("<i2").tobytes())


@pytest.fixture
def data_dir(tmp_path):
    """Two clips of each word folder, 2.5 s of one background recording, and four files that cannot be read."""
    root = tmp_path / "data"
    for folder in ("yes", "no", "other"):
        (root / folder).mkdir(parents=True)
        for path in sorted((DATA / folder).glob("*.wav"))[:2]:
            write_wav(root / folder / path.name, read_wav(path))
    (root / "background_noise").mkdir()
    write_wav(root / "background_noise" / "tap.wav", read_wav(DATA / "background_noise" / "running_tap.wav")[:40_000])
    (root / "yes" / "broken.wav").write_text("not a wav")
    write_wav(root / "no" / "stereo.wav", np.zeros(3200, np.int16), channels=2)
    write_wav(root / "other" / "slow.wav", np.zeros(3200, np.int16), rate=8000)
    write_wav(root / "other" / "empty.wav", np.zeros(0, np.int16))
    return root


@needs_data
def test_every_readable_clip_is_counted_and_every_bad_file_named(benchmark, data_dir, tmp_path, capsys):
    save = tmp_path / "clips.csv"
    benchmark.main(["--data", str(data_dir), "--snr", "10", "--save", str(save)])
    out = capsys.readouterr().out
    assert "skipped 4 file(s) that cannot be read" in out
    for name in ("yes/broken.wav", "no/stereo.wav", "other/slow.wav", "other/empty.wav"):
        assert name in out
    assert "2 one-second clips cut from 1 recordings of background_noise/" in out
    assert "no noise added: 2 yes, 2 no, 2 other, 2 noise" in out
    assert "noise at 10 dB SNR: 2 yes, 2 no, 2 other" in out
    rows = list(csv.DictReader(save.open()))
    assert Counter((r["folder"], r["snr"]) for r in rows) == {
        ("yes", ""): 2, ("no", ""): 2, ("other", ""): 2, ("noise", ""): 2, ("yes", "10.0"): 2, ("no", "10.0"): 2,
        ("other", "10.0"): 2,
    }  # fmt: skip
    assert {r["heard"] for r in rows} <= set(benchmark.HEARD_AS)
    clean = [r for r in rows if not r["snr"]]
    recalled = sum(r["heard"] == "yes" for r in clean if r["folder"] == "yes")
    accepted = sum(r["heard"] == "yes" for r in clean if r["folder"] != "yes")
    assert re.search(rf"yes recall: +\S+ \[.*\] \({recalled}/2\)", out)
    assert re.search(rf"false accept, all: +\S+ \[.*\] \({accepted}/6\)  \(no \+ other \+ noise\)", out)
    assert re.search(r"a no heard as no: +\S+ \[.*\] \(\d/2\)", out)


@needs_data
def test_a_missing_word_folder_is_an_error(benchmark, tmp_path):
    (tmp_path / "yes").mkdir()
    with pytest.raises(SystemExit, match="no no/ folder"):
        benchmark.main(["--data", str(tmp_path)])


def test_noise_is_mixed_at_the_asked_ratio_to_the_speech(benchmark):
    rng = np.random.default_rng(0)
    speech = np.concatenate([np.zeros(4000), 8000 * np.sin(np.arange(8000) / 5), np.zeros(4000)]).astype(np.int16)
    noise = rng.normal(0, 1000, len(speech))
    mixed = benchmark.mix_at(speech, benchmark.speech_power(speech), noise, 10.0)
    added = mixed.astype(np.float64) - speech
    ratio = 10 * np.log10(benchmark.speech_power(speech) / np.mean(added**2))
    assert abs(ratio - 10.0) < 0.1
    assert abs(benchmark.speech_power(speech) - 8000**2 / 2) < 0.05 * 8000**2 / 2  # the active part alone
