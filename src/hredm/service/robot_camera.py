"""A session's frames from the robot's own camera: its topic received, decoded off Zenoh's thread, perceived
latest-first, bad frames counted by reason, a silent camera told; and the clock rule of its stamps.

**Dropped, never queued.** Zenoh's thread only puts the message in a slot of one; a message that arrives while the
slot is full replaces the one waiting (counted as ``lagging``), so a camera faster than perception never builds a
backlog. A worker thread of the session takes the slot, decodes the image and hands it to the session's perception.

**Bad frames** (:data:`hredm.execution.images.REASONS`) are dropped and counted by reason; the console hears of
them in ``camera`` events (at most every :data:`REPORT_SECONDS`), never by a failed session.

**Silent.** No message for :data:`SILENT_SECONDS`: the camera's state is ``silent`` (a ``camera`` event says so,
and again when frames come back); messages but no usable frame for as long: ``bad``.

**The clock rule** (:class:`StreamClock`). A frame's header stamp (the robot's clock) orders the stream and times its
frames for the perception layer (a gesture's speed is measured on the camera's own times, not on the network's
jitter): a frame stamped before the last one taken is dropped (``out_of_order``). The robot's clock is never
compared with the service's: the stream's times are anchored to the service's clock when a stream starts and
re-anchored when its stamps jump (backwards by more than :data:`JUMP_SECONDS`, or ahead of the time that passed
by more than that, or :data:`BEHIND_RUN` frames in a row behind the last one taken: a stray stamp ahead of the
stream); a robot that stamps nothing (zero) is timed by arrival, and so is one whose clock runs at another rate
than the service's (:data:`MAX_RATE`: its stamps then only order the frames). Whether a gesture began after a
proposal was shown is decided on the service's clock alone: it must have begun no earlier than the first frame
that *arrived* after the proposal was shown (:meth:`Session._answer_by_gestures`), so that an offset, zero or
backwards robot clock can never let an earlier nod answer.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from hredm.execution.bus.camera import CameraSubscriber
from hredm.execution.bus.session import BusConfig
from hredm.execution.images import BadFrame, CameraImage, decode_camera

log = logging.getLogger(__name__)
SILENT_SECONDS = 3.0
"""A camera that sent nothing for this long is ``silent``."""
REPORT_SECONDS = 2.0
"""``camera`` events about bad frames come at most this often (a state change comes at once)."""
JUMP_SECONDS = 1.0
"""A stamp this far behind the last (or this far ahead of the time that passed) is a clock that jumped: the stream
is re-anchored. A stamp less far behind is a frame out of order: dropped."""
MIN_STEP = 1e-3  # seconds between two frames' stream times, at least (the stream's times only increase)
BEHIND_RUN = 3
"""This many frames in a row stamped behind the last one taken (by less than a jump) are not out of order: the
frame before them was stamped ahead of the stream (one stray stamp), and the stream is re-anchored at the last of
them. Without it, every frame until the robot's clock caught up with the stray stamp (up to a second) was lost."""

RATE_SECONDS = 2.0
"""After this many seconds (on the service's clock) of a stream timed by its stamps, the stamps' rate is checked."""
MAX_RATE = 1.25
"""A robot clock running more than this much faster or slower than the service's (its stamps' seconds per second
of arrivals, or the inverse) does not time the stream: its frames are timed by arrival, the stamps only order them.
Timed by such stamps a slow look down and up would seem a quick nod (a clock running slow), or every nod too slow to
read (one running fast)."""


class StreamClock:
    """The stream times of a camera's frames (seconds on the service's clock, from ``origin``), from their stamps.

    ``place(stamp_ns, received)`` gives a frame's time, or ``None`` for a frame out of order. Times only increase;
    the first frame of a stream (and the first after a jump) is placed at its arrival, the next ones by their
    stamps' differences; a zero stamp (a robot that stamps nothing) at its arrival. A stream whose stamps run at
    another rate than the service's clock (:data:`MAX_RATE`) is timed by arrival from then on (``by_arrival``).
    """

    def __init__(self, origin: float) -> None:
        self.origin = origin
        self._anchor: float | None = None  # stream time minus stamp (seconds)
        self._last_stamp: int | None = None  # ns
        self._last: tuple[float, float] | None = None  # (stream time, arrival) of the last frame placed
        self._behind = 0  # frames dropped in a row as out of order
        self._since: tuple[float, float] = (0.0, 0.0)  # (stream time, arrival) where it was last anchored
        self._shift = 0.0  # added to arrivals once timed by them (stream times never go back)
        self.jumps = 0
        self.by_arrival = False
        """Whether the stamps ran at another rate than the service's clock: frames are timed by arrival."""

    def place(self, stamp_ns: int, received: float) -> float | None:
        arrived = received - self.origin
        if stamp_ns == 0:
            self._anchor, self._last_stamp = None, None
            return self._take(arrived + self._shift, received)
        seconds = stamp_ns / 1e9
        if self._anchor is None or self._last is None or self._last_stamp is None:
            return self._anchor_at(seconds, stamp_ns, arrived, received)
        behind = (self._last_stamp - stamp_ns) / 1e9
        if behind >= 0:  # the same stamp again, or an earlier one
            self._behind += 1
            if behind < JUMP_SECONDS and self._behind < BEHIND_RUN:
                return None  # a frame out of order (or repeated)
            self.jumps += 1  # the clock went back, or the frame before these was stamped ahead of the stream
            return self._anchor_at(seconds, stamp_ns, arrived, received)
        self._behind = 0
        if self.by_arrival:  # the stamps only order the frames
            self._last_stamp = stamp_ns
            return self._take(arrived + self._shift, received)
        at = seconds + self._anchor
        passed = received - self._last[1]
        if at - self._last[0] > passed + JUMP_SECONDS:  # further ahead than the time that passed: a jump
            self.jumps += 1
            return self._anchor_at(seconds, stamp_ns, arrived, received)
        self._last_stamp = stamp_ns
        if not self.by_arrival and received - self._since[1] >= RATE_SECONDS:
            rate = (at - self._since[0]) / (received - self._since[1])
            if not 1 / MAX_RATE <= rate <= MAX_RATE:
                self.by_arrival = True
                self._shift = max(0.0, self._last[0] + MIN_STEP - arrived)  # times go on from where they were
                log.warning("the robot's camera stamps %.2f s a second: its frames are timed by arrival", rate)
        return self._take(arrived + self._shift if self.by_arrival else at, received)

    def _anchor_at(self, seconds: float, stamp_ns: int, arrived: float, received: float) -> float:
        self._behind = 0
        at = self._take(arrived + self._shift, received)
        self._anchor, self._last_stamp, self._since = at - seconds, stamp_ns, (at, received)
        return at

    def _take(self, at: float, received: float) -> float:
        if self._last is not None:
            at = max(at, self._last[0] + MIN_STEP)
        self._last = (at, received)
        return at


class RobotCamera:
    """The robot's camera feeding one session.

    Args:
        bus: The Zenoh session the robot is reached on.
        config: The robot's namespace and transport.
        topic: The camera's topic.
        perceive: Called on the camera's thread with each usable frame, its stream time and its arrival
            (``time.monotonic()``); it perceives the frame (the session's pipeline).
        publish: The session's events.
        max_pixels: The service's frame limit.
        origin: The session's start (``time.monotonic()``): stream times count from it.
        silent_after: Seconds without a message before the camera is ``silent``.
    """

    def __init__(
        self,
        bus: Any,
        config: BusConfig,
        topic: str,
        perceive: Callable[[CameraImage, float, float, bytes], None],
        publish: Callable[[dict[str, Any]], None],
        max_pixels: int | None,
        origin: float,
        silent_after: float = SILENT_SECONDS,
    ) -> None:
        self.topic, self.perceive, self.publish, self.max_pixels = topic, perceive, publish, max_pixels
        self.silent_after = silent_after
        self.clock = StreamClock(origin)
        self.received = self.processed = self.lagging = 0
        self.bad: collections.Counter[str] = collections.Counter()
        self.last_bad = ""
        self.state = "waiting"  # waiting, live, silent, bad
        self._started = time.monotonic()
        self._last_message = self._last_frame = self._last_bad_at = -1.0
        self._reported_bad = 0
        self._reported_at = -float("inf")
        self._slot: tuple[bytes, float] | None = None
        self._ready = threading.Condition()
        self._closed = False
        self.subscriber = CameraSubscriber(bus, config, topic, self._arrived)
        self.type_name = self.subscriber.type_name
        self._thread = threading.Thread(target=self._run, name=f"robot-camera-{topic}", daemon=True)
        self._thread.start()

    def _arrived(self, payload: bytes, received: float) -> None:
        """On Zenoh's thread: into the slot (the one waiting, if any, is dropped)."""
        with self._ready:
            self.received += 1
            self._last_message = received
            if self._slot is not None:
                self.lagging += 1
            self._slot = (payload, received)
            self._ready.notify()

    def _run(self) -> None:
        while True:
            with self._ready:
                if self._slot is None and not self._closed:
                    self._ready.wait(0.25)
                if self._closed:
                    return
                item, self._slot = self._slot, None
            try:
                if item is not None:
                    self._take(*item)
                self._watch()
            except Exception:  # the camera's thread must not die: the session would go blind silently
                log.exception("the robot's camera: a frame could not be perceived")
                time.sleep(0.1)

    def _take(self, payload: bytes, received: float) -> None:
        try:
            frame = decode_camera(payload, self.type_name, self.max_pixels)
            stamp_ns = frame.stamp.sec * 1_000_000_000 + frame.stamp.nanosec
            at = self.clock.place(stamp_ns, received)
            if at is None:
                raise BadFrame("out_of_order", f"stamped {frame.stamp.sec}.{frame.stamp.nanosec:09d}, before the last")
        except BadFrame as exc:
            with self._ready:
                self.bad[exc.reason] += 1
                self.last_bad, self._last_bad_at = f"{exc.reason}: {exc.detail}", time.monotonic()
            log.debug("the robot's camera: dropped a frame (%s)", exc)
            return
        self.perceive(frame, at, received, payload)
        with self._ready:
            self.processed += 1
            self._last_frame = time.monotonic()

    def _watch(self) -> None:
        """The camera's state (a ``camera`` event when it changes), and bad frames reported now and then."""
        now = time.monotonic()
        with self._ready:
            if self._closed:
                return
            if self._last_message < 0:
                state = "waiting" if now - self._started < self.silent_after else "silent"
            elif now - self._last_message >= self.silent_after:
                state = "silent"
            elif self._last_frame >= 0 and now - self._last_frame < self.silent_after:
                state = "live"
            elif self._last_bad_at >= 0 and now - self._last_bad_at < self.silent_after:
                state = "bad"  # messages come, and none of them lately could be used
            else:
                state = "waiting"  # the first message is being perceived
            bad = sum(self.bad.values())
            changed = state != self.state
            report = changed or (bad > self._reported_bad and now - self._reported_at >= REPORT_SECONDS)
            self.state = state
            if report:
                self._reported_bad, self._reported_at = bad, now
        if report:
            self.publish({"type": "camera", **self.status()})

    def status(self) -> dict[str, Any]:
        """What the console shows of the camera."""
        with self._ready:
            now = time.monotonic()
            return {
                "source": "robot",
                "topic": self.topic,
                "message_type": self.type_name,
                "state": self.state,
                "silent_seconds": round(now - max(self._last_message, self._started), 1),
                "received": self.received,
                "processed": self.processed,
                "lagging": self.lagging,
                "bad": dict(self.bad),
                "last_bad": self.last_bad or None,
            }

    def close(self) -> None:
        """Stop receiving; returns once a frame being perceived is done (from any thread, as often as asked)."""
        with self._ready:
            self._closed, self.state, self._slot = True, "stopped", None
            self._ready.notify_all()
        self.subscriber.close()
        if self._thread is not threading.current_thread():
            self._thread.join(5)
