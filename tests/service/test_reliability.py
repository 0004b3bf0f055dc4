"""Regression tests of the faults found from outside (issue 13's first section), each against the real app on a
real SQLite file: a consent that is not a real yes, a database locked by another process, one user with many
sessions, bodies and frames over the limits, settings, and the error mapping."""

import contextlib
import hashlib
import io
import json
import sqlite3
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from hredm.errors import BusError, DataFileError, NotFoundError, PlanningError
from hredm.memory.store import Memory
from hredm.service.app import create_app
from hredm.service.settings import Settings
from tests.service.conftest import AUTH, TOKEN, ws_url
from tests.service.test_api import until

NOT_A_YES = ["false", "no", "true", "yes", 1, 0, None, [], {}, "True"]


def start(client, user_id, **body):
    response = client.post("/api/sessions", json={"user_id": user_id, **body}, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()


@pytest.mark.parametrize("accept", NOT_A_YES)
def test_a_websocket_consent_that_is_not_the_literal_true_never_makes_the_robot_act(client, user, accept):
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_text(json.dumps({"type": "emotion", "emotion": "sadness"}))
        proposal, _ = until(ws, "proposal")
        ws.send_text(json.dumps({"type": "consent", "accept": accept, "proposal": proposal["id"]}))
        error, seen = until(ws, "error")
        assert "invalid consent command" in error["detail"] and "accept" in error["detail"]
        assert not any(e["type"] in ("consent", "outcome") for e in seen)
        assert client.get(f"/api/sessions/{session['id']}", headers=AUTH).json()["asking"] is not None
        ws.send_text(json.dumps({"type": "consent", "accept": False, "proposal": proposal["id"]}))  # a real no
        record, seen = until(ws, "interaction")
    assert record["outcome"] == "declined" and not record["accepted"] and not record["executed"]
    assert not any(e["type"] == "outcome" for e in seen)


@pytest.mark.parametrize("accept", NOT_A_YES)
def test_a_rest_consent_that_is_not_the_literal_true_is_refused(client, user, accept):
    session = start(client, user["id"])
    client.post(f"/api/sessions/{session['id']}/emotion", json={"emotion": "sadness"}, headers=AUTH)
    for _ in range(100):
        state = client.get(f"/api/sessions/{session['id']}", headers=AUTH).json()
        if state["asking"]:
            break
        time.sleep(0.02)
    body = {"accept": accept, "proposal": state["proposal"]}
    response = client.post(f"/api/sessions/{session['id']}/consent", json=body, headers=AUTH)
    assert response.status_code == 422
    assert client.get(f"/api/sessions/{session['id']}", headers=AUTH).json()["asking"] is not None
    assert client.get("/api/interactions", headers=AUTH).json() == []


def test_the_channel_takes_only_true_itself_as_a_yes(client, user):
    session = start(client, user["id"])
    live = client.app.state.services.sessions.get(session["id"])
    live.channel.offer(live.catalog.behaviors[0])
    assert live.answer("false", "click")  # type: ignore[arg-type]  # a caller that slips past the models
    assert live.channel.ask(live.catalog.behaviors[0], 0.1)[0].value == "declined"


# -- the database locked by another process ---------------------------------------------------------------------


class Locker:
    """Another process that holds the database's write lock until told to let go."""

    def __init__(self, path):
        code = (
            "import sqlite3, sys; c = sqlite3.connect(sys.argv[1], isolation_level=None); "
            "c.execute('BEGIN IMMEDIATE'); print('locked', flush=True); sys.stdin.readline(); c.execute('ROLLBACK')"
        )
        self.process = subprocess.Popen(
            [sys.executable, "-c", code, str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        assert self.process.stdout.readline().strip() == "locked"

    def release(self):
        self.process.stdin.write("\n")
        self.process.stdin.flush()
        self.process.wait(10)


@pytest.fixture
def quick_settings(settings):
    return settings.model_copy(update={"db_busy_timeout": 0.2})


def test_a_locked_database_is_a_503_and_never_wedges_the_service(quick_settings):
    with TestClient(create_app(quick_settings)) as client:
        ann = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        locker = Locker(quick_settings.db)
        try:
            for _ in range(3):  # each failed BEGIN used to keep the lock: the second write hung forever
                started = time.monotonic()
                response = client.post("/api/users", json={"display_name": "Bo"}, headers=AUTH)
                assert response.status_code == 503 and "locked by another process" in response.json()["detail"]
                assert time.monotonic() - started < 5
            assert client.get(f"/api/users/{ann['id']}", headers=AUTH).status_code == 200  # reads go on
        finally:
            locker.release()
        assert client.post("/api/users", json={"display_name": "Bo"}, headers=AUTH).status_code == 201
        assert [u["display_name"] for u in client.get("/api/users", headers=AUTH).json()] == ["Ann", "Bo"]
        closed = threading.Thread(target=client.app.state.services.memory.close)
        closed.start()
        closed.join(5)
        assert not closed.is_alive()  # close no longer waits on a lock nobody releases


def test_a_session_whose_database_fails_ends_visibly_is_evicted_and_loses_nothing(quick_settings):
    with TestClient(create_app(quick_settings)) as client:
        user = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        session = start(client, user["id"])
        with client.websocket_connect(ws_url(client, session["id"])) as ws:
            ws.receive_json()
            ws.send_text(json.dumps({"type": "emotion", "emotion": "sadness"}))
            proposal, _ = until(ws, "proposal")
            locker = Locker(quick_settings.db)
            try:
                no = {"type": "consent", "accept": False, "proposal": proposal["id"]}
                ws.send_text(json.dumps(no))  # the decline cannot be written
                error, _ = until(ws, "error")
                state, _ = until(ws, "state")
                while state["state"] != "failed":
                    state, _ = until(ws, "state")
            finally:
                locker.release()
        assert "the session ended" in error["detail"] and "locked" in error["detail"]
        assert client.get(f"/api/sessions/{session['id']}", headers=AUTH).status_code == 404
        assert client.get("/api/interactions", headers=AUTH).json() == []  # nothing half-written
        again = start(client, user["id"])  # the user is served again once the database is back
        assert again["state"] == "running"


def test_a_memory_whose_begin_fails_releases_its_lock(tmp_path):
    memory = Memory(tmp_path / "m.db", busy_timeout=0.1)
    locker = Locker(tmp_path / "m.db")
    try:
        from hredm.errors import StorageError

        with pytest.raises(StorageError, match="locked by another process"):
            memory.create_user("Ann")
        acquired = memory.backend._lock.acquire(timeout=1)
        assert acquired
        memory.backend._lock.release()
    finally:
        locker.release()
    assert memory.create_user("Ann").display_name == "Ann"


# -- one user, one session ------------------------------------------------------------------------------------


def test_concurrent_session_starts_for_one_user_leave_exactly_one_running(client, user):
    answers = []

    def begin():
        answers.append(client.post("/api/sessions", json={"user_id": user["id"]}, headers=AUTH))

    threads = [threading.Thread(target=begin) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(30)
    assert all(a.status_code == 201 for a in answers)
    live = client.app.state.services.sessions.live()
    assert len(live) == 1 and live[0].user_id == user["id"]
    assert len(client.app.state.services.memory.open_sessions()) == 1
    running = [
        a.json()["id"]
        for a in answers
        if client.get(f"/api/sessions/{a.json()['id']}", headers=AUTH).status_code == 200
    ]
    assert running == [live[0].id]


def test_the_database_itself_refuses_a_second_open_session(tmp_path):
    from hredm.errors import ConflictError

    memory = Memory(tmp_path / "m.db")
    ann = memory.create_user("Ann")
    first = memory.start_session(ann.id, "simulation")
    with pytest.raises(ConflictError, match="already has an open session"):
        memory.start_session(ann.id, "simulation")
    memory.end_session(first)
    assert memory.start_session(ann.id, "simulation") != first


def test_a_websocket_stop_evicts_the_session(client, user):
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_text(json.dumps({"type": "control", "action": "stop"}))
        until(ws, "state")
    for _ in range(100):
        if client.get(f"/api/sessions/{session['id']}", headers=AUTH).status_code == 404:
            break
        time.sleep(0.02)
    assert client.get(f"/api/sessions/{session['id']}", headers=AUTH).status_code == 404
    assert client.app.state.services.sessions.live() == []


def test_the_session_and_user_caps(settings):
    with TestClient(create_app(settings.model_copy(update={"max_sessions": 1, "max_users": 2}))) as client:
        ann, bo = (client.post("/api/users", json={"display_name": n}, headers=AUTH).json() for n in ("Ann", "Bo"))
        third = client.post("/api/users", json={"display_name": "Cy"}, headers=AUTH)
        assert third.status_code == 503 and "2 users" in third.json()["detail"]
        start(client, ann["id"])
        second = client.post("/api/sessions", json={"user_id": bo["id"]}, headers=AUTH)
        assert second.status_code == 503 and "1 sessions are live" in second.json()["detail"]
        assert start(client, ann["id"])["state"] == "running"  # the same user replaces their own


# -- bodies, frames, queues --------------------------------------------------------------------------------------


def test_a_chunked_body_over_the_limit_is_refused_and_never_echoed(client):
    chunk = b'{"display_name": "' + b"A" * 60_000

    def body():
        for _ in range(35):  # about 2 MiB, with no Content-Length
            yield chunk

    response = client.post("/api/users", content=body(), headers={**AUTH, "Content-Type": "application/json"})
    assert response.status_code == 413 and len(response.content) < 200
    assert client.get("/api/users", headers=AUTH).json() == []


def test_validation_errors_do_not_echo_the_input(client):
    name = "SECRET-" + "x" * 100
    response = client.post("/api/users", json={"display_name": name}, headers=AUTH)
    assert response.status_code == 422 and "SECRET" not in response.text
    assert response.json()["detail"][0]["loc"] == ["body", "display_name"]


def test_a_small_frame_that_would_decode_to_a_huge_image_is_refused_unread(client, user):
    buffer = io.BytesIO()
    Image.new("1", (12_000, 12_000)).save(buffer, format="PNG")  # 20 kB that decode to 144 megapixels
    assert len(buffer.getvalue()) < 300_000
    session = start(client, user["id"], mode="camera")
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_bytes(buffer.getvalue())
        error, _ = until(ws, "error")
    assert "12000×12000 pixels is over the limit" in error["detail"]


def test_a_watcher_that_never_reads_loses_its_oldest_events_not_the_services_memory():
    import asyncio

    from hredm.service.sessions import QUEUE_SIZE, EventHub

    async def scenario():
        hub = EventHub()
        queue = hub.subscribe()
        for i in range(QUEUE_SIZE * 3):
            hub.publish({"type": "observation", "i": i})
        await asyncio.sleep(0.05)
        return hub, queue

    hub, queue = asyncio.run(scenario())
    assert queue.qsize() == QUEUE_SIZE and hub.dropped == QUEUE_SIZE * 2
    assert len(hub.history) == 200


def test_stored_frames_are_capped_per_user(tmp_path, monkeypatch):
    import hredm.memory.store as memory_module

    monkeypatch.setattr(memory_module, "FRAMES_PER_USER", 5)
    memory = Memory(tmp_path / "m.db")
    ann = memory.create_user("Ann", store_frames=True)
    for i in range(12):
        memory.store_frame(ann.id, bytes([i]))
    assert memory.count("frames", ann.id) == 5


# -- settings --------------------------------------------------------------------------------------------------


def run_serve(monkeypatch, args, env=None):
    """``hredm serve`` up to the point where it would listen: the app and uvicorn's arguments."""
    import uvicorn
    from typer.testing import CliRunner

    from hredm.cli.main import app

    captured = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kwargs: captured.update(app=app, **kwargs))
    for name, value in (env or {}).items():
        monkeypatch.setenv(name, value)
    result = CliRunner().invoke(app, ["serve", *args])
    return result, captured


def test_serve_takes_its_settings_from_the_environment_unless_given(tmp_path, monkeypatch):
    env = {"HREDM_DB": str(tmp_path / "env.db"), "HREDM_PORT": "8999", "HREDM_API_TOKEN": TOKEN}
    result, captured = run_serve(monkeypatch, [], env)
    assert result.exit_code == 0, result.output
    assert captured["app"].state.settings.db == tmp_path / "env.db" and captured["port"] == 8999
    result, captured = run_serve(monkeypatch, ["--db", str(tmp_path / "cli.db")], env)
    assert captured["app"].state.settings.db == tmp_path / "cli.db"  # an option given wins
    assert captured["access_log"] is False and captured["host"] == "127.0.0.1"
    result, captured = run_serve(monkeypatch, ["--detect-width", "8"], env)
    assert result.exit_code == 1 and not captured
    assert "invalid settings: detect_width: Input should be greater than or equal to 32" in result.output


def test_serve_refuses_a_short_token_and_a_remote_bind_without_tls(tmp_path, monkeypatch):
    result, _ = run_serve(monkeypatch, ["--db", str(tmp_path / "m.db")], {"HREDM_API_TOKEN": "short"})
    assert result.exit_code == 1 and "at least 16 characters" in result.output
    args = ["--db", str(tmp_path / "m.db"), "--host", "0.0.0.0"]
    result, captured = run_serve(monkeypatch, args, {"HREDM_API_TOKEN": TOKEN})
    assert result.exit_code == 1 and "without TLS" in result.output and not captured
    result, captured = run_serve(monkeypatch, [*args, "--allow-insecure-remote"], {"HREDM_API_TOKEN": TOKEN})
    assert result.exit_code == 0 and "warning: serving on 0.0.0.0 without TLS" in result.output
    assert captured["host"] == "0.0.0.0"


# -- the error mapping -----------------------------------------------------------------------------------------


class GoneUser(NotFoundError):
    pass


@pytest.mark.parametrize(
    ("error", "status"),
    [
        (GoneUser("no user"), 404),  # a subclass answers with its parent's status
        (BusError("the robot does not answer"), 503),
        (PlanningError("unreachable", "no path to the kitchen"), 422),
        (DataFileError("/srv/hredm/secret/folder/map.yaml", "bad field"), 422),
    ],
)
def test_errors_map_by_isinstance_and_never_carry_absolute_paths(settings, error, status):
    app = create_app(settings)

    @app.get("/boom")
    def boom():
        raise error

    with TestClient(app) as client:
        response = client.get("/boom")
    assert response.status_code == status
    assert "/srv/hredm" not in response.text


def test_every_error_class_is_an_hredm_error_with_a_status():
    import hredm.errors as errors

    classes = [c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, Exception)]
    assert len(classes) >= 11 and all(issubclass(c, errors.HredmError) and 400 <= c.status < 600 for c in classes)


def test_recognition_of_frames_is_not_needed_for_simulation_sessions(client, user):
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_bytes(np.zeros(10, dtype=np.uint8).tobytes())
        error, _ = until(ws, "error")
    assert "simulation mode" in error["detail"]


# -- found by the hostile review -----------------------------------------------------------------------------


@pytest.fixture
def impatient(settings):
    """A client of a service whose proposals time out after half a second, and a user of it."""
    with TestClient(create_app(settings.model_copy(update={"consent_timeout": 0.5}))) as client:
        yield client, client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()


def test_a_yes_meant_for_an_earlier_proposal_or_sent_blind_answers_nothing(impatient):
    client, user = impatient
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_text(json.dumps({"type": "emotion", "emotion": "sadness"}))
        first, _ = until(ws, "proposal")
        until(ws, "interaction")  # it times out: a no
        ws.send_text(json.dumps({"type": "emotion", "emotion": "sadness"}))
        second, _ = until(ws, "proposal")
        assert second["id"] == first["id"] + 1
        ws.send_text(json.dumps({"type": "consent", "accept": True, "proposal": first["id"]}))  # late
        ws.send_text(json.dumps({"type": "consent", "accept": True, "proposal": second["id"] + 1}))  # a guess
        errors = [until(ws, "error")[0]["detail"] for _ in range(2)]
        record, seen = until(ws, "interaction")
    assert all("not the one being asked" in e for e in errors)
    assert record["outcome"] == "declined" and record["consent_via"] == "timeout" and not record["executed"]
    assert not any(e["type"] == "outcome" for e in seen)
    missing = client.post(f"/api/sessions/{session['id']}/consent", json={"accept": True}, headers=AUTH)
    assert missing.status_code == 422  # no answer without the proposal it answers


def test_withdrawing_consent_ends_the_live_session_at_once(client, user):
    session = start(client, user["id"])
    changed = client.patch(f"/api/users/{user['id']}", json={"consent": False}, headers=AUTH)
    assert changed.status_code == 200 and changed.json()["consent"] is False
    assert client.get(f"/api/sessions/{session['id']}", headers=AUTH).status_code == 404
    refused = client.post("/api/sessions", json={"user_id": user["id"]}, headers=AUTH)
    assert refused.status_code == 409 and "not consented" in refused.json()["detail"]


def test_a_yes_given_while_paused_answers_nothing_and_a_stop_then_lapses_the_proposal(client, user):
    """Issue 37: a yes while paused was recorded as "no (paused)" and learned; now it is refused, and the proposal
    waits (nothing recorded or learned) until the session resumes, or, stopped, is recorded as stopped."""
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_text(json.dumps({"type": "emotion", "emotion": "sadness"}))
        proposal, _ = until(ws, "proposal")
        ws.send_text(json.dumps({"type": "control", "action": "pause"}))
        until(ws, "state")
        ws.send_text(json.dumps({"type": "consent", "accept": True, "proposal": proposal["id"]}))
        refused, seen = until(ws, "error")
        assert refused["status"] == 409 and not any(e["type"] == "interaction" for e in seen)
        ws.send_text(json.dumps({"type": "control", "action": "stop"}))
        record, seen = until(ws, "interaction")
    assert not record["executed"] and record["consent_via"] == "stopped" and record["reward"] is None
    assert not any(e["type"] == "outcome" for e in seen)


def test_session_ids_are_never_reused_after_a_user_is_deleted(client):
    ann = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
    first = start(client, ann["id"])
    stale = ws_url(client, first["id"])
    assert client.delete(f"/api/users/{ann['id']}", headers=AUTH).status_code == 204
    bo = client.post("/api/users", json={"display_name": "Bo"}, headers=AUTH).json()
    second = start(client, bo["id"])
    assert second["id"] != first["id"]
    from starlette.websockets import WebSocketDisconnect

    with pytest.raises(WebSocketDisconnect), client.websocket_connect(stale) as ws:
        ws.receive_json()  # the deleted user's ticket opens nothing


def test_deleting_a_user_while_their_session_starts_leaves_no_session(client):
    for _ in range(5):
        user = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        uid = user["id"]
        threads = [
            threading.Thread(
                target=client.post, args=("/api/sessions",), kwargs={"json": {"user_id": uid}, "headers": AUTH}
            ),
            threading.Thread(target=client.delete, args=(f"/api/users/{uid}",), kwargs={"headers": AUTH}),
        ]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(30)
        if client.get(f"/api/users/{user['id']}", headers=AUTH).status_code == 404:
            assert [s for s in client.app.state.services.sessions.live() if s.user_id == user["id"]] == []


def test_reads_go_on_and_queued_writes_fail_together_while_another_process_holds_the_file(quick_settings):
    with TestClient(create_app(quick_settings)) as client:
        client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH)
        locker = Locker(quick_settings.db)
        try:
            answers, took = [], []

            def write():
                began = time.monotonic()
                answers.append(client.post("/api/users", json={"display_name": "Bo"}, headers=AUTH).status_code)
                took.append(time.monotonic() - began)

            threads = [threading.Thread(target=write) for _ in range(4)]
            for thread in threads:
                thread.start()
            began = time.monotonic()
            assert client.get("/api/users", headers=AUTH).status_code == 200
            assert time.monotonic() - began < 0.5  # a read never waits for the lock
            for thread in threads:
                thread.join(30)
        finally:
            locker.release()
        assert answers == [503] * 4 and max(took) < 3


def test_deeply_nested_json_on_the_socket_is_an_error_not_a_crash(client, user):
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_text("[" * 200_000 + "]" * 200_000)
        error, _ = until(ws, "error")
        assert "expected a JSON object" in error["detail"]
        ws.send_text(json.dumps({"type": "consent", "accept": True, "x" * 100_000: 1, "proposal": 1}))
        error, _ = until(ws, "error")
    assert len(error["detail"]) < 400  # an unknown field's name is not echoed whole


def test_long_ids_are_refused_not_echoed(client):
    response = client.get("/api/users/" + "a" * 5000, headers=AUTH)
    assert response.status_code == 422 and len(response.text) < 1000


# -- faults: the browser, the disk, a restart ---------------------------------------------------------------------


def test_a_browser_that_disconnects_during_a_proposal_never_makes_the_robot_act(impatient):
    client, user = impatient
    session = start(client, user["id"])
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_text(json.dumps({"type": "emotion", "emotion": "sadness"}))
        until(ws, "proposal")
    for _ in range(100):  # the socket is gone; the proposal runs out
        records = client.get("/api/interactions", headers=AUTH).json()
        if records:
            break
        time.sleep(0.05)
    assert [(r["outcome"], r["consent_via"], r["executed"]) for r in records] == [("declined", "timeout", False)]


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB file system of its own (tmpfs), to fill or make read-only; skipped where mounting is not allowed."""
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.decode().strip()}")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_full_disk_is_a_clear_503_the_service_stays_up_and_nothing_is_half_written(settings, small_disk):
    with TestClient(create_app(settings.model_copy(update={"db": small_disk / "memory.db"}))) as client:
        ann = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        filler = small_disk / "filler"
        with filler.open("wb") as handle, contextlib.suppress(OSError):
            while True:
                handle.write(b"\0" * 65536)
        answers = [client.post("/api/users", json={"display_name": "B" * 80}, headers=AUTH) for _ in range(40)]
        assert {a.status_code for a in answers} >= {503}
        assert all(a.status_code in (201, 503) for a in answers)
        assert "full" in next(a for a in answers if a.status_code == 503).json()["detail"]
        assert client.get("/health").status_code == 200
        filler.unlink()
        assert client.post("/api/users", json={"display_name": "Cy"}, headers=AUTH).status_code == 201
        created = sum(a.status_code == 201 for a in answers)
        assert len(client.get("/api/users", headers=AUTH).json()) == 2 + created  # every 201 is there, whole
        assert client.get(f"/api/users/{ann['id']}", headers=AUTH).status_code == 200
    check = sqlite3.connect(small_disk / "memory.db").execute("PRAGMA integrity_check").fetchone()[0]
    assert check == "ok"


def test_a_read_only_database_is_a_clear_503_and_reads_go_on(client):
    # A tmpfs cannot be remounted read-only while SQLite holds the file open, so the fault is injected in SQLite
    # itself: with query_only every write fails exactly as on a read-only file (SQLITE_READONLY).
    client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH)
    writer = client.app.state.services.memory.backend._db
    writer.execute("PRAGMA query_only = ON")
    try:
        refused = client.post("/api/users", json={"display_name": "Bo"}, headers=AUTH)
        assert refused.status_code == 503 and "read-only" in refused.json()["detail"]
        assert "nothing was written" in refused.json()["detail"]
        assert [u["display_name"] for u in client.get("/api/users", headers=AUTH).json()] == ["Ann"]
    finally:
        writer.execute("PRAGMA query_only = OFF")
    assert client.post("/api/users", json={"display_name": "Bo"}, headers=AUTH).status_code == 201


def test_a_restart_on_the_same_database_keeps_every_model_exactly(settings):
    from tests.service.test_api import run_one_interaction

    with TestClient(create_app(settings)) as client:
        users = [client.post("/api/users", json={"display_name": n}, headers=AUTH).json() for n in ("Ann", "Bo")]
        for user in users:
            run_one_interaction(client, user["id"])
        before = {u["id"]: client.get(f"/api/users/{u['id']}/model/export", headers=AUTH).content for u in users}
    with TestClient(create_app(settings)) as client:
        after = {u["id"]: client.get(f"/api/users/{u['id']}/model/export", headers=AUTH).content for u in users}
        assert client.app.state.services.memory.open_sessions() == []  # nothing left open by the first run
    digest = {k: hashlib.sha256(v).hexdigest() for k, v in before.items()}
    assert digest == {k: hashlib.sha256(v).hexdigest() for k, v in after.items()}


@pytest.mark.timeout(180)  # a wait for an event that never comes fails here, not after the suite's 600 s
def test_a_robot_that_dies_mid_task_fails_safe_and_the_session_recovers_when_it_is_back(tmp_path):
    from tests.execution.test_bus import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"

    def robot():
        command = [sys.executable, "-c", "from hredm.cli.main import run; run()", "robot", "serve"]
        process = subprocess.Popen(
            [*command, "--listen", endpoint, "--speedup", "1"], stderr=subprocess.PIPE, text=True
        )
        assert "robot serving" in process.stderr.readline()
        return process

    process = robot()
    settings = Settings(db=tmp_path / "m.db", api_token=TOKEN, robot_connect=endpoint, robot_timeout=1.5)
    try:
        with TestClient(create_app(settings)) as client:
            user = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
            session = start(client, user["id"])
            with client.websocket_connect(ws_url(client, session["id"])) as ws:
                ws.receive_json()
                ws.send_json({"type": "emotion", "emotion": "anger"})
                proposal, _ = until(ws, "proposal")
                ws.send_json({"type": "consent", "accept": True, "proposal": proposal["id"]})
                until(ws, "robot")  # it is on its way
                process.kill()  # kill -9, mid-task
                process.wait(10)
                outcome, _ = until(ws, "outcome")
                ws.send_json({"type": "emotion", "emotion": "anger"})  # still angry afterwards
                record, _ = until(ws, "interaction")
                assert outcome["result"] == "unknown" and (
                    "stopped reporting" in outcome["reason"] or "left the bus" in outcome["reason"]
                )  # its reports stopped, or (first) the bridge's liveliness token of its action server went
                assert not record["executed"] and record["outcome"] == "unknown" and record["reward"] is None
                process = robot()  # a robot is back on the same endpoint
                # Each try starts from a new reading, as a person's would. Until the service's session has
                # reconnected (Zenoh retries every second or two) and seen the action server's token again, a goal
                # is refused at once: so the tries go on for a while, not a fixed number of times.
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline:
                    ws.send_json({"type": "emotion", "emotion": "anger"})
                    proposal, _ = until(ws, "proposal")
                    ws.send_json({"type": "consent", "accept": True, "proposal": proposal["id"]})
                    outcome, _ = until(ws, "outcome")
                    ws.send_json({"type": "emotion", "emotion": "anger"})
                    until(ws, "interaction")
                    if outcome["result"] == "succeeded":
                        break
                    time.sleep(0.5)
                assert outcome["result"] == "succeeded", outcome["reason"]
            executed = [i["executed"] for i in client.get("/api/interactions", headers=AUTH).json()]
            assert executed[0] is False
    finally:
        process.kill()
        process.wait(10)


def test_an_integral_float_is_the_proposal_id_the_schema_allows_found_by_fuzzing(client, user):
    # JSON Schema's "integer" includes 3.0; Schemathesis sent one and the strict model refused it (a 422 for a
    # schema-valid request). A string or a boolean id stays refused.
    session = start(client, user["id"])
    url = f"/api/sessions/{session['id']}/consent"
    assert client.post(url, json={"accept": False, "proposal": 1.0}, headers=AUTH).status_code == 409  # no proposal
    for bad in ("1", True, 1.5):
        assert client.post(url, json={"accept": False, "proposal": bad}, headers=AUTH).status_code == 422


def test_a_body_that_is_not_utf8_is_a_documented_400_and_405_lists_every_method_found_by_fuzzing(client):
    answer = client.post("/api/users", content=b"\xa9it\x0c", headers={**AUTH, "Content-Type": "application/json"})
    assert answer.status_code in (400, 422)
    documented = client.get("/openapi.json").json()["paths"]["/api/users"]["post"]["responses"]
    assert "400" in documented
    allowed = client.options("/api/users/u-1", headers=AUTH)
    assert allowed.status_code == 405 and set(allowed.headers["allow"].split(", ")) == {"GET", "PATCH", "DELETE"}


def test_a_405_on_a_concrete_path_lists_its_own_methods_not_a_templated_neighbours_found_by_fuzzing(client):
    # /api/studies/conditions also matches /api/studies/{study_id} (GET, DELETE): OpenAPI takes the concrete path.
    for path in ("/api/studies/conditions", "/api/studies/questionnaires"):
        allowed = client.options(path, headers=AUTH)
        assert allowed.status_code == 405 and allowed.headers["allow"] == "GET", path
    assert set(client.options("/api/studies/s-1", headers=AUTH).headers["allow"].split(", ")) == {"GET", "DELETE"}
