"""The service's settings: environment variables with the ``HREDM_`` prefix, or arguments of ``hredm serve``."""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from pathlib import Path
from typing import Annotated

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Attributes:
    host: Address to bind (loopback unless told otherwise).
    port: TCP port.
    db: The SQLite memory file.
    api_token: The bearer token (``HREDM_API_TOKEN``); without it one is made on first start (see
        :func:`resolve_token`).
    catalog: The behavior catalog of new sessions.
    speedup: Simulated seconds per real second for the robot in the console's house (so it can be watched).
    max_body_bytes: Largest request body.
    max_frame_bytes: Largest camera frame (JPEG) on a session's WebSocket.
    consent_timeout: Seconds a proposal waits for a yes or no (silence is a no).
    prior: A population prior (``hredm policy prior``) that new users of the ``bayes`` learner start from.
    robot_connect: A Zenoh endpoint of a robot (``hredm robot serve``, or a real one on the same keys); without it
        sessions drive the simulated house inside the service.
    robot_prefix: The robot's key prefix on the bus.
    robot_timeout: Seconds to wait for the robot to answer a goal.
    """

    model_config = SettingsConfigDict(env_prefix="HREDM_")

    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)] = 8765
    db: Path = Path("hredm.db")
    api_token: SecretStr | None = None
    catalog: str = "simulation"
    speedup: Annotated[float, Field(gt=0)] = 4.0
    max_body_bytes: Annotated[int, Field(gt=0)] = 64 * 1024
    max_frame_bytes: Annotated[int, Field(gt=0)] = 1024 * 1024
    consent_timeout: Annotated[float, Field(gt=0)] = 30.0
    prior: Path | None = None
    robot_connect: str | None = None
    robot_prefix: str = ""
    robot_timeout: Annotated[float, Field(gt=0)] = 5.0


def _token_file(db: Path) -> Path:
    return db.with_name(db.name + ".token-sha256")


def resolve_token(settings: Settings) -> tuple[str, str | None]:
    """The SHA-256 of the API token, and the token itself when it was just created (to print once).

    ``HREDM_API_TOKEN`` wins; otherwise the hash kept beside the database is used; on first start a new token
    is made, its hash kept (file mode 0600) and the token returned so that the caller prints it once.
    """
    if settings.api_token is not None:
        return _digest(settings.api_token.get_secret_value()), None
    path = _token_file(settings.db)
    if path.is_file():
        return path.read_text().strip(), None
    token = secrets.token_urlsafe(24)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(_digest(token) + "\n")
    return _digest(token), token


def token_matches(digest: str, offered: str | None) -> bool:
    return offered is not None and hmac.compare_digest(digest, _digest(offered))


def _digest(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()
