"""Zenoh sessions of the robot bus: their configuration (endpoints, namespace, TLS, users) and opening them."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hredm.errors import BusError, ConfigError
from hredm.execution.bus.keys import PREFIX, ROS_TRANSPORTS

log = logging.getLogger("hredm.bus")
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


@dataclass(frozen=True)
class BusConfig:
    """Attributes:
    listen: Endpoints this session listens on (``tcp/127.0.0.1:7447``).
    connect: Endpoints it connects to (a robot, or a Zenoh router).
    mode: ``peer``, ``client`` (talks only through a router) or ``router``.
    prefix: The robot's ROS namespace, put before every key (``robot1`` gives
        ``robot1/navigate_to_pose/_action/send_goal``).
    multicast: Multicast scouting (off: only the configured endpoints are used).
    tls_root_ca: The CA certificate (PEM) a client trusts for ``tls/`` endpoints.
    tls_certificate: The certificate (PEM) a router presents on its ``tls/`` endpoints (with ``tls_key``).
    tls_key: Its private key (PEM).
    user: The name this session authenticates with (with ``password``).
    password: Its password (kept out of ``repr``).
    users_file: A router's accepted credentials, one ``user:password`` per line; with it, a session without
        them is refused.

    A bus beyond loopback needs them: ``tls/`` endpoints encrypt the link and prove the router, user and password
    decide who may join (Zenoh's own TLS and user/password authentication).
    """

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    mode: str = "peer"
    prefix: str = ""
    multicast: bool = False
    tls_root_ca: str | None = None
    tls_certificate: str | None = None
    tls_key: str | None = None
    user: str | None = None
    password: str | None = field(default=None, repr=False)
    users_file: str | None = None
    ros_transport: str = "bridge"
    domain_id: int = 0

    def __post_init__(self) -> None:
        if self.ros_transport not in ROS_TRANSPORTS:
            raise ConfigError(f"ROS transport {self.ros_transport!r}: expected one of {', '.join(ROS_TRANSPORTS)}")
        if isinstance(self.domain_id, bool) or not isinstance(self.domain_id, int) or not 0 <= self.domain_id <= 232:
            raise ConfigError(f"ROS domain id {self.domain_id!r}: expected an integer in [0, 232]")
        if self.prefix and not PREFIX.fullmatch(self.prefix.strip("/")):
            raise ConfigError(
                f"namespace {self.prefix!r}: expected ROS 2 name tokens between slashes (each a letter, then "
                "letters, digits or _; no __, no wildcards, no empty parts)"
            )

    def security(self) -> dict[str, str]:
        """The Zenoh configuration keys of the TLS and authentication settings.

        Raises:
            ConfigError: If a setting comes without its pair, or a ``tls/`` endpoint without its certificates.
            DataFileError: If a named file does not exist.
        """
        from hredm.errors import DataFileError

        if (self.tls_certificate is None) != (self.tls_key is None):
            raise ConfigError("a TLS certificate and its key go together")
        if (self.user is None) != (self.password is None):
            raise ConfigError("a bus user and their password go together")
        if any(e.startswith("tls/") for e in self.listen) and self.tls_certificate is None:
            raise ConfigError("listening on a tls/ endpoint needs a TLS certificate and key")
        if any(e.startswith("tls/") for e in self.connect) and self.tls_root_ca is None:
            raise ConfigError("connecting to a tls/ endpoint needs the CA certificate to trust (tls_root_ca)")
        keys = {
            "transport/link/tls/root_ca_certificate": self.tls_root_ca,
            "transport/link/tls/listen_certificate": self.tls_certificate,
            "transport/link/tls/listen_private_key": self.tls_key,
            "transport/auth/usrpwd/dictionary_file": self.users_file,
        }
        for value in keys.values():
            if value is not None and not Path(value).is_file():
                raise DataFileError(value, "file not found")
        secret = {"transport/auth/usrpwd/user": self.user, "transport/auth/usrpwd/password": self.password}
        return {k: v for k, v in (keys | secret).items() if v is not None}

    def key(self, name: str) -> str:
        return f"{self.prefix.strip('/')}/{name}" if self.prefix.strip("/") else name


def _endpoint(text: str) -> str:
    if "/" not in text or not text.split("/", 1)[1]:
        raise ConfigError(f"endpoint {text!r}: expected <protocol>/<address>, for example {DEFAULT_ENDPOINT}")
    return text


@contextlib.contextmanager
def open_session(config: BusConfig) -> Iterator[Any]:
    """A Zenoh session for ``config``; closed when the block ends.

    Raises:
        BusError: If Zenoh refuses the configuration (for instance the listen port is taken).
        ConfigError: For a malformed endpoint or mode.
    """
    import json

    import zenoh

    if config.mode not in ("peer", "client", "router"):
        raise ConfigError(f"bus mode {config.mode!r}: expected peer, client or router")
    zconfig = zenoh.Config()
    zconfig.insert_json5("mode", json.dumps(config.mode))
    zconfig.insert_json5("scouting/multicast/enabled", json.dumps(config.multicast))
    zconfig.insert_json5("listen/endpoints", json.dumps([_endpoint(e) for e in config.listen]))
    zconfig.insert_json5("connect/endpoints", json.dumps([_endpoint(e) for e in config.connect]))
    for key, value in config.security().items():
        zconfig.insert_json5(key, json.dumps(value))
    try:
        session = zenoh.open(zconfig)
    except zenoh.ZError as exc:
        why = str(exc).replace(config.password, "***") if config.password else str(exc)
        hint = " (wrong user or password, or an untrusted certificate?)" if config.user or config.tls_root_ca else ""
        raise BusError(
            f"cannot open the bus (listen {list(config.listen)}, connect {list(config.connect)}): {why}{hint}"
        ) from exc
    try:
        yield session
    finally:
        close_session(session)


def close_session(session: Any) -> bool:
    """Close a Zenoh session; whether it closed cleanly. A peer that does not answer (a frozen robot) can make
    Zenoh's close time out: that is said in one line (a warning), never raised, for every way out ends here."""
    import zenoh

    try:
        session.close()
    except zenoh.ZError as exc:
        log.warning("the bus did not close cleanly: %s", exc)
        return False
    return True
