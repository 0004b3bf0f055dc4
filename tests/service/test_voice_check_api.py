"""The voice check over the API: real takes of yes, no and other words (Google Speech Commands clips in
/work/shared/data/speech_dev, read in place; skipped where it is absent) uploaded one WAV file a request, the
check run, its verdict the same as ``hredm voice check`` gives on the same files, the recordings kept only when
asked and deleted with the user; every bad take refused with its reason and nothing stored; and no session's
proposal touched."""

import io
import time
import wave
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hredm.errors import CapacityError
from hredm.service.settings import Settings
from hredm.service.voice_checks import PendingTakes
from hredm.voice.check import MAX_TAKES
from tests.service.conftest import AUTH, TOKEN

SPEECH = Path("/work/shared/data/speech_dev")
needs_speech = pytest.mark.skipif(not (SPEECH / "yes").is_dir(), reason="no /work/shared/data/speech_dev here")
WAV = {**AUTH, "Content-Type": "audio/wav"}
PLAN = {"yes": 5, "no": 5, "other": 3}


@pytest.fixture
def settings(tmp_path):
    """As the service runs: 64 KiB bodies (a 2 s take is 64,044 bytes)."""
    return Settings(db=tmp_path / "memory.db", api_token=TOKEN, speedup=200, consent_timeout=30)


def wav_bytes(samples, rate=16_000, channels=1, width=2):
    buffer = io.BytesIO()
    with wave.open(buffer, "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(width)
        w.setframerate(rate)
        w.writeframes(np.asarray(samples).astype({1: np.uint8, 2: "<i2", 4: "<i4"}[width]).tobytes())
    return buffer.getvalue()


def tone(seconds, rate=16_000):
    t = np.arange(int(seconds * rate)) / rate
    return (3000 * np.sin(2 * np.pi * 440 * t)).astype(np.int16)


def speech_files():
    """The takes of one check: the first clips of each folder, by name."""
    return {label: sorted((SPEECH / label).glob("*.wav"))[:n] for label, n in PLAN.items()}


def upload(client, user_id, label, body, headers=WAV):
    return client.post(f"/api/users/{user_id}/voice-check/takes?label={label}", content=body, headers=headers)


def pending(client, user_id):
    return client.app.state.services.voice_takes.counts(user_id)


def memory(client):
    return client.app.state.services.memory


def upload_all(client, user_id, files):
    sent = []
    for label, paths in files.items():
        for path in paths:
            body = path.read_bytes()
            answer = upload(client, user_id, label, body)
            assert answer.status_code == 201, answer.text
            sent.append((label, body))
    return sent, answer.json()


def cli_check(files, tmp_path, db, user_id):
    """``hredm voice check`` on the same files (linked, not copied, into the folders it reads), keeping its result
    with another user of the same database."""
    from hredm.cli.main import app

    folder = tmp_path / "takes"
    for label, paths in files.items():
        (folder / label).mkdir(parents=True)
        for path in paths:
            (folder / label / path.name).symlink_to(path)
    result = CliRunner().invoke(app, ["voice", "check", str(folder), "--user", user_id, "--db", str(db)])
    assert result.exit_code == 0, result.output
    return result.output


def without_time(check):
    return {k: v for k, v in check.items() if k != "checked"}


@needs_speech
def test_the_check_over_the_api_is_the_clis_and_answers_no_proposal(client, settings, tmp_path):
    ann = client.post(
        "/api/users", json={"display_name": "Ann", "answering": {"channels": ["voice", "buttons"]}}, headers=AUTH
    ).json()
    assert ann["voice_check"] is None
    # a live session with a proposal open: the check must leave it as it is
    session = client.post("/api/sessions", json={"user_id": ann["id"]}, headers=AUTH).json()
    client.post(f"/api/sessions/{session['id']}/emotion", json={"emotion": "sadness"}, headers=AUTH)
    deadline = time.monotonic() + 10
    while (asked := client.get(f"/api/sessions/{session['id']}", headers=AUTH).json())["proposal"] is None:
        assert time.monotonic() < deadline, "no proposal"
        time.sleep(0.05)
    files = speech_files()
    _, last = upload_all(client, ann["id"], files)
    assert last == {
        "user_id": ann["id"],
        "takes": PLAN,
        "total": 13,
        "max_takes": MAX_TAKES,
        "min_takes": 5,
        "ready": True,
    }
    answer = client.post(f"/api/users/{ann['id']}/voice-check", json={"keep_recordings": False}, headers=AUTH)
    assert answer.status_code == 200, answer.text
    result = answer.json()
    assert set(result) == {
        "takes",
        "heard",
        "yes_threshold",
        "adapted",
        "reasons",
        "only_channel",
        "kept_recordings",
        "checked",
    }
    assert result["takes"] == PLAN and result["kept_recordings"] is False
    assert result["only_channel"] is (result["reasons"] == [])
    # kept with the user, the takes gone, no recording stored
    assert client.get(f"/api/users/{ann['id']}", headers=AUTH).json()["voice_check"] == result
    assert pending(client, ann["id"]) == {"yes": 0, "no": 0, "other": 0}
    assert memory(client).voice_takes(ann["id"]) == [] and memory(client).count("voice_takes") == 0
    # the proposal is still open, unanswered; nothing was recorded
    now = client.get(f"/api/sessions/{session['id']}", headers=AUTH).json()
    assert now["proposal"] == asked["proposal"] and now["asking"] is not None
    assert client.get(f"/api/interactions?user_id={ann['id']}", headers=AUTH).json() == []
    (live,) = client.app.state.services.sessions.live()
    assert not [e for e in live.history if e["type"] == "consent"]
    # a voice listener built from now on hears Ann at her adapted threshold
    assert live._voice_settings().yes_threshold == result["yes_threshold"]
    # the same verdict as hredm voice check on the same files
    bob = client.post("/api/users", json={"display_name": "Bob"}, headers=AUTH).json()
    output = cli_check(files, tmp_path, settings.db, bob["id"])
    assert "verdict: voice" in output
    cli = client.get(f"/api/users/{bob['id']}", headers=AUTH).json()["voice_check"]
    assert without_time(cli) == without_time(result)
    client.post(f"/api/sessions/{session['id']}/control", json={"action": "stop"}, headers=AUTH)


@needs_speech
def test_recordings_are_kept_only_when_asked_and_go_with_the_user(client, user):
    sent, _ = upload_all(client, user["id"], speech_files())
    answer = client.post(f"/api/users/{user['id']}/voice-check", json={"keep_recordings": True}, headers=AUTH)
    assert answer.status_code == 200, answer.text
    assert answer.json()["kept_recordings"] is True
    assert memory(client).voice_takes(user["id"]) == sent  # every take, as sent, in order
    # a later check without keeping them replaces the check and drops the recordings
    upload_all(client, user["id"], speech_files())
    answer = client.post(f"/api/users/{user['id']}/voice-check", json={}, headers=AUTH)
    assert answer.status_code == 200 and answer.json()["kept_recordings"] is False
    assert memory(client).voice_takes(user["id"]) == []
    # kept again, then the user is deleted: the check and the recordings go with them, pending takes too
    upload_all(client, user["id"], speech_files())
    client.post(f"/api/users/{user['id']}/voice-check", json={"keep_recordings": True}, headers=AUTH)
    assert memory(client).count("voice_takes") == 13
    upload(client, user["id"], "yes", speech_files()["yes"][0].read_bytes())
    assert pending(client, user["id"])["yes"] == 1
    assert client.delete(f"/api/users/{user['id']}", headers=AUTH).status_code == 204
    assert memory(client).count("voice_takes") == 0
    assert len(client.app.state.services.voice_takes) == 0
    assert client.get(f"/api/users/{user['id']}", headers=AUTH).status_code == 404


def refused(answer, status, words):
    assert answer.status_code == status, answer.text
    detail = answer.json()["detail"]
    text = detail if isinstance(detail, str) else " ".join(f"{e['loc']} {e['msg']}" for e in detail)
    assert words in text, text


def nothing_stored(client, user_id):
    assert pending(client, user_id) == {"yes": 0, "no": 0, "other": 0}
    assert len(client.app.state.services.voice_takes) == 0
    assert memory(client).user(user_id).voice_check is None
    assert memory(client).count("voice_takes") == 0


@pytest.mark.parametrize(
    ("body", "status", "words"),
    [
        (b"", 422, "the take is empty"),
        (b"hello, this is not a WAV file at all", 422, "not a readable WAV file"),
        (wav_bytes(tone(0.5), rate=44_100), 422, "16 kHz mono 16-bit audio, got 44100 Hz, 1 channel(s), 16-bit"),
        (wav_bytes(tone(0.5), rate=8_000), 422, "got 8000 Hz"),
        (wav_bytes(np.repeat(tone(0.5), 2), channels=2), 422, "got 16000 Hz, 2 channel(s), 16-bit"),
        (wav_bytes(np.full(8000, 128), width=1), 422, "1 channel(s), 8-bit"),
        (wav_bytes(tone(0.5), width=4), 422, "32-bit"),
        (wav_bytes(tone(0.0)), 422, "holds no audio"),
        (wav_bytes(tone(2.04)), 422, "the take is 2.04 s; a take is at most 2 s"),  # under 64 KiB, over 2 s
        (wav_bytes(tone(3.0)), 413, "request body over 65536 bytes"),
        (wav_bytes(tone(1.0))[:20_000], 422, "cut short"),
    ],
    ids=["empty", "not-wav", "44k", "8k", "stereo", "8-bit", "32-bit", "no-audio", "2.04s", "3s", "truncated"],
)
def test_a_bad_take_is_refused_with_its_reason_and_nothing_is_stored(client, user, body, status, words):
    refused(upload(client, user["id"], "yes", body), status, words)
    nothing_stored(client, user["id"])


def test_bad_labels_users_media_and_too_many_takes(client, user):
    take = wav_bytes(tone(0.2))
    refused(upload(client, user["id"], "maybe", take), 422, "'query', 'label'")
    refused(client.post(f"/api/users/{user['id']}/voice-check/takes", content=take, headers=WAV), 422, "label")
    refused(upload(client, "u-nobody", "yes", take), 404, "no user 'u-nobody'")
    refused(upload(client, user["id"], "yes", take, {**AUTH, "Content-Type": "application/json"}), 415, "audio/wav")
    refused(upload(client, user["id"], "yes", take, AUTH), 415, "audio/wav")
    nothing_stored(client, user["id"])
    for i in range(MAX_TAKES):
        assert upload(client, user["id"], ("yes", "no", "other")[i % 3], take).status_code == 201
    refused(upload(client, user["id"], "yes", take), 409, f"already holds {MAX_TAKES} takes")
    assert sum(pending(client, user["id"]).values()) == MAX_TAKES  # the one too many was not added
    assert client.delete(f"/api/users/{user['id']}/voice-check/takes", headers=AUTH).status_code == 204
    nothing_stored(client, user["id"])
    refused(client.delete("/api/users/u-nobody/voice-check/takes", headers=AUTH), 404, "no user")


def test_too_few_takes_keep_what_there_is_and_say_what_is_missing(client, user):
    path = f"/api/users/{user['id']}/voice-check"
    refused(client.post(path, json={}, headers=AUTH), 409, "has 0 yes takes and 0 no takes")
    take = wav_bytes(tone(0.2))
    for label, n in (("yes", 4), ("no", 5), ("other", 1)):
        for _ in range(n):
            assert upload(client, user["id"], label, take).status_code == 201
    refused(client.post(path, json={"keep_recordings": True}, headers=AUTH), 409, "at least 5 yes and 5 no")
    refused(client.post(path, json={}, headers=AUTH), 409, "has 4 yes takes: add more")
    assert pending(client, user["id"]) == {"yes": 4, "no": 5, "other": 1}  # kept, to add more
    assert memory(client).user(user["id"]).voice_check is None
    refused(client.post(path, json={"keep_recordings": "yes"}, headers=AUTH), 422, "keep_recordings")
    refused(client.post(path, json={"keep": True}, headers=AUTH), 422, "keep")
    refused(client.post("/api/users/u-nobody/voice-check", json={}, headers=AUTH), 404, "no user")
    assert pending(client, user["id"]) == {"yes": 4, "no": 5, "other": 1}
    assert memory(client).count("voice_takes") == 0


def test_pending_takes_expire_and_are_bounded_in_users(client, user):
    store = PendingTakes(memory(client), idle_seconds=1.0, max_users=1)
    take = wav_bytes(tone(0.2))
    store.add(user["id"], "yes", take)
    other = client.post("/api/users", json={"display_name": "Cy"}, headers=AUTH).json()
    with pytest.raises(CapacityError, match="voice checks of 1 users are waiting"):
        store.add(other["id"], "yes", take)
    time.sleep(0.6)
    store.add(user["id"], "no", take)  # a take restarts the clock
    time.sleep(0.6)  # 1.2 s after the first take, 0.6 s after the last
    assert store.counts(user["id"]) == {"yes": 1, "no": 1, "other": 0}
    deadline = time.monotonic() + 5
    while len(store):
        assert time.monotonic() < deadline, "the takes did not expire"
        time.sleep(0.05)
    assert store.counts(user["id"]) == {"yes": 0, "no": 0, "other": 0}
    store.add(other["id"], "yes", take)  # room again
    store.close()
    assert len(store) == 0


def test_the_routes_are_documented(client):
    paths = client.get("/openapi.json").json()["paths"]
    upload_doc = paths["/api/users/{user_id}/voice-check/takes"]["post"]
    assert set(upload_doc["requestBody"]["content"]) == {"audio/wav"}
    (label,) = [p for p in upload_doc["parameters"] if p["name"] == "label"]
    assert label["required"] is True and label["schema"]["enum"] == ["yes", "no", "other"]
    assert {"201", "404", "409", "413", "415", "422"} <= set(upload_doc["responses"])
    assert {"204", "404"} <= set(paths["/api/users/{user_id}/voice-check/takes"]["delete"]["responses"])
    assert {"200", "404", "409", "422"} <= set(paths["/api/users/{user_id}/voice-check"]["post"]["responses"])
