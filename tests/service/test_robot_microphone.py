"""The robot's own microphone answers by voice: espeak-ng's yes and no published on the robot's ``audio`` topic
(``audio_common_msgs/msg/AudioData``, as audio_common's audio_capture sends it) through a real Zenoh router on
loopback, to a service driving the simulated robot; malformed audio is refused with an error, and the audio of a
user who does not answer by voice answers nothing."""

import contextlib
import shutil
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from hredm.execution import messages
from hredm.execution.bus import AUDIO, BusConfig
from hredm.execution.house import load_house
from hredm.service.app import create_app
from tests.execution.test_router import client, router, served_robot, wait_for
from tests.service.conftest import AUTH, ws_url
from tests.service.test_api import until
from tests.service.test_robot_stops import RobotWatch

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")


def say_on_the_bus(publisher, text):
    """``text`` as the robot's microphone sends it: after the proposal is shown, 0.1 s of audio every 0.1 s."""
    from hredm.interaction.voice import RATE
    from hredm.interaction.voice_samples import espeak

    audio = np.concatenate([np.zeros(RATE // 2, np.int16), espeak(text, "en-us+f2", 150, 50), np.zeros(RATE, np.int16)])
    data = audio.astype("<i2").tobytes()
    time.sleep(0.2)
    for i in range(0, len(data), 3200):
        publisher.put(messages.audio_data(data[i : i + 3200]))
        time.sleep(0.1)


@contextlib.contextmanager
def robot_with_a_microphone(settings):
    """A router, the simulated robot on it, a service driving it, and the robot's microphone (a publisher of its
    ``audio``, in a session of the robot's side); yields (service client, microphone, watch)."""
    with (
        router() as endpoint,
        served_robot(load_house(), BusConfig(connect=(endpoint,), mode="client")),
        client(endpoint) as bus,
    ):
        watch = RobotWatch(bus)
        wait_for(lambda: watch.odom, timeout=30)
        update = {"robot_connect": endpoint, "robot_timeout": 2.0}
        with TestClient(create_app(settings.model_copy(update=update))) as service:
            yield service, bus.declare_publisher(AUDIO), watch
        watch.close()


def session_on_the_robot(client, **answering):
    user = client.post("/api/users", json={"display_name": "Di", "answering": answering}, headers=AUTH).json()
    session = client.post("/api/sessions", json={"user_id": user["id"]}, headers=AUTH)
    assert session.status_code == 201, session.text
    return session.json()["id"]


@needs_espeak
def test_a_yes_and_a_no_said_to_the_robot_answer_its_proposals(settings):
    with robot_with_a_microphone(settings) as (client, microphone, watch):
        sid = session_on_the_robot(client, channels=["voice"])
        with client.websocket_connect(ws_url(client, sid)) as ws:
            ws.receive_json()
            ws.send_json({"type": "emotion", "emotion": "sadness"})
            until(ws, "answer_time")
            say_on_the_bus(microphone, "no")
            record, seen = until(ws, "interaction")
            assert record["accepted"] is False and record["consent_via"] == "voice"
            assert any(e["type"] == "heard" and e["answer"] == "no" for e in seen)
            assert not watch.statuses  # no goal after a no
            ws.send_json({"type": "emotion", "emotion": "sadness"})
            until(ws, "answer_time")
            say_on_the_bus(microphone, "yes")
            consent, _ = until(ws, "consent")
            assert consent["consent"] == "accepted" and consent["via"] == "voice"
            wait_for(lambda: watch.statuses, timeout=15)  # the robot was sent its goal on the yes it heard


@needs_espeak
def test_malformed_robot_audio_is_refused_and_a_user_who_does_not_speak_is_not_heard(settings):
    with robot_with_a_microphone(settings) as (client, microphone, watch):
        sid = session_on_the_robot(client, channels=["voice"])
        with client.websocket_connect(ws_url(client, sid)) as ws:
            ws.receive_json()
            microphone.put(b"not a message")  # dropped where it arrives (logged)
            microphone.put(messages.audio_data(b"\x00\x01\x02"))  # half a sample
            error, _ = until(ws, "error")
            assert "the robot's microphone" in error["detail"] and "whole 16-bit samples" in error["detail"]
            ws.send_json({"type": "emotion", "emotion": "sadness"})
            until(ws, "answer_time")  # the session goes on: the bad audio cost nothing
            client.post(f"/api/sessions/{sid}/control", json={"action": "stop"}, headers=AUTH)
        nodder = session_on_the_robot(client, channels=["nod", "buttons"])
        with client.websocket_connect(ws_url(client, nodder)) as ws:
            ws.receive_json()
            ws.send_json({"type": "emotion", "emotion": "sadness"})
            until(ws, "answer_time")
            say_on_the_bus(microphone, "yes")
            time.sleep(1.0)
            ws.send_json({"type": "consent", "accept": False})
            record, seen = until(ws, "interaction")
            assert record["accepted"] is False and record["consent_via"] != "voice"
            assert not any(e["type"] == "heard" for e in seen)  # not even decoded
            assert not watch.statuses
