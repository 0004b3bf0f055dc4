"""The service driving named robots behind a real Zenoh router on loopback: listing, assignment, a robot lost."""

import contextlib

import pytest
from fastapi.testclient import TestClient

from hredm.execution.house import load_house
from hredm.memory.store import Memory
from hredm.service.app import create_app
from tests.execution.test_router import named_robot, router, wait_for
from tests.service.conftest import AUTH, ws_url
from tests.service.test_api import until


@pytest.fixture(scope="module")
def house():
    return load_house()


def users(client, *names):
    return [client.post("/api/users", json={"display_name": n}, headers=AUTH).json()["id"] for n in names]


def start(client, user_id, robot=None):
    body = {"user_id": user_id} | ({"robot": robot} if robot else {})
    return client.post("/api/sessions", json=body, headers=AUTH)


@contextlib.contextmanager
def service_with_two_robots(settings, house):
    """A router, robots r1 and r2 behind it, and a service that drives them, once it lists both."""
    with (
        router() as endpoint,
        named_robot(house, endpoint, "r1"),
        named_robot(house, endpoint, "r2"),
        TestClient(create_app(settings.model_copy(update={"robot_router": endpoint}))) as client,
    ):
        wait_for(
            lambda: {r["name"] for r in client.get("/api/robots", headers=AUTH).json() if r["online"]} == {"r1", "r2"}
        )
        yield client


def test_sessions_drive_one_named_robot_each_chosen_or_free(settings, house):
    with service_with_two_robots(settings, house) as client:
        listed = client.get("/api/robots", headers=AUTH).json()
        default = {"camera_topic": "camera/image_raw/compressed", "camera_topic_set": False}
        assert listed == [
            {"name": "r1", "online": True, "session_id": None, **default},
            {"name": "r2", "online": True, "session_id": None, **default},
        ]
        ann, bob, cy = users(client, "Ann", "Bob", "Cy")
        first = start(client, ann, "r2").json()
        assert first["robot_name"] == "r2"
        taken = start(client, bob, "r2")
        assert taken.status_code == 409 and "robot r2 is driven by another session" in taken.json()["detail"]
        assert start(client, bob).json()["robot_name"] == "r1"  # the free one
        none = start(client, cy)
        assert none.status_code == 409 and "no robot is free: 2 online" in none.json()["detail"]
        unknown = start(client, cy, "r9")
        assert unknown.status_code == 409 and "robot r9 is not online" in unknown.json()["detail"]
        bad = start(client, cy, "r/1")
        assert bad.status_code == 422
        driven = {r["name"]: r["session_id"] for r in client.get("/api/robots", headers=AUTH).json()}
        assert driven["r2"] == first["id"] and driven["r1"] is not None
        stop = client.post(f"/api/sessions/{first['id']}/control", json={"action": "stop"}, headers=AUTH)
        assert stop.json()["state"] == "stopped"
        assert start(client, cy).json()["robot_name"] == "r2"  # free again


def test_a_robot_that_goes_offline_mid_task_fails_its_task_and_the_session_is_told(settings, house):
    with router() as endpoint, TestClient(create_app(settings.model_copy(update={"robot_router": endpoint}))) as c:
        (ann,) = users(c, "Ann")
        with named_robot(house, endpoint, "slow", speedup=0.3):
            wait_for(lambda: c.get("/api/robots", headers=AUTH).json() != [])
            session = start(c, ann).json()
            assert session["robot_name"] == "slow"
            ws = c.websocket_connect(ws_url(c, session["id"]))
            ws.__enter__()
            ws.receive_json()
            ws.send_json({"type": "emotion", "emotion": "anger"})
            proposal, _ = until(ws, "proposal")
            ws.send_json({"type": "consent", "accept": True, "proposal": proposal["id"]})
            until(ws, "robot")  # it drives (slowly)
        # The robot's thread stopped and withdrew its token: offline at once, while the task was running.
        # Its action server's token goes too, maybe first: the task's outcome may come before robot_link.
        link, before = until(ws, "robot_link")
        assert link == {"session": session["id"], "type": "robot_link", "robot": "slow", "online": False}
        outcome = next((e for e in before if e["type"] == "outcome"), None) or until(ws, "outcome")[0]
        assert outcome["result"] != "succeeded"
        assert "offline" in outcome["reason"] or "action server left the bus" in outcome["reason"]
        ws.send_json({"type": "emotion", "emotion": "anger"})
        ws.__exit__(None, None, None)
        assert c.get("/api/robots", headers=AUTH).json() == [
            {
                "name": "slow",
                "online": False,
                "session_id": session["id"],
                "camera_topic": "camera/image_raw/compressed",
                "camera_topic_set": False,
            }
        ]
        later = start(c, ann)
        assert later.status_code == 409 and "no robot is free: 0 online" in later.json()["detail"]


def test_each_robots_camera_topic_is_set_over_the_api_kept_in_the_memory_and_taken_by_its_camera_sessions(
    settings, house
):
    settings = settings.model_copy(update={"robot_camera": True, "robot_camera_topic": ["r2=eyes/compressed"]})
    topic = "head_camera/image_raw/compressed"
    with service_with_two_robots(settings, house) as client:
        put = client.put("/api/robots/r1/camera", json={"topic": topic}, headers=AUTH)
        assert put.status_code == 200, put.text
        assert put.json() == {
            "name": "r1",
            "online": True,
            "session_id": None,
            "camera_topic": topic,
            "camera_topic_set": True,
        }
        later = client.put("/api/robots/r9/camera", json={"topic": "cam/image_raw"}, headers=AUTH)  # not here yet
        assert later.status_code == 200 and later.json()["online"] is False
        for bad in ({"topic": "/absolute"}, {"topic": "a b"}, {"topic": "x" * 201}, {"topic": 3}, {}, {"t": "a"}):
            refused = client.put("/api/robots/r1/camera", json=bad, headers=AUTH)
            assert refused.status_code == 422, bad
        assert client.put("/api/robots/r-1/camera", json={"topic": "a"}, headers=AUTH).status_code == 422
        assert client.put("/api/robots/r1/camera", json={"topic": "a"}).status_code == 401
        listed = {r["name"]: r for r in client.get("/api/robots", headers=AUTH).json()}
        assert listed["r1"]["camera_topic"] == topic  # the refusals changed nothing
        assert listed["r2"] == {  # the service's own, per robot (--robot-camera-topic r2=…)
            "name": "r2",
            "online": True,
            "session_id": None,
            "camera_topic": "eyes/compressed",
            "camera_topic_set": False,
        }
        assert listed["r9"]["online"] is False and listed["r9"]["camera_topic"] == "cam/image_raw"
        (ann, bob) = users(client, "Ann", "Bob")
        body = {"user_id": ann, "robot": "r1", "mode": "camera", "camera": "robot"}
        session = client.post("/api/sessions", json=body, headers=AUTH).json()
        assert session["camera"]["topic"] == topic
        asked = {**body, "user_id": bob, "robot": "r2", "camera_topic": "other/image_raw"}  # a session's own wins
        assert client.post("/api/sessions", json=asked, headers=AUTH).json()["camera"]["topic"] == "other/image_raw"
        cleared = client.put("/api/robots/r1/camera", json={"topic": None}, headers=AUTH).json()
        assert cleared["camera_topic"] == "camera/image_raw/compressed" and cleared["camera_topic_set"] is False
        assert client.get(f"/api/sessions/{session['id']}", headers=AUTH).json()["camera"]["topic"] == topic
    with TestClient(create_app(settings.model_copy(update={"robot_router": None}))) as client:
        assert client.get("/api/robots", headers=AUTH).json() == []
        refused = client.put("/api/robots/r1/camera", json={"topic": topic}, headers=AUTH)
        assert refused.status_code == 409 and "drives no named robots" in refused.json()["detail"]
    memory = Memory(settings.db)
    try:
        assert memory.robot_camera_topics() == {"r9": "cam/image_raw"}  # kept in the file; r1's was cleared
    finally:
        memory.close()
    with service_with_two_robots(settings.model_copy(update={"robot_camera": False}), house) as client:
        refused = client.put("/api/robots/r1/camera", json={"topic": topic}, headers=AUTH)
        assert refused.status_code == 409 and "--robot-camera" in refused.json()["detail"]
        assert client.put("/api/robots/r9/camera", json={"topic": None}, headers=AUTH).status_code == 200
        assert client.get("/api/robots", headers=AUTH).json()[-1]["name"] == "r2"  # r9 forgotten


def test_a_named_robot_without_a_fleet_is_a_clear_error(client):
    (ann,) = users(client, "Ann")
    refused = start(client, ann, "r1")  # a valid request the service cannot serve as it runs: 409, not 422
    assert refused.status_code == 409 and "drives no named robots" in refused.json()["detail"]
    for bad in ("0", "r-1", "a__b", "_r", "x" * 41):  # not ROS 2 names: refused by the schema itself
        assert start(client, ann, bad).status_code == 422, bad
    schema = client.get("/openapi.json").json()["components"]["schemas"]["NewSession"]["properties"]["robot"]
    assert "^[A-Za-z](?:_?[A-Za-z0-9])*_?$" in str(schema)
    assert client.get("/api/robots", headers=AUTH).json() == []


def test_serve_takes_one_robot_or_a_fleet_not_both(monkeypatch, tmp_path):
    from tests.service.conftest import TOKEN
    from tests.service.test_reliability import run_serve

    args = ["--db", str(tmp_path / "m.db"), "--robot", "tcp/127.0.0.1:7447", "--robot-router", "tcp/127.0.0.1:7448"]
    result, captured = run_serve(monkeypatch, args, {"HREDM_API_TOKEN": TOKEN})
    assert result.exit_code == 1 and "give one of them" in result.output and not captured


def test_the_fleet_over_tls_with_user_and_password(settings, house, pki):
    from pydantic import SecretStr

    from hredm.errors import BusError
    from hredm.execution.bus.action_server import RobotServer
    from hredm.execution.bus.keys import robot_prefix
    from hredm.execution.bus.session import BusConfig, open_session
    from hredm.execution.speech import LogSpeaker
    from tests.execution.helpers import free_port

    endpoint = f"tls/localhost:{free_port()}"
    router_config = BusConfig(
        listen=(endpoint,),
        mode="router",
        tls_certificate=str(pki / "cert.pem"),
        tls_key=str(pki / "key.pem"),
        users_file=str(pki / "users.txt"),
    )
    robot_config = BusConfig(
        connect=(endpoint,),
        mode="client",
        prefix=robot_prefix("robot1"),
        tls_root_ca=str(pki / "ca.pem"),
        user="robot1",
        password="robot-secret",
    )
    secure = {"robot_router": endpoint, "bus_tls_root_ca": pki / "ca.pem", "bus_user": "service"}
    with open_session(router_config), open_session(robot_config) as bus:
        robot = RobotServer(bus, robot_config, house, LogSpeaker(), name="robot1")
        wrong = settings.model_copy(update=secure | {"bus_password": SecretStr("nope")})
        with pytest.raises(BusError, match="cannot open the bus"), TestClient(create_app(wrong)):
            pass
        right = settings.model_copy(update=secure | {"bus_password": SecretStr("service-secret")})
        with TestClient(create_app(right)) as client:
            wait_for(lambda: client.get("/api/robots", headers=AUTH).json() != [])
            assert client.get("/api/robots", headers=AUTH).json()[0]["name"] == "robot1"
        robot.close()


def test_an_automatic_choice_taken_a_moment_ago_by_another_replica_moves_on_to_the_next(settings, house):
    from hredm.memory.store import Memory

    with service_with_two_robots(settings, house) as client:
        ann, bob = users(client, "Ann", "Bob")
        other = Memory(settings.db, owner="another-replica")
        other.start_session(bob, "simulation", robot="r1")  # the other replica took r1 …
        manager = client.app.state.services.sessions
        manager.memory.robot_sessions = lambda: {}  # … after this one looked (it still thinks r1 is free)
        manager._rng.choice = lambda free: free[0]  # and it picks r1 first
        session = start(client, ann)
        assert session.status_code == 201 and session.json()["robot_name"] == "r2"
        other.close()


def test_a_start_refused_a_busy_robot_leaves_its_running_task_alone(settings, house):
    import time

    with (
        router() as endpoint,
        named_robot(house, endpoint, "slow", speedup=0.3) as server,
        TestClient(create_app(settings.model_copy(update={"robot_router": endpoint}))) as c,
    ):
        wait_for(lambda: c.get("/api/robots", headers=AUTH).json() != [])
        ann, bob = users(c, "Ann", "Bob")
        session = start(c, ann, "slow").json()
        with c.websocket_connect(ws_url(c, session["id"])) as ws:
            ws.receive_json()
            ws.send_json({"type": "emotion", "emotion": "anger"})
            proposal, _ = until(ws, "proposal")
            ws.send_json({"type": "consent", "accept": True, "proposal": proposal["id"]})
            until(ws, "robot")
            assert server.active is not None
            refused = start(c, bob, "slow")
            assert refused.status_code == 409
            time.sleep(0.5)
            assert server.active is not None  # Bob's refused claim cancelled nothing of Ann's
            c.post(f"/api/sessions/{session['id']}/control", json={"action": "stop"}, headers=AUTH)
