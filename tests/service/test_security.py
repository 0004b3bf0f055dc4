"""The service's defences, each against the real app: the WebSocket's Origin check and single-use tickets, slowed
and refused failed authentication, the token's length and constant-time comparison, no secret in logs, the
Content-Security-Policy, and CORS closed unless configured."""

import logging
import re
import time

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError
from starlette.websockets import WebSocketDisconnect

from hredm.service.app import create_app
from hredm.service.settings import Settings
from tests.service.conftest import AUTH, TOKEN, ws_url


def session_of(client, user):
    return client.post("/api/sessions", json={"user_id": user["id"]}, headers=AUTH).json()["id"]


def refused(client, url, headers=None):
    with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect(url, headers=headers or {}) as ws:
        ws.receive_json()
    return closed.value


def test_a_page_of_another_origin_cannot_open_the_websocket(client, user):
    sid = session_of(client, user)
    closed = refused(client, ws_url(client, sid), {"Origin": "https://evil.example"})
    assert closed.code == 1008 and "origin" in closed.reason
    with client.websocket_connect(ws_url(client, sid), headers={"Origin": "http://testserver"}) as ws:
        assert ws.receive_json()["type"] == "hello"  # the console's own origin


def test_a_configured_origin_may_open_the_websocket(settings, user):
    with TestClient(create_app(settings.model_copy(update={"allowed_origins": ["https://ward.example"]}))) as client:
        ann = client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()
        sid = session_of(client, ann)
        with client.websocket_connect(ws_url(client, sid), headers={"Origin": "https://ward.example"}) as ws:
            assert ws.receive_json()["type"] == "hello"
        assert refused(client, ws_url(client, sid), {"Origin": "https://evil.example"}).code == 1008


def test_tickets_are_single_use_short_lived_and_for_one_session(settings):
    with TestClient(create_app(settings.model_copy(update={"ticket_ttl": 0.3}))) as client:
        ann, bo = (client.post("/api/users", json={"display_name": n}, headers=AUTH).json() for n in ("Ann", "Bo"))
        first, second = session_of(client, ann), session_of(client, bo)
        url = ws_url(client, first)
        with client.websocket_connect(url) as ws:
            ws.receive_json()
        assert "used or expired ticket" in refused(client, url).reason  # used once already
        ticket = url.split("ticket=")[1]
        assert refused(client, f"/api/sessions/{second}/ws?ticket={ticket}").code == 1008  # another session's
        late = ws_url(client, first)
        time.sleep(0.5)
        assert refused(client, late).code == 1008  # expired
        assert refused(client, f"/api/sessions/{first}/ws?token={TOKEN}").code == 1008  # the token is no ticket
        assert client.post(f"/api/sessions/{first}/ticket").status_code == 401  # tickets need the token


def test_repeated_failed_authentication_is_slowed_then_answered_429(settings):
    with TestClient(create_app(settings.model_copy(update={"auth_failure_limit": 4}))) as client:
        codes, times = [], []
        for _ in range(6):
            started = time.monotonic()
            codes.append(client.get("/api/users", headers={"Authorization": "Bearer wrong-token-wrong-token"}))
            times.append(time.monotonic() - started)
        assert [r.status_code for r in codes] == [401, 401, 401, 401, 429, 429]
        assert codes[-1].headers["retry-after"] == "60"
        assert times[3] > times[0] + 0.2  # each failure waits longer than the one before
        assert client.get("/api/users", headers=AUTH).status_code == 200  # the right token is never refused


@pytest.mark.parametrize("token", ["", "short", "fifteen-chars15"])
def test_a_token_shorter_than_16_characters_is_refused(tmp_path, token):
    with pytest.raises(ValidationError, match="at least 16 characters"):
        Settings(db=tmp_path / "m.db", api_token=token)


def test_tokens_are_compared_in_constant_time(monkeypatch, client):
    import hmac

    calls = []
    real = hmac.compare_digest
    monkeypatch.setattr(hmac, "compare_digest", lambda a, b: calls.append(1) or real(a, b))
    assert client.get("/api/users", headers=AUTH).status_code == 200
    assert calls


def test_neither_tokens_nor_frames_reach_the_logs(client, user, caplog):
    caplog.set_level(logging.DEBUG)
    sid = session_of(client, user)
    client.get("/api/users", headers={"Authorization": "Bearer not-the-token-at-all"})
    with client.websocket_connect(ws_url(client, sid)) as ws:
        ws.receive_json()
    text = caplog.text
    assert TOKEN not in text and "not-the-token-at-all" not in text and "ticket=" not in text


def test_the_console_has_a_content_security_policy_and_no_third_party_origin(client):
    page = client.get("/")
    policy = page.headers["content-security-policy"]
    assert "default-src 'self'" in policy and "script-src 'self'" in policy and "frame-ancestors 'none'" in policy
    assert not re.search(r"https?://", policy)
    assert page.headers["x-content-type-options"] == "nosniff"
    for asset in ("/", "/static/console.js", "/static/console.css"):
        body = client.get(asset).text
        assert not re.search(r"""(src|href)=["']?(https?:)?//""", body), asset  # nothing loaded from elsewhere
    assert "content-security-policy" in client.get("/api/users").headers  # on every answer, errors too


def test_cors_is_closed_unless_configured(settings):
    preflight = {"Origin": "https://ward.example", "Access-Control-Request-Method": "GET"}
    with TestClient(create_app(settings)) as client:
        assert "access-control-allow-origin" not in client.options("/api/users", headers=preflight).headers
        assert "access-control-allow-origin" not in client.get("/health", headers=preflight).headers
    with TestClient(create_app(settings.model_copy(update={"cors_origins": ["https://ward.example"]}))) as client:
        answer = client.options("/api/users", headers=preflight)
        assert answer.headers["access-control-allow-origin"] == "https://ward.example"
        for method in ("POST", "PUT", "PATCH", "DELETE"):  # every method the API has (a robot's camera is a PUT)
            asked = client.options(
                "/api/robots/r1/camera", headers={**preflight, "Access-Control-Request-Method": method}
            )
            assert asked.status_code == 200, method
