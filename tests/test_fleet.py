"""A whole fleet as processes: PostgreSQL, one Zenoh router, two service replicas, three robots, six users.

Every part is real and on loopback: a temporary PostgreSQL cluster, ``hredm bus router``, ``hredm serve`` twice on
one database, ``hredm robot serve --name`` three times; simulated people drive their sessions over the API and
the WebSocket as a console does.
"""

import json
import threading
import time

import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.models import PaperQModel
from hredm.decision.qlearning import get_preset
from hredm.emotions import Emotion
from hredm.memory.pgcluster import unavailable_reason

pytestmark = pytest.mark.skipif(unavailable_reason() is not None, reason=f"no PostgreSQL here: {unavailable_reason()}")
pytest.importorskip("psycopg")
CATALOG = load_catalog("simulation")


@pytest.fixture(scope="module")
def fleet():
    from hredm.fleet import run_fleet

    with run_fleet(replicas=2, robots=3, speedup=40.0) as running:
        yield running


def replay(first_version, interactions):
    """The paper's Q-learning applied to a user's logged interactions, in order, from the table their first
    learned interaction produced (the table before it was a random initialisation): the model they must have."""
    model = PaperQModel(CATALOG, get_preset("online"), np.random.default_rng(0))
    model.agent.q = first_version.copy()
    ids = list(CATALOG.ids)
    learned = [i for i in interactions if i["model_version"] is not None]  # the others taught nothing
    for i in learned[1:]:
        after = Emotion.parse(i["emotion_after"]) if i["accepted"] and i["emotion_after"] else None
        model.learn(Emotion.parse(i["emotion_before"]), ids.index(i["behavior"]), i["accepted"], after)
    return model.values()


def stored_versions(url, user_id):
    import psycopg

    from hredm.decision.qtable import QTable

    with psycopg.connect(url) as conn:
        rows = conn.execute("SELECT version, qtable FROM models WHERE user_id = %s ORDER BY version", (user_id,))
        return [(version, QTable.from_json(document).values) for version, document in rows]


@pytest.mark.timeout(300)
def test_six_users_two_replicas_three_robots(fleet):
    from hredm.fleet import request, simulated_user, start_session

    one, two = fleet.services
    users = [request(f"{one}/api/users", fleet.token, "POST", {"display_name": f"P{i}"})[1]["id"] for i in range(6)]
    preferred = {"anger": {"listening_music"}, "sadness": {"chatting"}, "neutral": {"reading"}}
    drives, failures = {}, []

    def person(index, user_id):
        url = fleet.services[index % 2]
        try:
            for round_ in range(2):  # two sessions each, not always on the same robot
                session = start_session(url, fleet.token, user_id, wait=120)
                drive = simulated_user(url, fleet.token, session, 3, seed=10 * index + round_, preferred=preferred)
                drives.setdefault(user_id, []).append(drive)
        except Exception as exc:  # collected and asserted below
            failures.append(f"{user_id}: {exc!r}")

    threads = [threading.Thread(target=person, args=(i, u)) for i, u in enumerate(users)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(240)
    assert failures == []
    robots_used = {d.robot for ds in drives.values() for d in ds}
    assert robots_used <= {"robot1", "robot2", "robot3"} and len(robots_used) >= 2
    for user_id in users:
        seen = [i["id"] for d in drives[user_id] for i in d.interactions]
        for url in fleet.services:  # both replicas read the same log
            status, logged = request(f"{url}/api/interactions?user_id={user_id}", fleet.token)
            assert status == 200
            assert [i["id"] for i in logged] == sorted(seen) and len(set(seen)) == len(seen) == 6  # exactly once
        learned = [i["model_version"] for i in logged if i["model_version"] is not None]
        versions = stored_versions(fleet.database, user_id)
        assert [v for v, _ in versions] == learned == list(range(1, len(learned) + 1))  # one version each
        status, model = request(f"{two}/api/users/{user_id}/model", fleet.token)
        assert status == 200 and model["version"] == len(learned)
        assert np.allclose(versions[-1][1], replay(versions[0][1], logged), rtol=0, atol=1e-12), user_id


@pytest.mark.timeout(120)
def test_a_second_session_is_refused_by_the_other_replica(fleet):
    from hredm.fleet import request

    one, two = fleet.services
    ann = request(f"{one}/api/users", fleet.token, "POST", {"display_name": "Ann"})[1]["id"]
    status, session = request(f"{one}/api/sessions", fleet.token, "POST", {"user_id": ann})
    assert status == 201
    status, refused = request(f"{two}/api/sessions", fleet.token, "POST", {"user_id": ann})
    assert status == 409 and "already has an open session (on another service process)" in refused["detail"]
    request(f"{one}/api/sessions/{session['id']}/control", fleet.token, "POST", {"action": "stop"})
    status, again = request(f"{two}/api/sessions", fleet.token, "POST", {"user_id": ann})
    assert status == 201  # once it ended, the other replica serves her
    request(f"{two}/api/sessions/{again['id']}/control", fleet.token, "POST", {"action": "stop"})


@pytest.mark.timeout(120)
def test_a_robot_killed_mid_task_fails_safe_and_is_reported_offline(fleet):
    import subprocess

    from websockets.sync.client import connect

    from hredm.fleet import HREDM, request

    one = fleet.services[0]
    name = "slowbot"  # a robot of its own, slow enough to be caught mid-task
    command = [*HREDM, "robot", "serve", "--connect", fleet.router, "--name", name, "--speedup", "0.5"]
    fleet.robots[name] = process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    fleet.processes.append(process)
    deadline = time.monotonic() + 30
    while not any(r["name"] == name and r["online"] for r in request(f"{one}/api/robots", fleet.token)[1]):
        assert time.monotonic() < deadline, "the robot never came online"
        time.sleep(0.1)
    bo = request(f"{one}/api/users", fleet.token, "POST", {"display_name": "Bo"})[1]["id"]
    status, session = request(f"{one}/api/sessions", fleet.token, "POST", {"user_id": bo, "robot": name})
    assert status == 201 and session["robot_name"] == name
    ticket = request(f"{one}/api/sessions/{session['id']}/ticket", fleet.token, "POST")[1]["ticket"]
    url = one.replace("http://", "ws://") + f"/api/sessions/{session['id']}/ws?ticket={ticket}"
    with connect(url) as ws:

        def until(kind):
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                event = json.loads(ws.recv(timeout=30))
                if event["type"] == kind:
                    return event
            raise AssertionError(f"no {kind}")

        until("hello")
        ws.send(json.dumps({"type": "emotion", "emotion": "anger"}))
        proposal = until("proposal")
        ws.send(json.dumps({"type": "consent", "accept": True, "proposal": proposal["id"]}))
        until("robot")  # it has started driving
        fleet.kill_robot(name)
        # Two tokens go, each in its own time: the robot's own (the console hears robot_link) and its action
        # server's (the task fails at once): the events come in either order.
        seen: dict[str, dict] = {}
        deadline = time.monotonic() + 30
        while not {"robot_link", "outcome"} <= seen.keys():
            assert time.monotonic() < deadline, f"only {sorted(seen)} within 30 s"
            event = json.loads(ws.recv(timeout=30))
            seen.setdefault(event["type"], event)
        link, outcome = seen["robot_link"], seen["outcome"]
        assert link["robot"] == name and link["online"] is False
        assert outcome["result"] in ("failed", "unknown")
        assert "offline" in outcome["reason"] or "left the bus" in outcome["reason"]  # its token may go first
    listed = {r["name"]: r for r in request(f"{one}/api/robots", fleet.token)[1]}
    assert listed[name]["online"] is False
    request(f"{one}/api/sessions/{session['id']}/control", fleet.token, "POST", {"action": "stop"})
