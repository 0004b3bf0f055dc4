"""The service's defences: body limits on the bytes actually received, security headers (a Content-Security-Policy
with no third-party origin), slowing and refusing repeated failed authentication, single-use WebSocket tickets and
the WebSocket's ``Origin`` check. Pure ASGI where it wraps requests, so nothing reads a body twice."""

from __future__ import annotations

import asyncio
import collections
import secrets
import threading
import time
from collections.abc import Iterable
from typing import Any

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self'; connect-src 'self'; img-src 'self' blob: data:; "
    "media-src 'self' blob:; style-src 'self' 'unsafe-inline'; object-src 'none'; base-uri 'none'; "
    "frame-ancestors 'none'; form-action 'self'"
)
SECURITY_HEADERS = [
    (b"content-security-policy", CONTENT_SECURITY_POLICY.encode()),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"x-frame-options", b"DENY"),
]


class BodyTooLarge(HTTPException):
    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body over {limit} bytes")


class BodyLimit:
    """413 for a request body over ``limit`` bytes, counted as they arrive (a chunked body has no
    ``Content-Length`` to trust); a declared length over the limit is refused before anything is read."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.limit):
            await _json(send, 413, f"request body over {self.limit} bytes")
            return
        received = 0

        async def counted() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.limit:
                    # An HTTPException: FastAPI lets it through its body parsing, and its handler answers 413.
                    raise BodyTooLarge(self.limit)
            return message

        await self.app(scope, counted, send)


class SecurityHeaders:
    """Adds the Content-Security-Policy and its companions to every HTTP answer."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                message["headers"] = [*message.get("headers", []), *SECURITY_HEADERS]
            await send(message)

        await self.app(scope, receive, with_headers)


async def _json(send: Send, status: int, detail: str) -> None:
    import json

    body = json.dumps({"detail": detail}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    await send({"type": "http.response.start", "status": status, "headers": [*headers, *SECURITY_HEADERS]})
    await send({"type": "http.response.body", "body": body})


class FailedAuth:
    """Failed authentications per client: each one is answered after a delay that grows with the client's recent
    failures, and beyond ``limit`` failures in ``window`` seconds a failure is answered 429. A right token is never
    slowed or refused. Bounded: at most ``max_clients`` clients are remembered."""

    def __init__(self, limit: int = 10, window: float = 60.0, step: float = 0.1, max_clients: int = 4096) -> None:
        self.limit, self.window, self.step, self.max_clients = limit, window, step, max_clients
        self._failures: collections.OrderedDict[str, collections.deque[float]] = collections.OrderedDict()
        self._lock = threading.Lock()

    def record(self, client: str) -> tuple[int, float]:
        """Count a failure; the client's recent failures and the delay to answer it after."""
        now = time.monotonic()
        with self._lock:
            times = self._failures.pop(client, None) or collections.deque()
            while times and times[0] < now - self.window:
                times.popleft()
            times.append(now)
            self._failures[client] = times
            while len(self._failures) > self.max_clients:
                self._failures.popitem(last=False)
            count = len(times)
        return count, min(2.0, self.step * (count - 1))

    def blocked(self, count: int) -> bool:
        return count > self.limit

    def retry_after(self) -> int:
        return int(self.window)

    async def fail(self, client: str) -> bool:
        """Record a failure and wait its delay; whether the client is now over the limit (answer 429)."""
        count, delay = self.record(client)
        if delay:
            await asyncio.sleep(delay)
        return self.blocked(count)


class Tickets:
    """Single-use tickets for a session's WebSocket: made by an authenticated REST call, valid ``ttl`` seconds, so
    the long-lived API token never travels in a URL (where proxies and logs keep it). Bounded."""

    def __init__(self, ttl: float = 30.0, max_tickets: int = 1024) -> None:
        self.ttl, self.max_tickets = ttl, max_tickets
        self._tickets: dict[str, tuple[int, float]] = {}
        self._lock = threading.Lock()

    def issue(self, session_id: int) -> str:
        ticket = secrets.token_urlsafe(24)
        now = time.monotonic()
        with self._lock:
            self._tickets = {t: v for t, v in self._tickets.items() if v[1] > now}
            while len(self._tickets) >= self.max_tickets:
                self._tickets.pop(next(iter(self._tickets)))
            self._tickets[ticket] = (session_id, now + self.ttl)
        return ticket

    def redeem(self, ticket: str | None, session_id: int) -> bool:
        """Whether ``ticket`` opens ``session_id``; a ticket is used up by any attempt."""
        if not ticket:
            return False
        with self._lock:
            entry = self._tickets.pop(ticket, None)
        return entry is not None and entry[0] == session_id and entry[1] > time.monotonic()


def origin_allowed(headers: Any, allowed: Iterable[str]) -> bool:
    """The WebSocket's ``Origin`` check (cross-site WebSocket hijacking): a browser always sends ``Origin``, and it
    must be the console's own (the scheme and ``Host`` the request came to) or one of ``allowed``. A client that
    sends no ``Origin`` is not a browser page and is let through (it still needs a ticket)."""
    origin = headers.get("origin")
    if origin is None:
        return True
    host = headers.get("host", "")
    own = {f"http://{host}", f"https://{host}"}
    return origin in own or origin in set(allowed)
