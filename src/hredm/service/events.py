"""The fan-out of a session's events to the WebSockets watching it, each through a bounded queue of its own."""

from __future__ import annotations

import asyncio
import collections
import threading
from typing import Any

QUEUE_SIZE = 256  # events waiting for one slow watcher; the oldest are dropped beyond it


class EventHub:
    """The events of one session: the last 200 kept for a watcher that joins late, and one bounded queue per
    watcher (a watcher that does not read loses its oldest events, counted in ``dropped``, never the service's
    memory)."""

    def __init__(self) -> None:
        self.session_id = 0
        self.history: collections.deque[dict[str, Any]] = collections.deque(maxlen=200)
        self.dropped = 0
        self._subscribers: set[tuple[asyncio.AbstractEventLoop, asyncio.Queue[dict[str, Any]]]] = set()
        self._lock = threading.Lock()

    def publish(self, event: dict[str, Any]) -> None:
        """Send an event (from any thread) to every watcher."""
        event = {"session": self.session_id, **event}
        with self._lock:
            if event["type"] != "robot":
                self.history.append(event)
            watchers = list(self._subscribers)
        for loop, queue in watchers:
            try:
                loop.call_soon_threadsafe(self._put, queue, event)
            except RuntimeError:  # the watcher's event loop has closed
                self.unsubscribe(queue)

    def _put(self, queue: asyncio.Queue[dict[str, Any]], event: dict[str, Any]) -> None:
        if queue.full():
            queue.get_nowait()
            self.dropped += 1
        queue.put_nowait(event)

    def subscribe(self) -> asyncio.Queue[dict[str, Any]]:
        queue: asyncio.Queue[dict[str, Any]] = asyncio.Queue(QUEUE_SIZE)
        with self._lock:
            self._subscribers.add((asyncio.get_running_loop(), queue))
        return queue

    def unsubscribe(self, queue: asyncio.Queue[dict[str, Any]]) -> None:
        with self._lock:
            self._subscribers = {s for s in self._subscribers if s[1] is not queue}
