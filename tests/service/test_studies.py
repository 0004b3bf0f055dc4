"""Studies through the service: a participant runs their conditions in order, blinded, answers the questionnaire
after each, and deleting them deletes their data."""

import json
import time

import pytest

from hredm.memory.store import Memory
from hredm.studies.store import StudyStore
from tests.service.conftest import AUTH, ws_url
from tests.service.test_api import until

ANSWERS = {
    "satisfaction": 4,
    **{f"like_{i}": 4 for i in range(1, 6)},
    **{f"intel_{i}": 3 for i in range(1, 6)},
    "comment": "nice",
}
CONDITION_NAMES = ("hredm", "random", "bayes", "paper_q")


def new_study(client, **fields):
    body = {"name": "Pilot", "conditions": ["hredm", "random"], "episodes": 1, "max_proposals": 3, "seed": 5, **fields}
    response = client.post("/api/studies", json=body, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()


def enroll(client, study):
    response = client.post(f"/api/studies/{study['id']}/participants", json={"consent": True}, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()


def run_condition(client, study, participant):
    """One condition of one episode: sad, the proposal accepted, happy after it. All events seen."""
    url = f"/api/studies/{study['id']}/participants/{participant['user_id']}/session"
    response = client.post(url, json={}, headers=AUTH)
    assert response.status_code == 201, response.text
    session = response.json()
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        seen = [ws.receive_json()]
        ws.send_json({"type": "emotion", "emotion": "sadness"})
        proposal, more = until(ws, "proposal")
        seen += more
        ws.send_json({"type": "consent", "accept": True, "proposal": proposal["id"]})
        _, more = until(ws, "outcome")
        seen += more
        ws.send_json({"type": "emotion", "emotion": "happiness"})
        _, more = until(ws, "condition_done")
        seen += more
    return session, seen


def test_a_participant_runs_both_conditions_blinded_and_answers_after_each(client):
    study = new_study(client)
    assert study["labels"] == ["A", "B"] and "conditions" not in study
    participant = enroll(client, study)
    assert participant["pseudonym"] == "P01" and participant["current"] == participant["steps"][0]["label"]
    base = f"/api/studies/{study['id']}/participants/{participant['user_id']}"
    early = client.post(f"{base}/answers", json={"label": participant["current"], "answers": ANSWERS}, headers=AUTH)
    assert early.status_code == 409 and "has not run all its 1 episodes" in early.json()["detail"]
    for step in participant["steps"]:
        session, seen = run_condition(client, study, participant)
        assert session["study"]["label"] == step["label"] and session["study"]["position"] == step["position"]
        text = json.dumps([session, *seen])
        for name in CONDITION_NAMES:  # no condition's name reaches the console, in any event
            assert f'"{name}"' not in text, name
        assert not any(e["type"] == "model" for e in seen)  # the values would tell the conditions apart
        assert any(e["type"] == "episode" and e["done"] == 1 for e in seen)
        again = client.post(f"{base}/session", json={}, headers=AUTH)
        assert again.status_code == 409 and "questionnaire comes next" in again.json()["detail"]
        wrong = {"label": "Z", "answers": ANSWERS}
        assert client.post(f"{base}/answers", json=wrong, headers=AUTH).status_code == 409
        missing = {"label": step["label"], "answers": {k: v for k, v in ANSWERS.items() if k != "satisfaction"}}
        bad = client.post(f"{base}/answers", json=missing, headers=AUTH)
        assert bad.status_code == 422 and "'satisfaction' is not answered" in bad.json()["detail"]
        out_of_range = {"label": step["label"], "answers": {**ANSWERS, "like_2": 6}}
        assert "like_2" in client.post(f"{base}/answers", json=out_of_range, headers=AUTH).json()["detail"]
        unknown = {"label": step["label"], "answers": {**ANSWERS, "mood": 3}}
        assert "unknown item 'mood'" in client.post(f"{base}/answers", json=unknown, headers=AUTH).json()["detail"]
        good = client.post(f"{base}/answers", json={"label": step["label"], "answers": ANSWERS}, headers=AUTH)
        assert good.status_code == 201, good.text
    done = client.get(base, headers=AUTH).json()
    assert done["current"] is None and all(s["answered"] and s["completed"] for s in done["steps"])
    assert client.post(f"{base}/session", json={}, headers=AUTH).status_code == 409
    # Blinded elsewhere too: the participant's model is not shown, and no plain session can be started for them.
    assert client.get(f"/api/users/{participant['user_id']}/model", headers=AUTH).status_code == 409
    assert client.get(f"/api/users/{participant['user_id']}/model/export", headers=AUTH).status_code == 409
    assert client.post(f"/api/users/{participant['user_id']}/model/reset", headers=AUTH).status_code == 409
    paths = client.get("/openapi.json").json()["paths"]  # documented (Schemathesis' ST103 found it was not)
    for path, method in (("", "get"), ("/export", "get"), ("/reset", "post")):
        assert "409" in paths[f"/api/users/{{user_id}}/model{path}"][method]["responses"], path
    assert participant["user_id"] not in {u["id"] for u in client.get("/api/users", headers=AUTH).json()}
    plain = client.post("/api/sessions", json={"user_id": participant["user_id"]}, headers=AUTH)
    assert plain.status_code == 409 and "takes part in a study" in plain.json()["detail"]
    assert not any(f'"{n}"' in client.get(f"/api/studies/{study['id']}", headers=AUTH).text for n in CONDITION_NAMES)


def test_orders_are_counterbalanced_and_consent_is_required(client):
    study = new_study(client, seed=11)
    orders = [tuple(s["label"] for s in enroll(client, study)["steps"]) for _ in range(4)]
    assert sorted(orders) == [("A", "B"), ("A", "B"), ("B", "A"), ("B", "A")]
    for consent in (False, "true", 1, None):
        refused = client.post(f"/api/studies/{study['id']}/participants", json={"consent": consent}, headers=AUTH)
        assert refused.status_code == 422
    assert len(client.get(f"/api/studies/{study['id']}", headers=AUTH).json()["participants"]) == 4
    between = new_study(client, design="between", conditions=["hredm", "random", "bayes"], seed=2)
    groups = [tuple(s["label"] for s in enroll(client, between)["steps"]) for _ in range(6)]
    assert all(len(g) == 1 for g in groups) and sorted(groups) == [("A",), ("A",), ("B",), ("B",), ("C",), ("C",)]


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"conditions": ["hredm", "telepathy"]}, "unknown condition 'telepathy'"),
        ({"conditions": ["hredm", "hredm"]}, "distinct"),
        ({"conditions": []}, "at least 1"),
        ({"episodes": 0}, "greater than or equal to 1"),
        ({"catalog": "nope"}, "no catalog 'nope'"),
        ({"questionnaire": "godspeed-full"}, "no questionnaire 'godspeed-full'; expected one of hredm-default"),
        ({"questionnaire": {"name": "q", "items": []}}, "valid string"),  # a name, never a document
        ({"name": "S\u202egnp.exe"}, "should match pattern"),
        ({"name": "   "}, "should match pattern"),
        ({"name": ""}, "at least 1 character"),
    ],
)
def test_a_wrong_study_is_refused_and_nothing_is_stored(client, fields, message):
    body = {"name": "Pilot", "conditions": ["hredm", "random"], **fields}
    response = client.post("/api/studies", json=body, headers=AUTH)
    assert response.status_code in (404, 422) and message in response.text, response.text
    assert client.get("/api/studies", headers=AUTH).json() == []


def test_deleting_a_participant_deletes_their_data(client, settings):
    study = new_study(client)
    kept, gone = enroll(client, study), enroll(client, study)
    for participant in (kept, gone):
        run_condition(client, study, participant)
        base = f"/api/studies/{study['id']}/participants/{participant['user_id']}"
        label = participant["steps"][0]["label"]
        sheet = {"label": label, "answers": ANSWERS}
        assert client.post(f"{base}/answers", json=sheet, headers=AUTH).status_code == 201
    deleted = client.delete(f"/api/studies/{study['id']}/participants/{gone['user_id']}", headers=AUTH)
    assert deleted.status_code == 204
    assert client.get(f"/api/studies/{study['id']}/participants/{gone['user_id']}", headers=AUTH).status_code == 404
    memory = Memory(settings.db)
    store = StudyStore(memory)
    assert [a["user_id"] for a in store.answers(study["id"])] == [kept["user_id"]]
    for table in ("sessions", "interactions", "models"):
        assert memory.count(table, gone["user_id"]) == 0 and memory.count(table, kept["user_id"]) > 0
    assert [p.user_id for p in store.participants(study["id"])] == [kept["user_id"]]
    memory.close()
    assert client.delete(f"/api/studies/{study['id']}", headers=AUTH).status_code == 204
    memory = Memory(settings.db)
    assert memory.count("users") == 0 and memory.count("interactions") == 0
    memory.close()


def test_a_second_start_does_not_restart_a_running_condition_and_a_stop_is_no_decline(client):
    study = new_study(client, episodes=2)
    participant = enroll(client, study)
    base = f"/api/studies/{study['id']}/participants/{participant['user_id']}"
    session = client.post(f"{base}/session", json={}, headers=AUTH).json()
    with client.websocket_connect(ws_url(client, session["id"])) as ws:
        ws.receive_json()
        ws.send_json({"type": "emotion", "emotion": "sadness"})
        until(ws, "proposal")
        assert client.get(base, headers=AUTH).json()["running_session"] == session["id"]
        twice = client.post(f"{base}/session", json={}, headers=AUTH)
        assert twice.status_code == 409 and f"runs in session {session['id']}" in twice.json()["detail"]
        ws.send_json({"type": "control", "action": "stop"})  # the experimenter stops while the proposal is open
        consent, _ = until(ws, "consent")
        assert consent["via"] == "stopped"
    deadline = time.monotonic() + 10  # the stopped interaction and the session's end are written as its loop ends
    while not (records := client.get(f"/api/interactions?user_id={participant['user_id']}", headers=AUTH).json()):
        assert time.monotonic() < deadline, "the stopped interaction was never written"
        time.sleep(0.05)
    assert [r["consent_via"] for r in records] == ["stopped"]
    while client.get(base, headers=AUTH).json()["running_session"] is not None:
        assert time.monotonic() < deadline, "the stopped session stayed open"
        time.sleep(0.05)
    rerun = client.post(f"{base}/session", json={}, headers=AUTH)  # the condition runs again, from its start
    assert rerun.status_code == 201 and rerun.json()["study"]["episodes_done"] == 0


def test_enrolment_keeps_the_user_limit(tmp_path):
    from fastapi.testclient import TestClient

    from hredm.service.app import create_app
    from hredm.service.settings import Settings
    from tests.service.conftest import TOKEN

    settings = Settings(db=tmp_path / "m.db", api_token=TOKEN, max_users=1)
    with TestClient(create_app(settings)) as client:
        study = new_study(client)
        enroll(client, study)
        full = client.post(f"/api/studies/{study['id']}/participants", json={"consent": True}, headers=AUTH)
        assert full.status_code == 503 and "1 users are stored" in full.json()["detail"]


def test_a_study_names_a_questionnaire_the_service_was_given(tmp_path):
    from fastapi.testclient import TestClient

    from hredm.errors import DataFileError
    from hredm.service.app import create_app
    from hredm.service.settings import Settings
    from tests.service.conftest import TOKEN

    calm = tmp_path / "calm.yaml"
    calm.write_text("name: calm\nitems:\n  - {id: calm, text: 'How calm were you?', scale: [1, 7]}\n")
    settings = Settings(db=tmp_path / "m.db", api_token=TOKEN, questionnaires=[calm])
    with TestClient(create_app(settings)) as client:
        assert client.get("/api/studies/questionnaires", headers=AUTH).json() == ["hredm-default", "calm"]
        study = new_study(client, questionnaire="calm")
        assert [i["id"] for i in study["questionnaire"]["items"]] == ["calm"]
    texts = tmp_path / "texts.yaml"
    texts.write_text("name: hredm-default\nitems:\n  - {id: why, text: 'Why?', free_text: 10}\n")
    with pytest.raises(DataFileError, match="a questionnaire named 'hredm-default' is known already"):
        create_app(Settings(db=tmp_path / "n.db", api_token=TOKEN, questionnaires=[texts]))
    assert not (tmp_path / "n.db").exists()  # refused before anything opens


def test_a_seed_is_a_whole_number_json_holds_exactly(client):
    # Found by the API fuzzer: 2**63 - 1 was the schema's maximum, and written as a JSON number (9.223372036854776e18)
    # it arrives as 2**63, over it; seeds now stop at 2**53 - 1, the largest integer a double holds exactly.
    new_study(client, seed=2**53 - 1)
    body = {"name": "Pilot", "conditions": ["hredm"], "seed": 2**53}
    refused = client.post("/api/studies", json=body, headers=AUTH)
    assert refused.status_code == 422 and "less than or equal to 9007199254740991" in refused.text
    assert client.post("/api/studies", json={**body, "seed": 2.0**63}, headers=AUTH).status_code == 422
