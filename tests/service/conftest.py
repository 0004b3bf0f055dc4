import pytest
from fastapi.testclient import TestClient

from hredm.service.app import create_app
from hredm.service.settings import Settings

TOKEN = "test-token-123-long-enough"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture
def settings(tmp_path):
    return Settings(
        db=tmp_path / "memory.db",
        api_token=TOKEN,
        speedup=200,
        consent_timeout=10,
        max_body_bytes=4096,
        max_frame_bytes=300_000,
    )


@pytest.fixture
def client(settings):
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture
def user(client):
    return client.post("/api/users", json={"display_name": "Ann"}, headers=AUTH).json()


def ws_url(client, session_id):
    """The WebSocket URL of a session, with a fresh single-use ticket."""
    ticket = client.post(f"/api/sessions/{session_id}/ticket", headers=AUTH)
    assert ticket.status_code == 201, ticket.text
    return f"/api/sessions/{session_id}/ws?ticket={ticket.json()['ticket']}"
