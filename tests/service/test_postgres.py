"""The service on a PostgreSQL memory (a real temporary server on loopback): two replicas share the users."""

import json

import pytest
from fastapi.testclient import TestClient

from hredm.errors import ConfigError, ConflictError
from hredm.service.app import create_app
from hredm.service.settings import Settings, resolve_token
from tests.service.conftest import AUTH, TOKEN
from tests.service.test_api import run_one_interaction

pytest.importorskip("psycopg")


@pytest.fixture
def pg_settings(settings, postgres_cluster):
    return settings.model_copy(update={"db": postgres_cluster.new_database()})


def test_a_postgresql_url_is_kept_as_a_url_and_needs_a_shared_token(postgres_cluster):
    url = postgres_cluster.new_database()
    assert Settings(db=url).db == url and Settings(db="some/file.db").db.name == "file.db"
    with pytest.raises(ConfigError, match="they need one token: set HREDM_API_TOKEN"):
        resolve_token(Settings(db=url))


def test_two_replicas_share_users_models_and_the_one_session_rule(pg_settings):
    with TestClient(create_app(pg_settings)) as one, TestClient(create_app(pg_settings)) as two:
        ann = one.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        assert two.get(f"/api/users/{ann['id']}", headers=AUTH).json()["display_name"] == "Ann"
        session, record = run_one_interaction(one, ann["id"])
        refused = two.post("/api/sessions", json={"user_id": ann["id"]}, headers=AUTH)
        assert refused.status_code == 409 and "already has an open session" in refused.json()["detail"]
        assert [i["id"] for i in two.get("/api/interactions", headers=AUTH).json()] == [record["id"]]
        model = two.get(f"/api/users/{ann['id']}/model", headers=AUTH).json()
        assert model["version"] == record["model_version"] == 1
        stop = one.post(f"/api/sessions/{session['id']}/control", json={"action": "stop"}, headers=AUTH)
        assert stop.json()["state"] == "stopped"
        _, again = run_one_interaction(two, ann["id"])  # the other replica serves her next, from her model
        assert again["model_version"] == 2


def test_policy_prior_reads_a_postgresql_memory(cli, pg_settings, tmp_path):
    with TestClient(create_app(pg_settings)) as client:
        ann = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        run_one_interaction(client, ann["id"])
    out = tmp_path / "prior.json"
    result = cli("policy", "prior", "--db", pg_settings.db, "--out", out)
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["interactions"] == 1
    empty = cli("policy", "prior", "--db", pg_settings.db.replace("hredm_", "nothere_"), "--out", tmp_path / "x.json")
    assert empty.exit_code == 1 and "cannot open the database" in empty.stderr and not (tmp_path / "x.json").exists()


def test_serve_takes_a_postgresql_url(monkeypatch, pg_settings):
    from tests.service.test_reliability import run_serve

    monkeypatch.delenv("HREDM_API_TOKEN", raising=False)
    result, captured = run_serve(monkeypatch, ["--db", pg_settings.db], {})
    assert result.exit_code == 1 and "set HREDM_API_TOKEN" in result.output and not captured
    result, captured = run_serve(monkeypatch, ["--db", pg_settings.db], {"HREDM_API_TOKEN": TOKEN})
    assert result.exit_code == 0, result.output
    assert captured["app"].state.settings.db == pg_settings.db


def test_a_session_whose_lease_is_lost_stops_and_a_dead_replicas_users_are_freed(pg_settings):
    import time

    from hredm.memory.store import Memory

    quick = pg_settings.model_copy(update={"session_lease": 0.6})
    with TestClient(create_app(quick)) as one:
        ann = one.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        session = one.post("/api/sessions", json={"user_id": ann["id"]}, headers=AUTH).json()
        time.sleep(1.0)  # longer than the lease: renewed in the background, so still held
        other = Memory(quick.db, owner="another-replica", session_lease=0.6)
        try:
            with pytest.raises(ConflictError):
                other.start_session(ann["id"], "simulation")
            other.end_session(session["id"])  # as a replica that found the lease run out would
            deadline = time.monotonic() + 5
            while one.get(f"/api/sessions/{session['id']}", headers=AUTH).status_code == 200:
                assert time.monotonic() < deadline, "the session went on without its lease"
                time.sleep(0.05)
            # A replica that dies leaves its session open; another one frees the user once the lease runs out.
            held = other.start_session(ann["id"], "simulation")
        finally:
            other.close()
        refused = one.post("/api/sessions", json={"user_id": ann["id"]}, headers=AUTH)
        assert refused.status_code == 409
        time.sleep(0.8)
        assert one.post("/api/sessions", json={"user_id": ann["id"]}, headers=AUTH).status_code == 201
        assert held not in [s for s, _ in Memory(quick.db).open_sessions()]


def test_consent_withdrawn_through_another_replica_keeps_the_robot_still(pg_settings):
    from tests.service.conftest import ws_url
    from tests.service.test_api import until

    with TestClient(create_app(pg_settings)) as one, TestClient(create_app(pg_settings)) as two:
        ann = one.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        session = one.post("/api/sessions", json={"user_id": ann["id"]}, headers=AUTH).json()
        with one.websocket_connect(ws_url(one, session["id"])) as ws:
            ws.receive_json()
            ws.send_json({"type": "emotion", "emotion": "anger"})
            proposal, _ = until(ws, "proposal")
            assert two.patch(f"/api/users/{ann['id']}", json={"consent": False}, headers=AUTH).status_code == 200
            ws.send_json({"type": "consent", "accept": True, "proposal": proposal["id"]})
            refused, seen = until(ws, "refused")
            assert refused["reason"] == "the user withdrew their consent"
            assert not any(e["type"] in ("robot", "outcome") for e in seen)  # the robot never moved
            until(ws, "state")
        assert one.get("/api/interactions", headers=AUTH).json() == []


def test_a_replica_that_cannot_renew_for_a_whole_lease_stops_its_sessions(pg_settings, monkeypatch):
    import time

    from hredm.errors import StorageError

    quick = pg_settings.model_copy(update={"session_lease": 0.6})
    with TestClient(create_app(quick)) as one:
        ann = one.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        session = one.post("/api/sessions", json={"user_id": ann["id"]}, headers=AUTH).json()
        memory = one.app.state.services.memory

        def unreachable(ids):
            raise StorageError("the server does not answer")

        monkeypatch.setattr(memory, "renew_sessions", unreachable)
        deadline = time.monotonic() + 5
        while one.get(f"/api/sessions/{session['id']}", headers=AUTH).json().get("state") == "running":
            assert time.monotonic() < deadline, "the session went on without a lease"
            time.sleep(0.05)
