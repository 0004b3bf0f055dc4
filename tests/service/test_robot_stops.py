"""Every way a session stops ends with the robot standing still: the simulated robot in another process, driven
through Nav2's NavigateToPose action over a real Zenoh link, watched on its own ``odom`` and action status."""

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from fastapi.testclient import TestClient

from hredm.execution import messages
from hredm.execution.bus.action_server import read_odometry
from hredm.execution.bus.keys import ODOM, STATUS
from hredm.execution.bus.session import BusConfig, open_session
from hredm.service.app import create_app
from tests.execution.helpers import free_port
from tests.execution.test_router import wait_for
from tests.service.conftest import AUTH, ws_url
from tests.service.test_api import until

HREDM = [sys.executable, "-m", "hredm"]


class RobotWatch:
    """What the robot itself says: its speed and pose (``odom``) and its goals' states (``…/_action/status``)."""

    def __init__(self, session):
        self.lock = threading.Lock()
        self.odom: list[tuple[float, float, float]] = []  # (time, distance from the start, speed)
        self.statuses: dict[bytes, messages.GoalStatus] = {}
        self.start = None
        self._subscribers = [
            session.declare_subscriber(ODOM, self._on_odom),
            session.declare_subscriber(STATUS, self._on_status),
        ]

    def _on_odom(self, sample):
        pose, speed = read_odometry(sample.payload.to_bytes())
        with self.lock:
            self.start = self.start or pose
            self.odom.append((time.monotonic(), pose.distance(self.start), speed))
            self.pose = pose

    def _on_status(self, sample):
        with self.lock:
            self.statuses.update(messages.read_status_array(sample.payload.to_bytes()))

    def moving(self):
        with self.lock:
            return bool(self.odom) and self.odom[-1][2] > 0.05

    def still(self, over=0.6):
        """No goal running, zero speed, and the same place for ``over`` seconds."""
        with self.lock:
            if any(s in (messages.GoalStatus.ACCEPTED, messages.GoalStatus.EXECUTING) for s in self.statuses.values()):
                return False
            recent = [o for o in self.odom if o[0] >= time.monotonic() - over]
            if len(recent) < 2 or recent[0][0] > time.monotonic() - over + 0.3:
                return False
            return all(o[2] == 0 for o in recent) and max(o[1] for o in recent) - min(o[1] for o in recent) < 1e-6

    def canceled(self):
        with self.lock:
            return messages.GoalStatus.CANCELED in self.statuses.values()

    def close(self):
        for subscriber in self._subscribers:
            subscriber.undeclare()


@contextlib.contextmanager
def robot_process(tmp_path, speedup=0.5):
    """``hredm robot serve`` in a process of its own, slow enough to be stopped mid-goal; yields (endpoint, it)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    log = open(tmp_path / "robot.log", "w")  # noqa: SIM115 - closed at the end
    process = subprocess.Popen([*HREDM, "robot", "serve", "--listen", endpoint, "--speedup", str(speedup)], stderr=log)
    try:
        with open_session(BusConfig(connect=(endpoint,))) as session:
            watch = RobotWatch(session)
            wait_for(lambda: watch.odom, timeout=30)
            yield endpoint, process, watch
            watch.close()
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGCONT)
            process.terminate()
            process.wait(10)
        log.close()


@contextlib.contextmanager
def driving(settings, endpoint, watch, **changes):
    """A service on the robot, and a session whose first accepted proposal has the robot driving."""
    update = {"robot_connect": endpoint, "robot_timeout": 2.0} | changes
    with TestClient(create_app(settings.model_copy(update=update))) as client:
        user = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()["id"]
        session = client.post("/api/sessions", json={"user_id": user}, headers=AUTH).json()
        with client.websocket_connect(ws_url(client, session["id"])) as ws:
            ws.receive_json()
            ws.send_json({"type": "emotion", "emotion": "anger"})
            proposal, _ = until(ws, "proposal")
            ws.send_json({"type": "consent", "accept": True, "proposal": proposal["id"]})
            wait_for(watch.moving, timeout=15)
            yield client, user, session["id"], ws


def until_state(ws, *states):
    """The first of these session states the socket says (an engine's own "stopped" comes first)."""
    while True:
        event, _ = until(ws, "state")
        if event["state"] in states:
            return event["state"]


def test_a_stop_from_the_console_stops_the_robot(settings, tmp_path):
    with robot_process(tmp_path) as (endpoint, _, watch), driving(settings, endpoint, watch) as (client, _, sid, ws):
        # The console hears the distance and time the robot says remain (Nav2's feedback).
        event, _ = until(ws, "robot")
        while event["distance_remaining"] is None:
            event, _ = until(ws, "robot")
        assert event["distance_remaining"] > 0 and event["time_remaining"] > 0
        stopped = client.post(f"/api/sessions/{sid}/control", json={"action": "stop"}, headers=AUTH)
        assert stopped.status_code == 200
        wait_for(watch.still, timeout=5)
        assert watch.canceled()


def test_a_withdrawn_consent_stops_the_robot(settings, tmp_path):
    with robot_process(tmp_path) as (endpoint, _, watch), driving(settings, endpoint, watch) as (client, user, _, _):
        changed = client.patch(f"/api/users/{user}", json={"consent": False}, headers=AUTH)
        assert changed.status_code == 200, changed.text
        wait_for(watch.still, timeout=5)
        assert watch.canceled()


def test_a_lost_lease_stops_the_robot(settings, tmp_path):
    with (
        robot_process(tmp_path) as (endpoint, _, watch),
        driving(settings, endpoint, watch, session_lease=1.5) as (client, _, _, _),
    ):
        client.app.state.services.sessions.memory.renew_sessions = lambda ids: []  # another replica took it
        wait_for(watch.still, timeout=8)
        assert watch.canceled()


def test_the_end_of_a_session_stops_the_robot_when_its_user_is_deleted(settings, tmp_path):
    with robot_process(tmp_path) as (endpoint, _, watch), driving(settings, endpoint, watch) as (client, user, _, _):
        assert client.delete(f"/api/users/{user}", headers=AUTH).status_code == 204
        wait_for(watch.still, timeout=5)
        assert watch.canceled()


def test_the_service_shutting_down_stops_the_robot(settings, tmp_path):
    with robot_process(tmp_path) as (endpoint, _, watch):
        with driving(settings, endpoint, watch):
            pass  # the service shuts down with the robot driving
        wait_for(watch.still, timeout=5)
        assert watch.canceled()


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP")
def test_a_robot_that_falls_silent_mid_goal_is_stopped_when_it_answers_again(settings, tmp_path):
    with robot_process(tmp_path) as (endpoint, process, watch), driving(settings, endpoint, watch) as (_, _, _, ws):
        os.kill(process.pid, signal.SIGSTOP)  # frozen: no feedback, no answers (its goal is still set)
        event, _ = until(ws, "outcome")  # the task failed after the robot's silence (robot_timeout 2 s)
        assert "stopped reporting" in event["reason"]
        time.sleep(0.5)
        os.kill(process.pid, signal.SIGCONT)  # it wakes and would drive on: the cancel, retried, reaches it
        wait_for(watch.still, timeout=8)
        assert watch.canceled()


def test_one_robot_is_driven_by_one_session_at_a_time(settings, tmp_path):
    with robot_process(tmp_path) as (endpoint, _, watch), driving(settings, endpoint, watch) as (client, _, sid, _):
        bob = client.post("/api/users", json={"display_name": "Bob"}, headers=AUTH).json()["id"]
        refused = client.post("/api/sessions", json={"user_id": bob}, headers=AUTH)
        assert refused.status_code == 409 and "driven by another session" in refused.json()["detail"]
        time.sleep(0.3)
        assert watch.moving()  # Bob's refused start cancelled nothing of Ann's
        client.post(f"/api/sessions/{sid}/control", json={"action": "stop"}, headers=AUTH)
        wait_for(watch.still, timeout=5)
        assert client.post("/api/sessions", json={"user_id": bob}, headers=AUTH).status_code == 201


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP")
def test_the_consoles_stop_answers_at_once_with_the_robot_frozen_and_reaches_it_after_30_s(settings, tmp_path):
    with (
        robot_process(tmp_path) as (endpoint, process, watch),
        driving(settings, endpoint, watch) as (client, _, sid, ws),
    ):
        os.kill(process.pid, signal.SIGSTOP)  # unreachable mid-goal: no answer, no report
        frozen = time.monotonic()
        stopped = client.post(f"/api/sessions/{sid}/control", json={"action": "stop"}, headers=AUTH)
        assert time.monotonic() - frozen < 1.5  # it waited on the robot for 10 s
        assert stopped.status_code == 200 and stopped.json()["state"] == "stopping"
        assert until_state(ws, "stopping", "ended") == "stopping"  # the session has ended; the robot not yet
        event, _ = until(ws, "robot_stop")
        assert event["acknowledged"] is False  # said once: the cancel goes on
        time.sleep(max(0.0, 30.0 - (time.monotonic() - frozen)))
        os.kill(process.pid, signal.SIGCONT)  # it wakes, and would drive on: the cancel, retried, reaches it
        wait_for(lambda: watch.canceled() and watch.still(), timeout=15)
        event, _ = until(ws, "robot_stop")
        assert event["acknowledged"] is True
        assert until_state(ws, "ended") == "ended"


def test_a_sessions_start_cancels_what_hredm_left_on_the_robot_and_not_another_clients_goal(settings, tmp_path):
    from hredm.execution.bus.navigator import BusNavigator
    from hredm.service.robot_fleet import RobotGoals

    update = {"robot_connect": "", "robot_timeout": 2.0}
    with robot_process(tmp_path) as (endpoint, _, watch), open_session(BusConfig(connect=(endpoint,))) as bus:
        update["robot_connect"] = endpoint
        with TestClient(create_app(settings.model_copy(update=update))) as client:
            services = client.app.state.services
            study = services.house.place("study").pose
            other = BusNavigator(bus, BusConfig(), answer_timeout=3.0)  # another client of the robot, not hredm
            assert other.submit(study)
            wait_for(watch.moving, timeout=15)
            user = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()["id"]
            first = client.post("/api/sessions", json={"user_id": user}, headers=AUTH).json()
            time.sleep(1.0)
            assert watch.moving() and not watch.canceled() and not other.is_complete()  # not hredm's: left alone
            client.post(f"/api/sessions/{first['id']}/control", json={"action": "stop"}, headers=AUTH)
            other.cancel()
            wait_for(other.is_complete)
            other.close(wait=2.0)
            # A goal an earlier hredm session left: written down before it was sent, never seen to end.
            earlier = BusNavigator(bus, BusConfig(), answer_timeout=3.0)
            earlier.journal = RobotGoals(services.memory, "")
            assert earlier.submit(study)
            (left,) = services.memory.robot_goals("")
            wait_for(lambda: watch.statuses.get(bytes.fromhex(left)) is messages.GoalStatus.EXECUTING, timeout=10)
            assert client.post("/api/sessions", json={"user_id": user}, headers=AUTH).status_code == 201
            wait_for(lambda: watch.statuses.get(bytes.fromhex(left)) is messages.GoalStatus.CANCELED, timeout=10)
            wait_for(lambda: services.memory.robot_goals("") == [])
            earlier.close(wait=2.0)
