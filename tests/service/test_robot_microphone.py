"""The robot's own microphone answers by voice: espeak-ng's yes and no published on the robot's ``audio`` topic
(``audio_common_msgs/msg/AudioData``, as audio_common's audio_capture sends it) through a real Zenoh router on
loopback, to a service driving the simulated robot; malformed audio is refused with an error, and the audio of a
user who does not answer by voice answers nothing."""

import contextlib
import shutil
import threading
import time

import pytest
from fastapi.testclient import TestClient

from hredm.execution import messages
from hredm.execution.bus.keys import AUDIO
from hredm.execution.bus.session import BusConfig
from hredm.execution.bus.speaker import speech_seconds
from hredm.execution.house import load_house
from hredm.service.app import create_app
from tests.execution.test_router import client, router, served_robot, wait_for
from tests.service.conftest import AUTH, ws_url
from tests.service.test_api import until
from tests.service.test_robot_stops import RobotWatch

RATE = 16_000

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")


class Microphone:
    """The robot's microphone as audio_capture runs it: a message of 0.1 s every 0.1 s, silence when nobody speaks
    (one continuous stream), on a thread of its own; :meth:`say` puts espeak-ng's words in it."""

    def __init__(self, publisher):
        self.publisher, self.pending, self.lock = publisher, bytearray(), threading.Lock()
        self.stopped = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        step, next_at = 3200, time.monotonic()
        while not self.stopped.is_set():
            next_at += 0.1
            time.sleep(max(0.0, next_at - time.monotonic()))  # the audio of the last 0.1 s, sent when recorded
            with self.lock:
                chunk, self.pending[:step] = bytes(self.pending[:step]), b""
            self.publisher.put(messages.audio_data(chunk + bytes(step - len(chunk))))

    def say(self, text, wait=True):
        from hredm.voice.samples import espeak

        with self.lock:
            self.pending += espeak(text, "en-us+f2", 150, 50).astype("<i2").tobytes() + bytes(2 * RATE)
        while wait and self.pending:
            time.sleep(0.05)

    def close(self):
        self.stopped.set()
        self.thread.join(2)


def after_the_robot_spoke(proposal):
    """Wait until the robot has said the proposal: what its microphone hears meanwhile is its own voice (and audio
    held up a second on its way as well), and a yes right after it is unclear (a "not" may have been said under it)."""
    from hredm.voice.hearing import BEHIND_SECONDS, RUN_ON_SECONDS

    time.sleep(speech_seconds(proposal["text"]) + BEHIND_SECONDS + RUN_ON_SECONDS + 0.3)


def a_proposal(ws):
    """The session's first event read, then a sad user: the proposal it makes."""
    ws.receive_json()
    ws.send_json({"type": "emotion", "emotion": "sadness"})
    proposal, _ = until(ws, "proposal")
    return proposal


def declined_while_the_robot_hears_yes(client, sid, microphone):
    """A proposal, "yes" on the robot's microphone after the robot spoke, and a click on No: the record, the events."""
    with client.websocket_connect(ws_url(client, sid)) as ws:
        proposal = a_proposal(ws)
        after_the_robot_spoke(proposal)
        microphone.say("yes")
        ws.send_json({"type": "consent", "accept": False, "proposal": proposal["id"]})
        return until(ws, "interaction")


@contextlib.contextmanager
def robot_with_a_microphone(settings, **changes):
    """A router, the simulated robot on it, a service driving it, and the robot's microphone (a publisher of its
    ``audio``, in a session of the robot's side); yields (service client, microphone, watch)."""
    with (
        router() as endpoint,
        served_robot(load_house(), BusConfig(connect=(endpoint,), mode="client")),
        client(endpoint) as bus,
    ):
        watch = RobotWatch(bus)
        wait_for(lambda: watch.odom, timeout=30)
        update = {"robot_connect": endpoint, "robot_timeout": 2.0, "robot_microphone": True} | changes
        microphone = Microphone(bus.declare_publisher(AUDIO))
        try:
            with TestClient(create_app(settings.model_copy(update=update))) as service:
                yield service, microphone, watch
        finally:
            microphone.close()
            watch.close()


def session_on_the_robot(client, **answering):
    user = client.post("/api/users", json={"display_name": "Di", "answering": answering}, headers=AUTH).json()
    session = client.post("/api/sessions", json={"user_id": user["id"]}, headers=AUTH)
    assert session.status_code == 201, session.text
    return session.json()["id"]


@needs_espeak
def test_a_yes_and_a_no_said_to_the_robot_answer_its_proposals(settings):
    with robot_with_a_microphone(settings) as (client, microphone, watch):
        sid = session_on_the_robot(client, channels=["voice"], answer_seconds=20)
        with client.websocket_connect(ws_url(client, sid)) as ws:
            proposal = a_proposal(ws)
            after_the_robot_spoke(proposal)
            microphone.say("no")
            record, seen = until(ws, "interaction")
            assert record["accepted"] is False and record["consent_via"] == "voice", [
                e for e in seen if e["type"] in ("heard", "error")
            ]
            assert any(e["type"] == "heard" and e["answer"] == "no" for e in seen)
            assert not watch.statuses  # no goal after a no
            ws.send_json({"type": "emotion", "emotion": "sadness"})
            proposal, _ = until(ws, "proposal")
            after_the_robot_spoke(proposal)
            microphone.say("yes")
            consent, _ = until(ws, "consent")
            assert consent["consent"] == "accepted" and consent["via"] == "voice"
            wait_for(lambda: watch.statuses, timeout=15)  # the robot was sent its goal on the yes it heard


@needs_espeak
def test_while_the_robot_speaks_its_microphone_hears_nothing(settings):
    """Found by a hostile review: the robot heard its own proposal (unclear: asked again, and again: a no)."""
    with robot_with_a_microphone(settings) as (client, microphone, _):
        sid = session_on_the_robot(client, channels=["voice"], answer_seconds=20)
        with client.websocket_connect(ws_url(client, sid)) as ws:
            proposal = a_proposal(ws)
            microphone.say(proposal["text"])  # its own voice, as its microphone hears it
            after_the_robot_spoke(proposal)
            microphone.say("yes")
            consent, seen = until(ws, "consent")
            assert consent["consent"] == "accepted" and consent["via"] == "voice"
            assert not any(e["type"] == "ask_again" for e in seen)
            heard = [e for e in seen if e["type"] == "heard"]
            assert len(heard) == 1 and heard[0]["answer"] == "yes"


@needs_espeak
def test_a_not_on_the_console_and_a_yes_to_the_robot_are_no_yes(settings):
    """Found by a hostile review: each microphone's stream alone saw a lone yes. Whether the robot's yes is heard
    as the end of "not" (test_consent_channels has that alone) or lost under the robot's "please say yes or no",
    it is no yes and the robot is sent nowhere."""
    from tests.service.test_consent_channels import pcm

    with robot_with_a_microphone(settings) as (client, microphone, watch):
        sid = session_on_the_robot(client, channels=["voice"], answer_seconds=20)
        with client.websocket_connect(ws_url(client, sid)) as ws:
            proposal = a_proposal(ws)
            after_the_robot_spoke(proposal)
            chunks = pcm("not")  # 1.5 s of silence, "not", 1.5 s of silence
            for i, chunk in enumerate(chunks):
                ws.send_bytes(chunk)
                if i == len(chunks) - 5:  # about 0.3 s after "not" ended, the robot hears "yes"
                    microphone.say("yes", wait=False)
                time.sleep(0.25)
            record, seen = until(ws, "interaction")
            assert record["accepted"] is False
            assert not any(e["type"] == "consent" and e["consent"] == "accepted" for e in seen)
            assert not any(e["type"] == "heard" and e["answer"] == "yes" for e in seen), seen
            time.sleep(0.5)
            assert not watch.statuses


@needs_espeak
def test_malformed_robot_audio_is_refused_and_a_user_who_does_not_speak_is_not_heard(settings):
    with robot_with_a_microphone(settings) as (client, microphone, watch):
        sid = session_on_the_robot(client, channels=["voice"])
        with client.websocket_connect(ws_url(client, sid)) as ws:
            ws.receive_json()
            microphone.publisher.put(b"not a message")  # dropped where it arrives (logged)
            microphone.publisher.put(messages.audio_data(b"\x00\x01\x02"))  # half a sample
            error, _ = until(ws, "error")
            assert "the robot's microphone" in error["detail"] and "whole 16-bit samples" in error["detail"]
            ws.send_json({"type": "emotion", "emotion": "sadness"})
            until(ws, "answer_time")  # the session goes on: the bad audio cost nothing
            client.post(f"/api/sessions/{sid}/control", json={"action": "stop"}, headers=AUTH)
        nodder = session_on_the_robot(client, channels=["nod", "buttons"], answer_seconds=20)
        record, seen = declined_while_the_robot_hears_yes(client, nodder, microphone)
        assert record["accepted"] is False and record["consent_via"] == "click"
        assert not any(e["type"] == "heard" for e in seen)  # not even decoded
        assert not watch.statuses


@needs_espeak
def test_the_robots_microphone_is_not_heard_unless_the_service_is_told_to(settings):
    with robot_with_a_microphone(settings, robot_microphone=False) as (client, microphone, watch):
        sid = session_on_the_robot(client, channels=["voice", "buttons"], answer_seconds=20)
        record, seen = declined_while_the_robot_hears_yes(client, sid, microphone)
        assert record["accepted"] is False and record["consent_via"] == "click"
        assert not any(e["type"] == "heard" for e in seen) and not watch.statuses
