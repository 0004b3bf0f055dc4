"""The robots alive on the bus: their liveliness tokens, watched."""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from hredm.execution.bus.keys import ALIVE, ROBOT_NAME, ROBOTS

log = logging.getLogger("hredm.bus")
MAX_ROBOTS = 1000  # robots a directory keeps track of


class RobotDirectory:
    """The robots alive on the bus (their ``hredm/robots/<name>/alive`` tokens), kept current by a liveliness
    subscriber; ``on_change(name, online)`` is called the moment a token appears or disappears.

    Args:
        session: An open Zenoh session (a client of the router the robots use).
        on_change: Called from Zenoh's thread; keep it short.
    """

    def __init__(self, session: Any, on_change: Callable[[str, bool], None] | None = None) -> None:
        import zenoh

        self._lock = threading.Lock()
        self._online: dict[str, float] = {}
        self._listeners: list[Callable[[str, bool], None]] = [on_change] if on_change else []
        self._delete = zenoh.SampleKind.DELETE
        self._subscriber = session.liveliness().declare_subscriber(f"{ROBOTS}/*/{ALIVE}", self._seen, history=True)

    def _seen(self, sample: Any) -> None:
        name = str(sample.key_expr).split("/")[-2]
        if not ROBOT_NAME.fullmatch(name):
            log.warning("ignored a liveliness token with a malformed robot name: %r", str(sample.key_expr)[:80])
            return
        online = sample.kind != self._delete
        with self._lock:
            if online and name not in self._online and len(self._online) >= MAX_ROBOTS:
                log.warning("ignored robot %s: %d robots are known already", name, MAX_ROBOTS)
                return
            if online:
                self._online.setdefault(name, time.time())
            else:
                self._online.pop(name, None)
            listeners = list(self._listeners)
        log.info("robot %s is %s", name, "online" if online else "offline")
        for listener in listeners:
            try:
                listener(name, online)
            except Exception:  # one listener's error must not keep the others from hearing
                log.exception("a robot-directory listener failed")

    def listen(self, listener: Callable[[str, bool], None]) -> Callable[[], None]:
        """Add a listener; the function returned removes it."""
        with self._lock:
            self._listeners.append(listener)

        def remove() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return remove

    def online(self) -> dict[str, float]:
        """Live robots: name → when this directory first saw them (Unix time)."""
        with self._lock:
            return dict(self._online)

    def is_online(self, name: str) -> bool:
        with self._lock:
            return name in self._online

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._subscriber.undeclare()
