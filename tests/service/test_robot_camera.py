"""The robot's own camera as a session's eyes: ``hredm robot serve --camera`` publishing the tests' synthetic face
video over loopback Zenoh (zenoh-bridge-ros2dds' keys and rmw_zenoh's) to a service whose session perceives it
through the real pipeline; bad frames dropped and counted by reason; frames dropped, never queued, when perception
lags; a silent camera shown as such; and the clock rule: the robot's stamps time the stream, the service's clock
decides whether a nod came after the proposal, so a zero, offset or backwards robot clock never lets an earlier
nod answer."""

import collections
import contextlib
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from hredm.emotions import Emotion
from hredm.execution import images, messages
from hredm.execution.bus.camera import CAMERA_TOPIC, CameraSubscriber, camera_type
from hredm.execution.bus.keys import RosLink
from hredm.execution.bus.session import BusConfig, open_session
from hredm.execution.house import load_house
from hredm.execution.messages import Stamp
from hredm.interaction.engine import Reading
from hredm.service import robot_camera
from hredm.service.app import create_app
from hredm.service.robot_camera import BEHIND_RUN, JUMP_SECONDS, RATE_SECONDS, StreamClock
from tests.execution.helpers import free_port
from tests.execution.test_router import client, router, served_robot, wait_for
from tests.perception.videos import head_frames, write_video
from tests.service.conftest import AUTH, ws_url

HREDM = [sys.executable, "-m", "hredm"]
RMW_ZENOH = {"ros_transport": "rmw_zenoh", "domain_id": 7}
LINKS = pytest.mark.parametrize("link", [{}, RMW_ZENOH], ids=["bridge", "rmw_zenoh"])
FPS = 30.0
HOURS = 3600.0
READS_NODS_FPS = 20.0
"""Frames perceived a second from which every synthetic nod is read (head pose on every third frame: 6.7 a second).
At 15 (a 2-core machine under other load) one nod in a few is missed: the clock tests then check only that nothing
answered early."""


def service_update(endpoint, link, **changes):
    return {
        "robot_connect": endpoint,
        "robot_timeout": 2.0,
        "robot_camera": True,
        "robot_transport": link.get("ros_transport", "bridge"),
        "robot_domain_id": link.get("domain_id", 0),
        "zooms": "1",  # one crop a face: these machines are small
    } | changes


def start(client, camera="robot", topic=None, mode="camera", **answering):
    """A user (answering by nod and buttons, 30 s to answer) and their camera session on the robot; its id."""
    answering = {"channels": ["nod", "buttons"], "answer_seconds": 30} | answering
    user = client.post("/api/users", json={"display_name": "Eve", "answering": answering}, headers=AUTH).json()
    body = {"user_id": user["id"], "mode": mode, "camera": camera} | ({"camera_topic": topic} if topic else {})
    response = client.post("/api/sessions", json=body, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()


def live_session(client, session_id):
    return client.app.state.services.sessions.get(session_id)


class Recorder(collections.deque):
    """A session's event history that also keeps every event published from now on, with when it was published
    (``time.monotonic()``): the hub appends each event (but the robot's moves) to its history."""

    def __init__(self, session):
        super().__init__(session.events.history, maxlen=session.events.history.maxlen)
        self.events = []
        session.events.history = self

    def append(self, event):
        self.events.append({**event, "at": time.monotonic()})
        super().append(event)

    def of(self, kind):
        return [e for e in list(self.events) if e["type"] == kind]


class Camera:
    """A camera publishing on the robot's side of the bus, frame by frame as a test says."""

    def __init__(self, bus, config, topic=CAMERA_TOPIC):
        self.link, self.type_name = RosLink(config, "test_camera"), camera_type(topic)
        self.publisher = bus.declare_publisher(self.link.typed_key(topic, self.type_name))

    def put(self, data):
        attachment = self.link.attachment()
        self.publisher.put(data, **({"attachment": attachment} if attachment else {}))

    def stream(self, bodies, stamp, fps=FPS, at=None):
        """Publish encoded JPEG ``bodies`` at ``fps``, each stamped ``stamp(index)``; ``at[index]()`` runs just
        before frame ``index`` is sent."""
        next_at = time.monotonic()
        for index, body in enumerate(bodies):
            if at and index in at:
                at[index]()
            time.sleep(max(0.0, next_at - time.monotonic()))
            next_at += 1 / fps
            self.put(images.compressed_image(body, stamp(index)))

    def close(self):
        self.publisher.undeclare()


def jpegs(frames):
    return [images.encode_file(frame) for frame in frames]


def wall(offset=0.0):
    ns = time.time_ns() + int(offset * 1e9)
    return Stamp(ns // 1_000_000_000, ns % 1_000_000_000)


@contextlib.contextmanager
def robot_with_a_camera(settings, link=None, **changes):
    """A router, the simulated robot on it, a service driving it, and a camera on the robot's side of the bus;
    yields (service client, camera)."""
    link = link or {}
    with (
        router() as endpoint,
        served_robot(load_house(), BusConfig(connect=(endpoint,), mode="client", **link)),
        client(endpoint) as bus,
    ):
        camera = Camera(bus, BusConfig(**link), changes.pop("topic", CAMERA_TOPIC))
        try:
            with TestClient(create_app(settings.model_copy(update=service_update(endpoint, link, **changes)))) as api:
                yield api, camera
        finally:
            camera.close()


def state(client, session_id):
    return client.get(f"/api/sessions/{session_id}", headers=AUTH).json()


# -- the real path: `hredm robot serve --camera` ---------------------------------------------------------------


@contextlib.contextmanager
def robot_serving_a_camera(tmp_path, video, link):
    """``hredm robot serve --camera VIDEO`` in a process of its own; yields its endpoint once its camera is seen."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    extra = ["--ros-transport", link["ros_transport"], "--domain-id", str(link["domain_id"])] if link else []
    log = open(tmp_path / "robot.log", "w+")  # noqa: SIM115 - closed at the end
    command = [*HREDM, "robot", "serve", "--listen", endpoint, "--camera", str(video), *extra]
    process = subprocess.Popen(command, stderr=log)
    try:
        with open_session(BusConfig(connect=(endpoint,))) as bus:
            seen = []
            watcher = CameraSubscriber(bus, BusConfig(**link), CAMERA_TOPIC, lambda data, _: seen.append(len(data)))
            wait_for(lambda: seen, timeout=60)
            watcher.close()
        yield endpoint
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            process.wait(15)
        log.seek(0)
        printed = log.read()
        log.close()
        assert "camera: " in printed and "30 frames/s" in printed, printed


@LINKS
def test_a_session_sees_faces_and_emotions_through_the_simulated_robots_camera(settings, tmp_path, link):
    video = write_video(tmp_path / "face.avi", head_frames("still", seconds=2.0))
    with (
        robot_serving_a_camera(tmp_path, video, link) as endpoint,
        TestClient(create_app(settings.model_copy(update=service_update(endpoint, link)))) as api,
    ):
        body = start(api)
        assert body["camera"]["source"] == "robot" and body["camera"]["topic"] == CAMERA_TOPIC
        session = live_session(api, body["id"])
        recorder = Recorder(session)
        wait_for(lambda: [e for e in recorder.of("faces") if e["faces"] and e["target"]["emotion"]], timeout=60)
        faces = [e for e in recorder.of("faces") if e["faces"]][-1]
        assert faces["camera"] == "robot" and (faces["width"], faces["height"]) == (640, 480)
        box = faces["faces"][0]["box"]
        assert 200 < box[0] + box[2] / 2 < 400  # the astronaut's face, where the video has it
        assert set(faces["target"]["probabilities"]) == {e.label for e in Emotion}
        wait_for(lambda: recorder.of("observation"), timeout=30)  # the engine read the camera's emotion
        wait_for(lambda: state(api, body["id"])["camera"]["processed"] > 10, timeout=30)
        camera = state(api, body["id"])["camera"]
        assert camera["state"] == "live" and not camera["bad"], camera
        assert camera["message_type"] == messages.COMPRESSED_IMAGE
        with api.websocket_connect(ws_url(api, body["id"])) as ws:  # the browser's frames are refused
            assert ws.receive_json()["camera"]["source"] == "robot"
            ws.send_bytes(images.encode_file(head_frames("still", seconds=0.1)[0]))
            while (event := ws.receive_json())["type"] != "error":
                pass
            assert "robot's camera" in event["detail"]


# -- bad frames, lag and silence --------------------------------------------------------------------------------


def _raw_message(picture, **fields):
    types = messages.typestore().types
    height, width = picture.shape[:2]
    values = {"header": messages.header(wall(), "camera"), "height": height, "width": width, "encoding": "rgb8",
              "is_bigendian": 0, "step": width * 3, "data": picture.reshape(-1)} | fields  # fmt: skip
    return messages.encode(types[messages.IMAGE](**values))


def test_every_bad_frame_is_dropped_and_counted_with_its_reason_and_the_session_goes_on(settings):
    picture = np.ascontiguousarray(head_frames("still", seconds=0.1)[0])
    good = images.encode_file(picture)
    big = images.encode_file(cv2.resize(picture, (700, 500)))
    with robot_with_a_camera(settings, max_frame_pixels=640 * 480) as (api, camera):
        session_id = start(api)["id"]

        def counted(reason, data, count=1):
            camera.put(data)
            wait_for(lambda: state(api, session_id)["camera"]["bad"].get(reason) == count, timeout=20)

        first = wall()
        camera.put(images.compressed_image(good, first))
        wait_for(lambda: state(api, session_id)["camera"]["processed"] == 1, timeout=60)
        counted("encoding", images.compressed_image(good, wall(), "h264"))
        counted("encoding", images.compressed_image(good, wall(), "16UC1; compressedDepth png"), 2)
        counted("corrupt", images.compressed_image(good[: len(good) // 3], wall()))
        counted("corrupt", images.compressed_image(images.encode_file(picture, "png"), wall(), "jpeg"), 2)
        counted("too_large", images.compressed_image(big, wall()))
        counted("malformed", b"\x00\x01\x00\x00 not a CompressedImage")
        earlier = Stamp(first.sec, first.nanosec // 2)  # behind the last good frame, by less than a jump
        counted("out_of_order", images.compressed_image(good, earlier))
        camera.put(images.compressed_image(good, wall()))
        wait_for(lambda: state(api, session_id)["camera"]["processed"] == 2, timeout=20)
        now = state(api, session_id)
        assert now["state"] == "running" and now["camera"]["received"] == 9, now
        assert now["camera"]["last_bad"].startswith("out_of_order")
        history = live_session(api, session_id).history
        # the console hears of them (at most every REPORT_SECONDS)
        wait_for(lambda: [e for e in history if e["type"] == "camera" and sum(e["bad"].values()) == 7], timeout=10)


def test_a_raw_camera_topic_counts_its_own_bad_frames(settings):
    picture = np.ascontiguousarray(head_frames("still", seconds=0.1)[0])
    with robot_with_a_camera(settings, topic="camera/image_raw") as (api, camera):
        body = start(api, topic="camera/image_raw")
        assert body["camera"]["topic"] == "camera/image_raw"
        session_id = body["id"]
        camera.put(images.raw_image(picture, wall(), "bgr8", padding=16))
        wait_for(lambda: state(api, session_id)["camera"]["processed"] == 1, timeout=60)
        assert state(api, session_id)["camera"]["message_type"] == messages.IMAGE
        bad = [
            _raw_message(picture, encoding="yuv422"),
            _raw_message(picture, step=640 * 3 + 2),  # padding said, not sent
            _raw_message(picture, data=picture.reshape(-1)[:-7]),
        ]
        for count, data in enumerate(bad, start=1):
            camera.put(data)
            wait_for(lambda count=count: sum(state(api, session_id)["camera"]["bad"].values()) == count, timeout=20)
        assert state(api, session_id)["camera"]["bad"] == {"encoding": 1, "size": 2}
        camera.put(images.raw_image(picture, wall(), "mono8", padding=3))
        wait_for(lambda: state(api, session_id)["camera"]["processed"] == 2, timeout=20)


def test_frames_are_dropped_not_queued_when_perception_lags(settings):
    bodies = jpegs(head_frames("still", seconds=2.0))
    with robot_with_a_camera(settings) as (api, camera):
        session_id = start(api)["id"]
        camera.put(images.compressed_image(bodies[0], wall()))
        wait_for(lambda: state(api, session_id)["camera"]["processed"] == 1, timeout=60)
        for body in bodies:  # 60 frames as fast as the bus takes them: far faster than they are perceived
            camera.put(images.compressed_image(body, wall()))
        wait_for(lambda: state(api, session_id)["camera"]["received"] == 61, timeout=20)
        ended = time.monotonic()
        time.sleep(0.5)
        settled = state(api, session_id)["camera"]
        time.sleep(1.0)
        after = state(api, session_id)["camera"]
        assert after["processed"] == settled["processed"], (settled, after)  # no backlog left to work through
        assert after["lagging"] >= 30 and after["processed"] + after["lagging"] == 61, after
        assert after["processed"] < 20 and time.monotonic() - ended < 5


def test_a_silent_camera_shows_as_such_and_live_again_when_it_comes_back(settings, monkeypatch):
    bodies = jpegs(head_frames("still", seconds=0.5))
    with robot_with_a_camera(settings) as (api, camera):
        session_id = start(api)["id"]
        session = live_session(api, session_id)
        recorder = Recorder(session)
        assert state(api, session_id)["camera"]["state"] == "waiting"
        camera.stream(bodies, lambda i: wall())
        wait_for(lambda: state(api, session_id)["camera"]["state"] == "live", timeout=60)
        stopped = time.monotonic()
        wait_for(lambda: state(api, session_id)["camera"]["state"] == "silent", timeout=robot_camera.SILENT_SECONDS + 5)
        assert time.monotonic() - stopped >= robot_camera.SILENT_SECONDS - 0.5
        silent = [e for e in recorder.of("camera") if e["state"] == "silent"]
        assert silent and silent[0]["silent_seconds"] >= robot_camera.SILENT_SECONDS - 0.5
        camera.stream(bodies, lambda i: wall())
        wait_for(lambda: [e for e in recorder.of("camera") if e["state"] == "live" and e["at"] > silent[0]["at"]])
        # a topic nobody publishes: waiting, then silent
        assert api.post(f"/api/sessions/{session_id}/control", json={"action": "stop"}, headers=AUTH).is_success
        assert session.camera.status()["state"] == "stopped"
        other = start(api, topic="other_camera/compressed")
        assert other["camera"]["state"] == "waiting"
        wait_for(
            lambda: state(api, other["id"])["camera"]["state"] == "silent", timeout=robot_camera.SILENT_SECONDS + 5
        )


def test_a_robots_camera_is_asked_for_where_it_can_be_given(client, user, settings):
    def refused(status, **body):
        response = client.post("/api/sessions", json={"user_id": user["id"]} | body, headers=AUTH)
        assert response.status_code == status, response.text
        return response.json()["detail"]

    assert "--robot-camera" in refused(409, mode="camera", camera="robot")  # the service takes no robot camera
    refused(422, mode="camera", camera="robot", camera_topic="/absolute")
    refused(422, mode="camera", camera="robot", camera_topic="two__underscores")
    refused(422, mode="camera", camera="phone")
    with TestClient(create_app(settings.model_copy(update={"robot_camera": True}))) as api:
        other = api.post("/api/users", json={"display_name": "Al"}, headers=AUTH).json()
        asked = api.post(
            "/api/sessions", json={"user_id": other["id"], "mode": "camera", "camera": "robot"}, headers=AUTH
        )
        assert asked.status_code == 409 and "no robot on the bus" in asked.json()["detail"]
        simulation = {"user_id": other["id"], "camera": "robot"}
        assert api.post("/api/sessions", json=simulation, headers=AUTH).status_code == 409  # fields that do not go
        browser = {"user_id": other["id"], "mode": "camera", "camera_topic": "camera/image_raw"}  # together
        assert api.post("/api/sessions", json=browser, headers=AUTH).status_code == 409
        session = api.post("/api/sessions", json={"user_id": other["id"], "mode": "camera"}, headers=AUTH).json()
        assert session["camera"] == {"source": "browser"}


def test_the_camera_topic_is_set_per_robot_in_the_settings():
    from hredm.errors import ConfigError
    from hredm.service.settings import Settings, camera_topics

    assert camera_topics(["cam/compressed", "r2=front/image_raw"]) == {None: "cam/compressed", "r2": "front/image_raw"}
    for bad in (["a//b"], ["r1=x", "r1=y"], ["9robot=cam"], ["/cam"]):
        with pytest.raises(ConfigError):
            camera_topics(bad)
    with pytest.raises(ValueError, match="camera topic"):
        Settings(robot_camera_topic=["bad topic"])


# -- the clock rule ---------------------------------------------------------------------------------------------


def test_the_stream_clock_orders_by_stamp_and_never_trusts_the_robots_clock():
    clock = StreamClock(origin=100.0)
    second = 1_000_000_000
    base = 5 * 3600 * second  # a robot clock hours away from the service's
    assert clock.place(base, 101.0) == pytest.approx(1.0)  # anchored at its arrival
    assert clock.place(base + second // 10, 101.3) == pytest.approx(1.1)  # then timed by its stamps
    assert clock.place(base + second // 20, 101.35) is None  # behind the last: out of order, dropped
    assert clock.place(base + second // 10, 101.36) is None  # the same stamp again
    jumped = clock.place(base - 2 * 3600 * second, 101.4)  # the clock went back hours: re-anchored at arrival
    assert jumped == pytest.approx(1.4) and clock.jumps == 1
    ahead = clock.place(base + 3600 * second, 101.5)  # and forward an hour: re-anchored again
    assert ahead == pytest.approx(1.5) and clock.jumps == 2
    assert clock.place(0, 101.45) > ahead  # no stamp: its arrival, and times only ever increase
    assert clock.place(0, 102.0) == pytest.approx(2.0)
    assert clock.place(base + 3600 * second + second, 102.1) == pytest.approx(2.1)  # stamped again: anchored anew
    assert JUMP_SECONDS <= 1.0


@pytest.mark.parametrize("rate", [3.0, 0.3])
def test_a_robot_clock_at_another_rate_does_not_time_the_stream(rate):
    clock = StreamClock(origin=0.0)
    arrivals = [k / 30 for k in range(150)]  # 5 s at 30 frames a second
    times = [clock.place(round(1e9 * (50.0 + rate * t)), t) for t in arrivals]
    assert clock.by_arrival and all(t is not None for t in times)
    assert times == sorted(times)
    late = [t - a for t, a in zip(times, arrivals, strict=True) if a >= RATE_SECONDS + 0.1]
    assert max(late) - min(late) < 1e-9  # by arrival (plus where the times had got to), not by the stamps' seconds


def test_a_robot_clock_at_the_services_rate_times_the_stream_despite_jittered_arrivals():
    clock = StreamClock(origin=0.0)
    jitter = np.random.default_rng(4).uniform(0.0, 0.08, 300)  # 0-80 ms on the way, frame by frame
    jitter[0] = 0.3  # the first frame (the anchor) was held up longest
    stamps = [k / 30 for k in range(300)]
    times = [clock.place(round(1e9 * (7.0 + s)), s + j) for s, j in zip(stamps, jitter, strict=True)]
    assert not clock.by_arrival and clock.jumps == 0
    assert times[-1] - times[1] == pytest.approx(stamps[-1] - stamps[1])  # timed by the stamps


def test_one_frame_stamped_ahead_of_the_stream_costs_only_the_frames_of_a_short_run():
    clock = StreamClock(origin=0.0)
    ms = 1_000_000
    times = [clock.place(1000 * ms + k * 33 * ms, 1.0 + k * 0.033) for k in range(5)]
    assert all(t is not None for t in times)
    stray = clock.place(1000 * ms + 5 * 33 * ms + 800 * ms, 1.0 + 5 * 0.033)  # one stamp 0.8 s ahead: taken
    assert stray is not None
    after = [clock.place(1000 * ms + k * 33 * ms, 1.0 + k * 0.033) for k in range(6, 40)]
    assert after[: BEHIND_RUN - 1] == [None] * (BEHIND_RUN - 1)  # behind the stray one: out of order, at first
    assert all(t is not None for t in after[BEHIND_RUN - 1 :])  # then re-anchored: not 0.8 s of frames lost
    placed = [t for t in after if t is not None]
    assert placed == sorted(placed) and placed[0] > stray and clock.jumps == 1
    assert placed[-1] - placed[0] == pytest.approx((len(placed) - 1) * 0.033)  # timed by their stamps again
    repeated = clock.place(1000 * ms + 39 * 33 * ms, 2.4)  # one repeat alone is still dropped
    assert repeated is None and clock.jumps == 1


CLOCKS = {
    "zero": lambda index, nod_from: Stamp(0, 0),  # a robot that stamps nothing
    "offset by hours": lambda index, nod_from: wall(3 * HOURS),
    "set forward by hours": lambda index, nod_from: wall(-3 * HOURS if index < nod_from else 0.0),
    "backwards": lambda index, nod_from: wall(-2 * HOURS if index >= nod_from else 0.0),
}


@pytest.mark.parametrize("clock", list(CLOCKS))
def test_a_nod_begun_before_the_proposal_never_answers_it_whatever_the_robots_clock(settings, clock):
    """A nod under way when the proposal is shown (and read after it) answers nothing, though the robot's clock
    (zero, hours ahead, set forward or back by hours as the nod begins) would date it after; a later nod answers.
    The camera runs at the clips' 30 frames a second; a frame perceived late is dropped, not queued."""
    rate = FPS
    nod = head_frames("nod", lead=4.0)  # 4 s still, then 2 s of nodding
    still = head_frames("still", seconds=3.0)
    lead = len(still) + round(4.0 * rate)  # 3 s for the session to settle, then the clip's 4 s still
    # the earlier nod; then three chances for a later one (a nod read at a low confidence is unclear: asked again;
    # with two, 1 run in 12 of the backwards clock had one later nod unread and the other unclear)
    frames = [*still, *nod, *still[: round(2 * rate)], *nod[-round(2 * rate) :], *still[: round(1.5 * rate)]]
    frames += [*nod[-round(2 * rate) :], *still[: round(1.5 * rate)], *nod[-round(2 * rate) :]]
    frames += still[: round(0.5 * rate)]
    later = len(still) + len(nod) + round(2 * rate)  # where the first nod after the proposal begins
    proposed_at = lead + round(0.3 * rate)  # the proposal is shown 0.3 s into the earlier nod
    with robot_with_a_camera(settings) as (api, camera):
        session_id = start(api)["id"]
        session = live_session(api, session_id)
        recorder = Recorder(session)
        readings = session.channel.push_reading
        # the camera's own emotion readings are left out: the proposal comes when the test says
        session.channel.push_reading = lambda reading: readings(reading) if reading.confidence == 0.999 else None
        shown = {}

        def propose():
            readings(Reading(Emotion.SADNESS, 0.999))
            wait_for(lambda: session.channel.asking is not None, timeout=2)
            shown["at"] = session.channel.offered_at

        def mark_later():
            shown["later"] = time.monotonic()

        at = {proposed_at: propose, later: mark_later}
        began = (time.monotonic(), session.frames_processed)
        camera.stream(jpegs(frames), lambda index: CLOCKS[clock](index, lead), fps=rate, at=at)
        perceived = (session.frames_processed - began[1]) / (time.monotonic() - began[0])
        time.sleep(0.5)
        nods = [e["at"] for e in recorder.of("faces") for g in e["gestures"] if g["gesture"] == "nod"]
        earlier = [t for t in nods if t < shown["later"]]
        consents = recorder.of("consent")
        # whatever this machine managed: nothing answered the proposal before the later nod, not even as unclear
        assert not [e for e in consents if e["at"] < shown["later"]], (consents, nods, shown)
        assert not [e for e in recorder.of("ask_again") if e["at"] < shown["later"]]
        if perceived < READS_NODS_FPS:  # the rest needs every nod read: head pose comes too seldom on a loaded machine
            pytest.skip(f"this machine perceived {perceived:.1f} frames/s (loaded): too few to read every nod")
        # a later nod, all of it after the proposal, answered it…
        assert consents and consents[0]["consent"] == "accepted" and consents[0]["via"] == "nod", (consents, perceived)
        if not earlier:  # a stall where it was (its window perceived too sparsely): read, it would have been dated
            pytest.skip(f"the earlier nod was not read this time ({perceived:.1f} frames/s on average): not shown")
        assert min(earlier) > shown["at"], (nods, shown, perceived)  # …though the earlier one was read after it too


def test_the_rest_of_a_nod_under_way_when_the_proposal_was_shown_is_the_same_nod(client, user):
    """The detector starts afresh after each event: a nod going on past the proposal makes a second event that
    seems to begin after it. Found by the clock tests above (dated 0.66 s after the proposal); any camera."""
    from hredm.perception.gestures import Gesture, GestureEvent

    body = client.post("/api/sessions", json={"user_id": user["id"], "mode": "camera"}, headers=AUTH).json()
    session = live_session(client, body["id"])
    session.channel.push_reading(Reading(Emotion.SADNESS, 0.99))
    wait_for(lambda: session.channel.asking is not None)
    shown = session.channel.offered_at - session._started
    first = GestureEvent(Gesture.NOD, 1, 0.95, shown + 0.1, 4, start=shown - 1.0)  # begun before: nothing
    rest = GestureEvent(Gesture.NOD, 1, 0.95, shown + 1.2, 4, start=shown + 0.3)  # 0.2 s after the first ended
    session._answer_by_gestures([first])
    session._answer_by_gestures([rest])
    time.sleep(0.5)
    assert not [e for e in session.history if e["type"] == "consent"]  # the same motion, begun before: not taken
    assert session.channel.asking is not None
    later = GestureEvent(Gesture.NOD, 1, 0.95, shown + 3.0, 4, start=shown + 2.0)  # a nod of its own, after a pause
    session._answer_by_gestures([later])
    wait_for(lambda: [e for e in session.history if e["type"] == "consent"])
    consent = next(e for e in session.history if e["type"] == "consent")
    assert consent["consent"] == "accepted" and consent["via"] == "nod"
    session.stop(wait=5)
