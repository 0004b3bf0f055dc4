"""Consent channels through the service: a user's settings over the API (bad ones refused, nothing changed),
espeak-ng's voice saying yes and no into the session WebSocket, malformed audio, a switch press outside the
answer window, the per-user answer time, and more time."""

import json
import shutil
import time

import numpy as np
import pytest

from tests.service.conftest import AUTH, ws_url
from tests.service.test_api import until

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")


def make_user(client, **answering):
    response = client.post("/api/users", json={"display_name": "Di", "answering": answering}, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()


def start(client, user_id):
    response = client.post("/api/sessions", json={"user_id": user_id}, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()


def propose(ws, kind):
    """The user is sad, so the robot proposes: the first event of ``kind`` after (``proposal``, ``answer_time``)."""
    ws.send_text(json.dumps({"type": "emotion", "emotion": "sadness"}))
    return until(ws, kind)[0]


def speak_into(ws, text):
    """``text`` into the socket as the console sends it: after the proposal is shown, a quarter second of audio
    every quarter second. (Sent all at once, the audio would claim to have begun before the proposal: an
    utterance is dated back from when its audio arrived, and speech begun before a proposal answers nothing.)"""
    time.sleep(0.2)  # a person starts to answer after the proposal appears
    for chunk in pcm(text):
        ws.send_bytes(chunk)
        time.sleep(0.25)


def voice_session(client, answer_seconds=10):
    """A session of a user who answers by voice: its REST view, and the live session itself."""
    user = make_user(client, channels=["voice"], answer_seconds=answer_seconds)
    session = start(client, user["id"])
    (live,) = [s for s in client.app.state.services.sessions.live() if s.id == session["id"]]
    return session, live


def pcm(text):
    from hredm.voice.hearing import RATE
    from hredm.voice.samples import espeak

    lead = np.zeros(3 * RATE // 2, np.int16)  # a yes at once when a stream starts is unclear (what came before?)
    audio = np.concatenate([lead, espeak(text, "en-us+f2", 150, 50), np.zeros(3 * RATE // 2, np.int16)])
    data = audio.astype("<i2").tobytes()
    # a fresh stream, as the console's microphone starts one ("PCM0"), and goes on ("PCM1"); a yes is decided once
    # a second more of the stream has come
    return [(b"PCM1" if i else b"PCM0") + data[i : i + 8000] for i in range(0, len(data), 8000)]


def test_answering_settings_round_trip_and_bad_ones_change_nothing(client):
    user = make_user(client, channels=["voice", "switch"], answer_seconds=40, switch_no=["Escape"])
    assert user["answering"] == {
        "channels": ["voice", "switch"],
        "answer_seconds": 40.0,
        "switch_yes": ["Space", "Enter"],
        "switch_no": ["Escape"],
    }
    for bad, message in [
        ({"channels": []}, "at least 1"),
        ({"channels": ["telepathy"]}, "channels"),
        ({"channels": ["voice", "voice"]}, "listed twice"),
        ({"answer_seconds": 2}, "5 to 300 seconds"),
        ({"answer_seconds": 1e308}, "5 to 300 seconds"),
        ({"answer_seconds": "20"}, "expected a number"),
        ({"switch_yes": ["<script>"]}, "pattern"),
    ]:
        response = client.patch(f"/api/users/{user['id']}", json={"answering": bad}, headers=AUTH)
        assert response.status_code == 422 and message in response.text, (bad, response.text)
    # valid by the schema, but contradicting itself or the stored settings: a 409 that says why
    for bad in ({"switch_yes": ["Space"], "switch_no": ["Space"]}, {"switch_no": ["Enter"]}):
        response = client.patch(f"/api/users/{user['id']}", json={"answering": bad}, headers=AUTH)
        assert response.status_code == 409 and "both yes and no" in response.text, (bad, response.text)
    assert client.get(f"/api/users/{user['id']}", headers=AUTH).json()["answering"] == user["answering"]
    changed = client.patch(f"/api/users/{user['id']}", json={"answering": {"channels": ["nod"]}}, headers=AUTH)
    assert changed.json()["answering"]["channels"] == ["nod"]


@needs_espeak
def test_a_spoken_yes_and_no_into_the_websocket_are_recorded_with_their_channel(client):
    user = make_user(client, channels=["voice"])
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        propose(ws, "answer_time")
        speak_into(ws, "no")
        record, seen = until(ws, "interaction")
        assert record["accepted"] is False and record["consent_via"] == "voice"
        assert any(e["type"] == "heard" and e["answer"] == "no" for e in seen)
        propose(ws, "answer_time")
        speak_into(ws, "yes")
        consent, _ = until(ws, "consent")
        assert consent["consent"] == "accepted" and consent["via"] == "voice"


@needs_espeak
def test_other_words_ask_again_and_never_accept(client):
    user = make_user(client, channels=["voice"], answer_seconds=30)
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        propose(ws, "answer_time")
        for text in ("maybe", "hello"):
            speak_into(ws, text)
            if text == "maybe":
                again, _ = until(ws, "ask_again")
                assert "not a clear yes or no" in again["heard"]  # why, as the console shows it
        record, seen = until(ws, "interaction")
    assert record["accepted"] is False and record["consent_via"] == "unclear"
    assert not any(e["type"] == "outcome" for e in seen)


def test_malformed_audio_and_audio_from_a_user_who_does_not_speak_get_errors(client):
    talker = make_user(client, channels=["voice"])
    session = start(client, talker["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_bytes(b"PCM1" + b"\x00\x01\x02")  # half a sample
        error, _ = until(ws, "error")
        assert "whole 16-bit samples" in error["detail"]
        ws.send_bytes(b"PCM1" + b"\x00" * 40_000)  # over a second
        error, _ = until(ws, "error")
        assert "at most one second" in error["detail"]
        ws.send_bytes(b"PCM1" + np.full(4000, 32767, np.int16).tobytes())  # still works after the errors
    client.post(f"/api/sessions/{session['id']}/control", json={"action": "stop"}, headers=AUTH)
    clicker = make_user(client, channels=["buttons"])
    session = start(client, clicker["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_bytes(b"PCM1" + b"\x00\x00" * 1600)
        error, _ = until(ws, "error")
        assert "does not answer by voice" in error["detail"]


def test_a_switch_press_outside_the_answer_window_answers_nothing_and_inside_it_does(client):
    user = make_user(client, channels=["switch"], switch_no=["Escape"])
    session = start(client, user["id"])
    sid = session["id"]
    outside = client.post(f"/api/sessions/{sid}/switch", json={"key": "Space", "proposal": 1}, headers=AUTH)
    assert outside.status_code == 409 and "nothing is being asked" in outside.json()["detail"]
    with client.websocket_connect(ws_url(client, sid)) as ws:
        ws.receive_json()
        proposal = propose(ws, "proposal")
        click = client.post(
            f"/api/sessions/{sid}/consent", json={"accept": True, "proposal": proposal["id"]}, headers=AUTH
        )
        assert click.status_code == 409 and "does not answer by click" in click.json()["detail"]
        wrong = client.post(f"/api/sessions/{sid}/switch", json={"key": "x", "proposal": proposal["id"]}, headers=AUTH)
        assert wrong.status_code == 409 and "not one of this user's switch keys" in wrong.json()["detail"]
        ws.send_text(json.dumps({"type": "switch", "key": "Escape", "proposal": proposal["id"]}))
        record, _ = until(ws, "interaction")
    assert record["accepted"] is False and record["consent_via"] == "switch"


def test_the_users_answer_time_counts_and_more_time_extends_it(client):
    user = make_user(client, channels=["buttons"], answer_seconds=5)
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        proposal = propose(ws, "proposal")
        assert proposal["answer_seconds"] == 5
        started = time.monotonic()
        until(ws, "answer_time")
        ws.send_text(json.dumps({"type": "extend", "seconds": 2, "proposal": proposal["id"]}))
        extended, _ = until(ws, "answer_time")
        assert 6 < extended["seconds_left"] <= 7.1
        record, _ = until(ws, "interaction")
    assert record["consent_via"] == "timeout" and 6.5 < time.monotonic() - started < 9


def test_a_change_to_one_answering_setting_keeps_the_others(client):
    user = make_user(client, channels=["switch"], answer_seconds=120, switch_yes=["F1"], switch_no=["Escape"])
    changed = client.patch(
        f"/api/users/{user['id']}", json={"answering": {"channels": ["switch", "buttons"]}}, headers=AUTH
    ).json()["answering"]
    assert changed == {**user["answering"], "channels": ["switch", "buttons"]}
    changed = client.patch(
        f"/api/users/{user['id']}", json={"answering": {"switch_no": ["Space"]}}, headers=AUTH
    ).json()["answering"]
    assert changed["switch_yes"] == ["F1"] and changed["switch_no"] == ["Space"]


@needs_espeak
def test_a_yes_begun_before_the_proposal_answers_nothing_even_sent_in_one_chunk(client):
    """Found by the second review: speech is dated by the stream's own clock, not by when its chunk arrived."""
    from hredm.voice.hearing import RATE
    from hredm.voice.samples import espeak

    user = make_user(client, channels=["voice"], answer_seconds=10)
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        propose(ws, "proposal")
        time.sleep(0.3)
        second = np.zeros(RATE, np.int16)
        yes = espeak("yes", "en-us+f2", 150, 50)
        second[: len(yes)] = yes[:RATE]  # "yes" at the start of one second of audio: begun 0.7 s before it arrived
        ws.send_bytes(b"PCM1" + second.tobytes())
        ws.send_bytes(b"PCM1" + np.zeros(RATE, np.int16).tobytes())
        for _ in range(8):  # then the stream goes on as it is said: a yes is decided once it shows its pace
            time.sleep(0.25)
            ws.send_bytes(b"PCM1" + np.zeros(RATE // 4, np.int16).tobytes())
        heard, _ = until(ws, "heard")
        record, _ = until(ws, "interaction")
    assert heard["answer"] == "yes" and heard["proposal"] is None  # heard, and taken as said before
    assert record["accepted"] is False and record["consent_via"] == "timeout"


@needs_espeak
def test_a_yes_held_up_on_the_network_and_sent_after_the_proposal_answers_nothing(client):
    """Found by a hostile review: quarter-second chunks held up by a stalled network and then sent in a burst were
    each dated by their arrival, so a yes said before the proposal appeared seemed said after it."""
    from hredm.voice.hearing import RATE
    from hredm.voice.samples import espeak

    user = make_user(client, channels=["voice"], answer_seconds=8)
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        audio = np.zeros(5 * RATE, np.int16)
        yes = espeak("yes", "en-us+f2", 150, 50)
        audio[int(1.6 * RATE) : int(1.6 * RATE) + len(yes)] = yes  # said 1.6 s into the stream
        chunks = [audio[i : i + 4000].astype("<i2").tobytes() for i in range(0, len(audio), 4000)]
        began = time.monotonic()
        for i, chunk in enumerate(chunks[:6]):  # the first 1.5 s arrive as they are said
            time.sleep(0.25)
            ws.send_bytes((b"PCM1" if i else b"PCM0") + chunk)
        time.sleep(max(0.0, began + 2.0 - time.monotonic()))  # the network stalls; the yes is said meanwhile
        propose(ws, "answer_time")  # the proposal appears after the yes was said
        time.sleep(max(0.0, began + 5.0 - time.monotonic()))
        for chunk in chunks[6:]:  # everything held up arrives at once
            ws.send_bytes(b"PCM1" + chunk)
        for _ in range(8):  # then the stream goes on live
            time.sleep(0.25)
            ws.send_bytes(b"PCM1" + np.zeros(RATE // 4, np.int16).tobytes())
        heard, _ = until(ws, "heard")
        record, _ = until(ws, "interaction")
    # taken as said before the proposal, and as audio that came late (either alone answers nothing)
    assert heard["answer"] is None and "late" in heard["reason"] and heard["proposal"] is None
    assert record["accepted"] is False and record["consent_via"] == "timeout"


@needs_espeak
def test_a_not_on_one_microphone_and_a_yes_on_the_other_are_no_yes(client):
    """Found by a hostile review: each microphone's stream alone saw a lone yes ("not" said to the console, "yes"
    heard by the robot's microphone a moment after). The robot's stream is fed here as its messages are."""
    from hredm.voice.hearing import RATE
    from hredm.voice.samples import espeak

    session, live = voice_session(client)
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        propose(ws, "answer_time")
        time.sleep(0.2)
        console = pcm("not")  # 1.5 s of silence, "not", 1.5 s of silence
        said = 1.5 + len(espeak("not", "en-us+f2", 150, 50)) / RATE + 0.3  # the robot hears "yes" 0.3 s after
        robot = np.zeros(int(said * RATE) + RATE * 3, np.int16)
        yes = espeak("yes", "en-us+f2", 150, 50)
        robot[int(said * RATE) : int(said * RATE) + len(yes)] = yes
        robot_bytes = robot.astype("<i2").tobytes()
        for i in range(len(robot_bytes) // 8000):  # a quarter second of each stream, every quarter second
            if i < len(console):
                ws.send_bytes(console[i])
            live.hear(robot_bytes[i * 8000 : (i + 1) * 8000], source="robot", new_stream=i == 0)
            time.sleep(0.25)
        record, seen = until(ws, "interaction")
    yeses = [e for e in seen if e["type"] == "heard" and (e["scores"] or {"yes": 0})["yes"] > 0.5]
    assert yeses and all(e["kind"] == "unclear" and "after other speech" in e["reason"] for e in yeses), yeses
    assert record["accepted"] is False
    assert not any(e["type"] == "consent" and e["consent"] == "accepted" for e in seen)


@needs_espeak
def test_a_not_on_the_robot_and_a_yes_on_a_console_a_second_behind_are_no_yes(client):
    """Found by a hostile review: each stream's dates are bounds off by its own delay; a console whose audio came a
    steady second late had its yes dated a second late, and the robot's "not" 0.3 s before it seemed long done."""
    from hredm.voice.hearing import RATE
    from hredm.voice.samples import espeak

    session, live = voice_session(client)
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        propose(ws, "answer_time")
        time.sleep(0.2)
        nope, yes = espeak("not", "en-us+f2", 150, 50), espeak("yes", "en-us+f2", 150, 50)
        robot, console = np.zeros(6 * RATE, np.int16), np.zeros(6 * RATE, np.int16)
        robot[RATE // 2 : RATE // 2 + len(nope)] = nope
        said = RATE // 2 + len(nope) + int(0.3 * RATE)  # the yes, into the console, 0.3 s after the robot's "not"
        console[said : said + len(yes)] = yes
        quarters = [(robot[i : i + RATE // 4], console[i : i + RATE // 4]) for i in range(0, len(robot), RATE // 4)]
        for i in range(len(quarters) + 4):  # the console's audio comes a second behind the robot's
            if i < len(quarters):
                live.hear(quarters[i][0].astype("<i2").tobytes(), source="robot")
            if i >= 4:
                ws.send_bytes((b"PCM0" if i == 4 else b"PCM1") + quarters[i - 4][1].astype("<i2").tobytes())
            time.sleep(0.25)
        record, seen = until(ws, "interaction")
    yeses = [e for e in seen if e["type"] == "heard" and (e["scores"] or {"yes": 0})["yes"] > 0.5]
    assert yeses and all(e["kind"] == "unclear" and "another microphone" in e["reason"] for e in yeses), yeses
    assert record["accepted"] is False


@needs_espeak
def test_a_yes_right_after_sound_heard_while_the_browser_spoke_is_unclear(client):
    """Found by a hostile review: the browser sends silence while it speaks, and a "not" said over the robot's
    voice was lost with it; a yes right after then seemed alone. What is marked ``PCM2`` is heard as silence, and
    as lost audio where it held sound."""
    from hredm.voice.hearing import RATE

    user = make_user(client, channels=["voice"], answer_seconds=10)
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        propose(ws, "answer_time")
        voice = (np.sin(np.arange(RATE // 4) / 5) * 8000).astype(np.int16).tobytes()  # the browser's own voice
        for i in range(8):  # 2 s of it, heard as silence (lost audio: a "not" may be under it)
            ws.send_bytes((b"PCM0" + bytes(len(voice))) if i == 0 else (b"PCM2" + voice))
            time.sleep(0.25)
        for chunk in pcm("yes")[4:]:  # the yes begins 0.5 s after the browser stopped speaking
            ws.send_bytes(chunk)
            time.sleep(0.25)
        heard, _ = until(ws, "heard")
        record, _ = until(ws, "interaction")
    assert heard["answer"] is None and "after lost audio" in heard["reason"]
    assert record["accepted"] is False


def test_many_new_streams_build_one_listener_and_a_bad_one_changes_nothing(client, monkeypatch):
    """Found by a hostile review: every ``PCM0`` built a listener (its models loaded on the event loop) and a bad
    one replaced the stream before it was refused."""
    from hredm.service import session as session_module

    built = []

    class Counting(session_module.VoiceListener):
        def __init__(self, *args, **kwargs):
            built.append(self)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(session_module, "VoiceListener", Counting)
    user = make_user(client, channels=["voice"], answer_seconds=10)
    session = start(client, user["id"])
    (live,) = [s for s in client.app.state.services.sessions.live() if s.id == session["id"]]
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        for _ in range(100):
            ws.send_bytes(b"PCM0" + bytes(2))
        ws.send_bytes(b"PCM0")  # empty: refused
        error, _ = until(ws, "error")
        assert "empty" in error["detail"]
        assert client.get(f"/api/sessions/{session['id']}", headers=AUTH).status_code == 200
    assert len(built) == 1 and list(live.voices) == ["console"]


def test_a_nod_counts_only_if_all_its_motion_came_after_the_proposal(client, monkeypatch):
    """Through a camera session: a nod the detector reports just after the proposal, but whose motion began before
    it, answers nothing; one that began after accepts, recorded as a nod. (The gesture reports are injected into
    the real pipeline's results: nodding photographs are not at hand.)"""
    from dataclasses import replace

    from hredm.emotions import Emotion
    from hredm.interaction.engine import Reading
    from hredm.perception.gestures import Gesture, GestureEvent
    from tests.service.test_api import jpeg

    user = make_user(client, channels=["nod"])
    session = client.post("/api/sessions", json={"user_id": user["id"], "mode": "camera"}, headers=AUTH).json()
    (live,) = [s for s in client.app.state.services.sessions.live() if s.id == session["id"]]
    reported: list[GestureEvent] = []
    real = live.pipeline.process
    monkeypatch.setattr(live.pipeline, "process", lambda frame: replace(real(frame), gestures=list(reported)))
    blank = jpeg(np.full((120, 160, 3), 128, np.uint8))
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        live.channel.push_reading(Reading(Emotion.SADNESS, 0.95))
        until(ws, "proposal")
        shown = live.channel.offered_at - live._started
        window = live.pipeline.config.gestures.window
        reported[:] = [GestureEvent(Gesture.NOD, 1, 0.9, shown + window / 2, 3)]  # began before it was shown
        ws.send_bytes(blank)
        until(ws, "faces")
        assert live.channel.asking is not None and live.state()["asking"] is not None
        reported[:] = [GestureEvent(Gesture.NOD, 1, 0.9, shown + window + 0.2, 3)]
        ws.send_bytes(blank)
        consent, _ = until(ws, "consent")
    assert consent["consent"] == "accepted" and consent["via"] == "nod"
