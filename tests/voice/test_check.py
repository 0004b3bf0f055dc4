"""The per-user voice check (``voice/check.py``): its threshold, its leave-one-out, its verdict, and the CLI on
real recordings, with bad folders refused before anything is kept."""

import wave
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hredm.cli.main import app
from hredm.errors import ConfigError
from hredm.memory.store import Memory
from hredm.voice.check import FLOOR, MARGIN, VoiceCheck, check_voice, fit_threshold

SPEECH = Path(__file__).resolve().parents[3] / "shared" / "data" / "speech_dev"
runner = CliRunner()


def takes_scored(yes, no, other=()):
    """Takes whose first sample is their p(yes) in thousandths, and a ``hear`` that says yes at a threshold."""
    n = iter(range(1, 1000))

    def clip(p):  # each take a recording of its own: the second sample numbers it
        take = np.full(1600, int(p * 1000), np.int16)
        take[1] = next(n)
        return take

    takes = {"yes": [clip(p) for p in yes], "no": [clip(p) for p in no], "other": [clip(p) for p in other]}

    def hear(samples, threshold):
        p = samples[0] / 1000
        if p >= (0.8 if threshold is None else threshold):
            return "yes", p
        return ("no" if p <= 0.15 else "unclear"), p

    return takes, hear


def test_the_population_setting_stands_where_it_hears_every_yes():
    takes, hear = takes_scored([0.9, 0.95, 0.99, 0.85, 0.9], [0.1] * 5, [0.2, 0.3])
    check = check_voice(takes, hear, 0.8, "now")
    assert check.yes_threshold is None and check.adapted is None and check.only_channel
    assert check.heard["yes"]["yes"] == 5 and check.heard["no"]["yes"] == 0


def test_a_quiet_yes_gets_a_threshold_under_it_and_above_every_non_yes_never_under_the_floor():
    takes, hear = takes_scored([0.7, 0.72, 0.9, 0.75, 0.71], [0.1] * 5, [0.4])
    check = check_voice(takes, hear, 0.8, "now")
    assert check.yes_threshold == pytest.approx(0.7 - MARGIN)
    assert check.adapted["yes"]["yes"] == 5 and check.only_channel  # leave-one-out: each fitted without it
    assert fit_threshold([0.3, 0.55], [0.1], 0.8) == FLOOR  # the floor holds however quiet the yes
    assert fit_threshold([0.3, 0.4], [0.1], 0.8) is None  # and under it nothing is heard: no threshold
    assert fit_threshold([0.7], [0.72], 0.8) is None  # a non-yes louder than the yes: no threshold below 0.8 helps


def test_a_non_yes_as_sure_as_the_yeses_wins_and_leave_one_out_finds_what_a_threshold_would_cost():
    takes, hear = takes_scored([0.6, 0.9, 0.9, 0.9, 0.9], [0.62, 0.1, 0.1, 0.1, 0.1])
    check = check_voice(takes, hear, 0.8, "now")
    # Above the no of 0.62 the quiet yes is not heard either: no threshold, and the missed yes is said.
    assert check.yes_threshold is None and "1 of 5 yes takes not heard as yes" in check.reasons
    takes, hear = takes_scored([0.6, 0.9, 0.9, 0.9, 0.9], [0.55, 0.1, 0.1, 0.1, 0.1])
    check = check_voice(takes, hear, 0.8, "now")
    assert check.yes_threshold == pytest.approx(0.6)  # above the no by the margin, at the quiet yes
    # Leave-one-out: fitted without the quiet yes, no threshold (it is missed); fitted without the no of 0.55,
    # the threshold (0.55) would take it (a false yes). Both are said.
    assert check.adapted["yes"]["yes"] == 4 and check.adapted["no"]["yes"] == 1 and not check.only_channel
    assert "1 no or other take(s) heard as yes (a yes nobody gave)" in check.reasons
    # One yes far below the rest: fitted without it the threshold stays high, so leave-one-out misses it.
    takes, hear = takes_scored([0.55, 0.9, 0.9, 0.9, 0.9], [0.1] * 5)
    check = check_voice(takes, hear, 0.8, "now")
    assert check.yes_threshold == pytest.approx(0.5) and check.adapted["yes"]["yes"] == 4 and not check.only_channel


def test_a_check_needs_five_yes_and_five_no_takes_of_sixteen_bit_audio():
    takes, hear = takes_scored([0.9] * 4, [0.1] * 5)
    with pytest.raises(ConfigError, match="at least 5 yes takes, got 4"):
        check_voice(takes, hear, 0.8, "now")
    takes, hear = takes_scored([0.9] * 5, [0.1] * 5)
    with pytest.raises(ConfigError, match="takes are yes, no, other; got maybe"):
        check_voice({**takes, "maybe": takes["no"]}, hear, 0.8, "now")
    takes["no"][0] = takes["no"][0].astype(np.float32)
    with pytest.raises(ConfigError, match="no take 1 must be one channel of 16-bit samples"):
        check_voice(takes, hear, 0.8, "now")
    takes, hear = takes_scored([0.9] * 5, [0.1] * 5)
    takes["yes"][4] = takes["yes"][0].copy()  # one recording given twice is one take
    with pytest.raises(ConfigError, match="yes take 5 is the same recording as yes take 1"):
        check_voice(takes, hear, 0.8, "now")
    takes, hear = takes_scored([0.9] * 5, [0.5] * 5)  # noes nobody heard (silence, hiss) prove nothing
    assert "5 of 5 no takes not heard as no" in check_voice(takes, hear, 0.8, "now").reasons


def test_a_check_survives_its_json():
    takes, hear = takes_scored([0.7, 0.72, 0.9, 0.75, 0.71], [0.1] * 5)
    check = check_voice(takes, hear, 0.8, "2026-12-23T10:00:00+00:00", keep=True)
    assert VoiceCheck.from_json(check.to_json()) == check and VoiceCheck.from_json(None) is None


def link_takes(folder, counts):
    for label, n in counts.items():
        (folder / label).mkdir(parents=True)
        for source in sorted((SPEECH / label).glob("*.wav"))[:n]:
            (folder / label / source.name).symlink_to(source)


@pytest.mark.skipif(not SPEECH.is_dir(), reason="../shared/data/speech_dev is not here")
def test_the_cli_checks_real_recordings_and_keeps_the_verdict_not_the_recordings(tmp_path):
    link_takes(tmp_path / "ann", {"yes": 5, "no": 5, "other": 3})
    memory = Memory(tmp_path / "hredm.db")
    ann = memory.create_user("Ann")
    memory.close()
    result = runner.invoke(
        app, ["voice", "check", str(tmp_path / "ann"), "--user", ann.id, "--db", str(tmp_path / "hredm.db")]
    )
    assert result.exit_code == 0, result.output
    assert result.output.startswith("yes: 5 takes, heard as") and "verdict: voice" in result.output
    assert "(not the recordings)" in result.output
    memory = Memory(tmp_path / "hredm.db")
    kept = memory.user(ann.id).voice_check
    assert kept is not None and kept.takes == {"yes": 5, "no": 5, "other": 3} and memory.voice_takes(ann.id) == []
    memory.close()
    result = runner.invoke(
        app, ["voice", "check", str(tmp_path / "ann"), "--user", ann.id, "--db", str(tmp_path / "hredm.db"), "--keep"]
    )
    assert result.exit_code == 0, result.output
    memory = Memory(tmp_path / "hredm.db")
    assert [label for label, _ in memory.voice_takes(ann.id)] == ["yes"] * 5 + ["no"] * 5 + ["other"] * 3
    assert memory.voice_takes(ann.id)[0][1].startswith(b"RIFF")
    memory.close()


def test_bad_folders_and_options_are_refused_before_anything_is_kept(tmp_path):
    memory = Memory(tmp_path / "hredm.db")
    ann = memory.create_user("Ann")
    memory.close()
    db = ["--user", ann.id, "--db", str(tmp_path / "hredm.db")]
    result = runner.invoke(app, ["voice", "check", str(tmp_path / "none"), *db])
    assert result.exit_code == 1 and "no such folder" in result.output
    (tmp_path / "ann" / "yes").mkdir(parents=True)
    result = runner.invoke(app, ["voice", "check", str(tmp_path / "ann"), *db])
    assert result.exit_code == 1 and "no: missing" in result.output.replace(str(tmp_path / "ann") + "/", "")
    (tmp_path / "ann" / "no").mkdir()
    (tmp_path / "ann" / "yes" / "1.wav").write_bytes(b"not a wav")
    result = runner.invoke(app, ["voice", "check", str(tmp_path / "ann"), *db])
    assert result.exit_code == 1 and "1.wav" in result.output and "not a readable WAV file" in result.output
    with wave.open(str(tmp_path / "ann" / "yes" / "1.wav"), "wb") as w:
        w.setnchannels(1), w.setsampwidth(2), w.setframerate(16_000)
        w.writeframes(np.zeros(16_000, "<i2").tobytes())
    result = runner.invoke(app, ["voice", "check", str(tmp_path / "ann"), *db])
    assert result.exit_code == 1 and "at least 5 yes takes, got 1" in result.output
    result = runner.invoke(app, ["voice", "check", str(tmp_path / "ann"), "--keep"])
    assert result.exit_code == 1 and "--keep keeps the recordings with a user" in result.output
    result = runner.invoke(app, ["voice", "check", str(tmp_path / "ann"), "--user", ann.id])
    assert result.exit_code == 1 and "--user and --db go together" in result.output
    result = runner.invoke(
        app, ["voice", "check", str(tmp_path / "ann"), "--user", ann.id, "--db", str(tmp_path / "x.db")]
    )
    assert result.exit_code == 1 and "database not found" in result.output and not (tmp_path / "x.db").exists()
    memory = Memory(tmp_path / "hredm.db")
    assert memory.user(ann.id).voice_check is None and memory.voice_takes(ann.id) == []
    memory.close()
