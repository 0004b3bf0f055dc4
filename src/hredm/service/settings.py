"""The service's settings: environment variables with the ``HREDM_`` prefix, or arguments of ``hredm serve``."""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import os
import secrets
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from hredm.errors import ConfigError
from hredm.memory.backends import is_postgres_url

MIN_TOKEN_LENGTH = 16


def _db_target(value: object) -> object:
    """A ``postgresql://`` URL stays a string; anything else is a file path."""
    if isinstance(value, str) and not is_postgres_url(value):
        return Path(value)
    return value


class Settings(BaseSettings):
    """Attributes:
    host: Address to bind (loopback unless told otherwise).
    port: TCP port.
    db: The memory: an SQLite file, or a ``postgresql://`` URL of a server that several replicas share (they
        need one ``api_token`` then).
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
    robot_prefix: The robot's ROS namespace (its keys' prefix on the bus).
    robot_transport: How ROS 2 names become keys: ``bridge`` (zenoh-bridge-ros2dds) or ``rmw_zenoh`` (a robot on
        ROS 2's Zenoh middleware, no bridge), for ``robot_connect`` and ``robot_router`` alike.
    robot_domain_id: The ROS domain id (0-232) of keys with ``rmw_zenoh``.
    bus_tls_root_ca: The CA certificate (PEM) to trust for ``tls/`` bus endpoints.
    bus_user: The service's user on the bus (with ``bus_password``, ``HREDM_BUS_PASSWORD``).
    bus_password: Its password.
    robot_router: A Zenoh router's endpoint behind which named robots run (``hredm robot serve --name``): each
        session drives one of them, the one asked for or a free one (not with ``robot_connect``).
    robot_timeout: Seconds to wait for the robot to answer a goal.
    robot_microphone: Hear the robot's own microphone (its ``audio`` topic on the bus) for users who answer by
        voice. Off by default: whoever may publish on the bus could then speak for the user, so give it only on a
        bus where only the robot may publish its ``audio`` (docs/consent.md).
    robot_camera: Camera sessions on a robot may take their frames from the robot's own camera (``camera: robot``
        when the session starts) instead of the browser's. Off by default: whoever may publish on the bus could
        then nod for the user, so give it only on a bus where only the robot may publish its camera.
    robot_camera_topic: The robot's camera topic, in its namespace: ``TOPIC`` for every robot, ``NAME=TOPIC``
        for the robot ``NAME`` (repeat for more); default ``camera/image_raw/compressed`` (a name ending in
        ``compressed`` carries ``sensor_msgs/msg/CompressedImage``, any other ``sensor_msgs/msg/Image``).
    db_busy_timeout: Seconds a write waits for another process's lock on the database before it fails (503).
    session_lease: Seconds a session stays this process's in the database without a renewal (renewed every
        third of it); a replica that dies frees its users after at most this long.
    max_sessions: Live sessions at most (each has a thread).
    max_users: Users at most.
    max_frame_pixels: Largest camera frame in pixels, checked before it is decoded.
    allowed_origins: Origins besides the console's own whose pages may open a session's WebSocket.
    cors_origins: Origins allowed to call the REST API from a browser (CORS); none by default.
    allow_insecure_remote: Bind to an address other than loopback without TLS (tokens then cross the network in
        clear text: only on a network you trust).
    ssl_certfile: TLS certificate (with ``ssl_keyfile``): the service speaks HTTPS and WSS.
    ssl_keyfile: TLS private key.
    ticket_ttl: Seconds a WebSocket ticket stays valid.
    auth_failure_limit: Failed authentications per client and minute before they are answered 429.
    auth_failure_delay: Seconds added to the answer of each further recent failure of a client (at most 2 s).
    detector: The face detector of camera sessions: ``retinaface`` (learned, with landmarks) or ``haar``.
    detect_width: Width of the frame the detector scans (``None``: the detector's own, 960 or 400 pixels).
    zooms: Crops per face with landmarks, their readings averaged, as numbers separated by commas (``"1"``: one
        crop, faster; docs/perception.md).
    recognitions_per_second: How often a camera session recognises each face, at most (``0``: on every frame); in
        between its estimate is the smoothed one. 15 a second: a 30-frame/s camera costs half the recogniser.
    emotion_model: The emotion model of camera sessions, an ONNX file exported by ``hredm emotion export``
        (``None``: the shipped one); a file given is loaded at start-up (a bad one is a start-up error).
    questionnaires: Questionnaire files (YAML, docs/study.md) a study may name, beside the shipped one; read at
        start-up (a bad one is a start-up error).
    """

    model_config = SettingsConfigDict(env_prefix="HREDM_")

    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)] = 8765
    db: Annotated[Path | str, BeforeValidator(_db_target), Field(repr=False)] = Path("hredm.db")  # a URL's password
    api_token: SecretStr | None = None
    catalog: str = "simulation"
    speedup: Annotated[float, Field(gt=0)] = 4.0
    max_body_bytes: Annotated[int, Field(gt=0)] = 64 * 1024
    max_frame_bytes: Annotated[int, Field(gt=0)] = 1024 * 1024
    consent_timeout: Annotated[float, Field(gt=0)] = 30.0
    prior: Path | None = None
    robot_connect: str | None = None
    robot_prefix: str = ""
    robot_transport: Literal["bridge", "rmw_zenoh"] = "bridge"
    robot_domain_id: Annotated[int, Field(ge=0, le=232)] = 0
    robot_router: str | None = None
    bus_tls_root_ca: Path | None = None
    bus_user: str | None = None
    bus_password: SecretStr | None = None
    robot_timeout: Annotated[float, Field(gt=0)] = 5.0
    robot_microphone: bool = False
    robot_camera: bool = False
    robot_camera_topic: list[str] = []
    db_busy_timeout: Annotated[float, Field(ge=0, le=600)] = 5.0
    session_lease: Annotated[float, Field(gt=0, le=3600)] = 30.0
    max_sessions: Annotated[int, Field(ge=1, le=1000)] = 32
    max_users: Annotated[int, Field(ge=1)] = 10_000
    max_frame_pixels: Annotated[int, Field(ge=1)] = 4096 * 4096
    allowed_origins: list[str] = []
    cors_origins: list[str] = []
    allow_insecure_remote: bool = False
    ssl_certfile: Path | None = None
    ssl_keyfile: Path | None = None
    ticket_ttl: Annotated[float, Field(gt=0, le=600)] = 30.0
    auth_failure_limit: Annotated[int, Field(ge=1)] = 10
    auth_failure_delay: Annotated[float, Field(ge=0, le=1)] = 0.1
    detector: Literal["retinaface", "haar"] = "retinaface"
    detect_width: Annotated[int, Field(ge=32, le=4096)] | None = None
    zooms: str = "1,1.08,1.16"
    recognitions_per_second: Annotated[float, Field(ge=0, le=1000)] = 15.0
    emotion_model: Path | None = None
    questionnaires: list[Path] = []

    @field_validator("zooms")
    @classmethod
    def _zooms(cls, text: str) -> str:
        from hredm.errors import ConfigError
        from hredm.perception.faces import parse_zooms

        try:
            return ",".join(f"{z:g}" if float(f"{z:g}") == z else repr(z) for z in parse_zooms(text))
        except ConfigError as exc:
            raise ValueError(str(exc)) from None

    @field_validator("robot_camera_topic")
    @classmethod
    def _camera_topics(cls, entries: list[str]) -> list[str]:
        try:
            camera_topics(entries)
        except ConfigError as exc:
            raise ValueError(exc.public_message()) from None
        return entries

    def camera_topics(self) -> dict[str | None, str]:
        """The camera's topic by robot name (``None``: every robot's)."""
        return camera_topics(self.robot_camera_topic)

    @field_validator("api_token")
    @classmethod
    def _long_enough(cls, token: SecretStr | None) -> SecretStr | None:
        if token is not None and len(token.get_secret_value()) < MIN_TOKEN_LENGTH:
            raise ValueError(f"the API token must have at least {MIN_TOKEN_LENGTH} characters")
        return token

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)

    @property
    def tls(self) -> bool:
        return self.ssl_certfile is not None and self.ssl_keyfile is not None


def camera_topics(entries: list[str]) -> dict[str | None, str]:
    """``TOPIC`` and ``NAME=TOPIC`` entries as topics by robot name (``None``: every robot's).

    Raises:
        ConfigError: For a malformed robot name or topic, or a robot (or every robot) given twice.
    """
    from hredm.execution.bus.camera import check_topic
    from hredm.execution.bus.keys import robot_prefix

    topics: dict[str | None, str] = {}
    for entry in entries:
        name, topic = entry.split("=", 1) if "=" in entry else (None, entry)
        if name is not None:
            robot_prefix(name)
        if name in topics:
            raise ConfigError(f"camera topic of {'robot ' + name if name else 'every robot'} given twice")
        topics[name] = check_topic(topic)
    return topics


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _token_file(db: Path) -> Path:
    return db.with_name(db.name + ".token-sha256")


def resolve_token(settings: Settings) -> tuple[str, str | None]:
    """The SHA-256 of the API token, and the token itself when it was just created (to print once).

    ``HREDM_API_TOKEN`` wins; otherwise the hash kept beside the database is used; on first start a new token
    is made, its hash kept (file mode 0600) and the token returned so that the caller prints it once.
    """
    if settings.api_token is not None:
        return _digest(settings.api_token.get_secret_value()), None
    if not isinstance(settings.db, Path):
        raise ConfigError(
            "a PostgreSQL memory is shared by service replicas, so they need one token: set HREDM_API_TOKEN"
        )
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
