"""The robot across the bus as a Navigator: Nav2's ``NavigateToPose`` action client, which also speaks and hears.

It has the shape of Nav2's simple commander (``submit``, ``is_complete``, ``feedback``, ``cancel``, ``result``);
stops are retried by a thread of its own until the robot acknowledges them.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hredm.errors import ConfigError
from hredm.execution import messages
from hredm.execution.bus.keys import (
    AUDIO,
    CANCEL_GOAL,
    FACES_TRACKED,
    FEEDBACK,
    GET_RESULT,
    ROBOT_NAME,
    SEND_GOAL,
    SPEECH,
    STATUS,
    RosLink,
)
from hredm.execution.bus.session import BusConfig
from hredm.execution.bus.speaker import speech_seconds
from hredm.execution.house import Pose
from hredm.execution.messages import CancelCode, GoalId, GoalStatus, NavFeedback, Result
from hredm.execution.tasks import Feedback, TaskResult

log = logging.getLogger("hredm.bus")
DETAILS_GRACE = 1.0  # seconds an abort's status waits for its reason from get_result


@dataclass
class _Goal:
    """A goal as the client knows it. ``phase``: ``sending`` (the robot may or may not have it yet), ``active``
    (accepted, or unanswered: the robot may be driving it) or ``ended`` (the robot said so, or said it has none)."""

    id: GoalId
    pose: Pose
    heard: float
    phase: str = "sending"
    feedback: NavFeedback | None = None
    result: Result | None = None
    detailed: bool = False  # the result came from get_result (with Nav2's error), not only from the status
    ended_at: float = math.inf
    abandoned: str = ""  # why the client gave up waiting (the robot fell silent or went offline)
    unproven_until: float = 0.0  # a goal sent but never answered: "unknown goal" is no proof before this time


class BusNavigator:
    """A :class:`~hredm.execution.tasks.Navigator` for a robot across the bus: Nav2's NavigateToPose action client.

    ``submit`` sends one goal (a fresh UUID) and waits for the robot to accept it; feedback and status are read
    for that goal only; the result comes from a get_result query renewed for as long as the goal runs. Stopping is
    never a single message: ``cancel`` (and ``close``, and a goal whose outcome is unknown) puts the goal in a set
    that a thread of its own keeps cancelling until the robot answers the cancel. That thread outlives ``close``
    while a cancel is unacknowledged (it keeps the navigator's subscribers until then), and retries through the
    robot's absences: only the Zenoh session's end stops it.

    A goal sent without an answer (the robot silent, gone, or a garbled reply) may still have reached the robot, so
    it is cancelled too; an "unknown goal" answer counts as proof that the robot does not have it only once the
    goal has had ``answer_timeout`` more to arrive (a cancel may overtake the goal on its way).

    Args:
        session: An open Zenoh session.
        config: Keys and namespace.
        answer_timeout: Seconds to wait for the robot to answer a request, and between its reports while it works.
        frame_id: The frame of goals.
        result_timeout: Seconds each get_result query is held open (renewed while the goal runs).
        cancel_every: Seconds between attempts to cancel what the robot has not acknowledged (up to 1 s while it
            does not answer).
    """

    def __init__(
        self,
        session: Any,
        config: BusConfig,
        answer_timeout: float = 5.0,
        frame_id: str = "map",
        result_timeout: float = 10.0,
        cancel_every: float = 0.2,
    ) -> None:
        self.session, self.config, self.answer_timeout, self.frame_id = session, config, answer_timeout, frame_id
        self.result_timeout, self.cancel_every = result_timeout, cancel_every
        self.last_error = ""
        self.lost = False
        """True when the last goal ended because the robot did not answer (not because it reported a failure)."""
        self.pose: Pose | None = None
        self.odometer = 0.0
        self.stops: list[float] = []
        """Seconds from each cancel request to the robot's acknowledgement (the latest last; for benchmarks)."""
        self.guard: Callable[[], str | None] | None = None
        """Asked before every goal is sent (and re-sent): a reason not to send it (``None``: send). A lease, say."""
        self.on_stop: Callable[[str, bool], None] | None = None
        """Called with (what, acknowledged) when the robot acknowledges a cancel, and when ``close`` returns with a
        cancel not yet acknowledged (still being retried)."""
        self._lock = threading.Condition()
        self._goals: dict[GoalId, _Goal] = {}  # every goal the robot may still be driving
        self._current: _Goal | None = None
        self._cancels: dict[GoalId, float] = {}  # goals to cancel → when the cancel was asked for
        self._cancel_every_goal: float | None = None
        self._offline: str | None = None
        self._closed = False
        self._finished = False
        self._warned: dict[GoalId, float] = {}
        self._generation, self._pause = 0, cancel_every
        self._microphone: Any = None  # the subscriber of listen(), while it listens
        self.speaking_until = -math.inf
        """Until when (``time.monotonic``) the robot is, at a guess, still saying what it was last sent (:meth:`say`:
        :func:`speech_seconds`): its microphone hears its own voice until then."""
        self.link = link = RosLink(config)
        self._speech = session.declare_publisher(link.key(SPEECH))
        self._tracked = session.declare_publisher(link.key(FACES_TRACKED))
        self._subscribers = [
            session.declare_subscriber(link.key(FEEDBACK), self._on_feedback),
            session.declare_subscriber(link.key(STATUS), self._on_status),
        ]
        self._tokens = link.declare_node(
            session,
            publishers=[SPEECH, FACES_TRACKED],
            subscribers=[FEEDBACK, STATUS],
            clients=[SEND_GOAL, GET_RESULT, CANCEL_GOAL],
        )
        self._canceller = threading.Thread(target=self._cancel_loop, name="bus-canceller", daemon=True)
        self._canceller.start()

    # -- requests --------------------------------------------------------------------------------------------

    def _query(
        self, key: str, payload: bytes, timeout: float, interrupted: Callable[[], bool] | None = None
    ) -> tuple[bytes | None, str, bool]:
        """One Zenoh query: (the reply's bytes or ``None``, why not, whether anything received the query).

        ``interrupted``: polled while waiting; when it turns true, the wait ends (``None``, "interrupted").
        """
        import zenoh

        try:
            # No consolidation: a reply is delivered as it comes, not when the robot finishes with the query.
            options: dict[str, Any] = {"attachment": attachment} if (attachment := self.link.attachment()) else {}
            replies = self.session.get(
                self.link.key(key),
                payload=payload,
                timeout=timeout,
                consolidation=zenoh.ConsolidationMode.NONE,
                **options,
            )
            while True:
                if interrupted is None:
                    reply = replies.recv()
                else:
                    reply = replies.try_recv()
                    if reply is None:
                        if interrupted():
                            return None, "interrupted", True
                        time.sleep(0.02)
                        continue
                if reply.ok is not None:
                    return reply.ok.payload.to_bytes(), "", True
                why = reply.err.payload.to_string()[:200]
                return None, "no answer in time" if why.lower() == "timeout" else f"the robot answered {why!r}", True
        except zenoh.ZError:  # the query ended without a reply (or the session is closed)
            if self.session.is_closed():
                return None, "the bus is closed", True
        return None, f"nothing on the bus answers {self.link.key(key)!r}", False

    def _refusal(self) -> str | None:
        """Why no goal may be sent now (under the lock), or ``None``."""
        if self._closed:
            return "the navigator is closed"
        return self._offline or (self.guard() if self.guard is not None else None)

    def submit(self, goal: Pose) -> bool:
        """Send ``goal``; True once the robot accepts it. False with ``last_error`` if it refuses or is silent."""
        with self._lock:
            # A cancel of every goal still on its way would cancel this one too: wait for it (bounded).
            deadline = time.monotonic() + self.answer_timeout
            while self._cancel_every_goal is not None and not self._closed and time.monotonic() < deadline:
                self._lock.wait(deadline - time.monotonic())
            refusal = self._refusal()
            if refusal is None and self._cancel_every_goal is not None:
                refusal = "the robot has not confirmed that it stopped what it ran before"
            if refusal is not None:
                self._current, self.last_error, self.lost = None, refusal, True
                return False
            task = _Goal(messages.new_goal_id(), goal, time.monotonic())
            self._goals[task.id], self._current, self.last_error, self.lost = task, task, "", False
        request = messages.send_goal_request(task.id, goal, messages.Stamp.now(), self.frame_id)
        deadline = time.monotonic() + self.answer_timeout
        while True:  # re-sent only while nothing received it (the link may still be coming up): never a new goal
            answer, why, reached = self._query(SEND_GOAL, request, max(0.05, deadline - time.monotonic()))
            if reached or time.monotonic() >= deadline:
                break
            time.sleep(0.05)
            with self._lock:
                refusal = self._refusal()  # the lease, a stop, the robot gone: asked again before each re-send
            if refusal is not None:
                why = refusal
                break
        if not reached and why.startswith("nothing on the bus"):
            why = f"nothing on the bus answered {self.link.key(SEND_GOAL)!r} within {self.answer_timeout:g} s"
        try:
            accepted = messages.read_send_goal_response(answer)[0] if answer is not None else None
        except ValueError as exc:
            accepted, why = None, f"a malformed answer ({exc})"
        with self._lock:
            if accepted is None or (accepted and self._closed):
                # It may have reached the robot all the same (a link that dropped before the reply, a garbled
                # reply, a late one): it is cancelled until the robot says it has not got it.
                task.phase, task.abandoned = "active", why if accepted is None else "the navigator was closed"
                task.unproven_until = time.monotonic() + self.answer_timeout
                self.last_error, self.lost = f"the robot did not answer the goal: {why}", True
                if accepted:
                    self.last_error = "the navigator was closed while the goal was sent"
                self._cancel(task.id)
                return False
            if not accepted:
                self._forget(task)
                self._current, self.last_error = None, "the robot rejected the goal"
                return False
            # An rclcpp server answers before it registers the goal: "unknown goal" is no proof for a moment.
            task.phase, task.heard = "active", time.monotonic()
            task.unproven_until = task.heard + self.answer_timeout
            self._lock.notify_all()
        threading.Thread(target=self._await_result, args=(task,), name="bus-result", daemon=True).start()
        return True

    def _await_result(self, task: _Goal) -> None:
        request = messages.get_result_request(task.id)

        def over() -> bool:  # no result to wait for any more (an ended goal's reason may still be on its way)
            with self._lock:
                late = task.phase == "ended" and time.monotonic() - task.ended_at > DETAILS_GRACE
                return task.detailed or self._finished or late or (task.phase == "ended" and task.result is None)

        while not over():
            answer, _, _ = self._query(GET_RESULT, request, self.result_timeout, interrupted=over)
            if answer is not None:
                try:
                    result = messages.read_get_result_response(answer)
                except ValueError as exc:
                    log.warning("ignored a malformed result: %s", exc)
                else:
                    with self._lock:
                        settled = result.status is not GoalStatus.UNKNOWN or time.monotonic() >= task.unproven_until
                        if settled:
                            self._end(task, result, detailed=True)
                    if settled:
                        return
                    # The goal may not be registered yet: asked again below.
            time.sleep(0.2)  # the query timed out (renewed: a bridge's own timeout is 10 s) or the robot is away

    # -- what the robot reports ------------------------------------------------------------------------------

    def _on_feedback(self, sample: Any) -> None:
        try:
            goal_id, feedback = messages.read_feedback_message(sample.payload.to_bytes())
        except ValueError as exc:
            log.warning("ignored a malformed feedback message: %s", exc)
            return
        with self._lock:
            task = self._goals.get(goal_id)
            if task is None and self._current is not None and self._current.id == goal_id:
                task = self._current  # its last report may come after its status said it ended
            if task is None:
                return  # another goal's (another client's, or one given up here)
            if self.pose is not None:
                self.odometer += self.pose.distance(feedback.pose)
            task.feedback, task.heard, self.pose = feedback, time.monotonic(), feedback.pose
            self._lock.notify_all()

    def _on_status(self, sample: Any) -> None:
        try:
            statuses = messages.read_status_array(sample.payload.to_bytes())
        except ValueError as exc:
            log.warning("ignored a malformed status: %s", exc)
            return
        with self._lock:
            for goal_id, status in statuses:
                task = self._goals.get(goal_id)
                if task is None:
                    continue
                task.heard = time.monotonic()
                if status.terminal:  # the result's details follow from get_result, when it comes
                    self._end(task, Result(status))
            self._lock.notify_all()

    def _end(self, task: _Goal, result: Result, detailed: bool = False) -> None:
        """The robot says the goal is over (under the lock): it is no longer one that it may be driving."""
        if task.result is None or (detailed and not task.detailed):
            task.result, task.detailed = result, detailed
            task.ended_at = min(task.ended_at, time.monotonic())
        self._forget(task)
        self._lock.notify_all()

    def _forget(self, task: _Goal) -> None:
        task.phase = "ended"
        self._goals.pop(task.id, None)
        self._cancels.pop(task.id, None)
        self._warned.pop(task.id, None)

    # -- the Navigator interface -----------------------------------------------------------------------------

    def is_complete(self) -> bool:
        with self._lock:
            task = self._current
            if task is None or task.abandoned:
                return True
            if task.result is not None:
                # An abort's reason comes from get_result, which may follow the status by a moment.
                waiting = task.result.status is GoalStatus.ABORTED and not task.detailed
                return not waiting or time.monotonic() - task.ended_at > DETAILS_GRACE
            if time.monotonic() - task.heard > self.answer_timeout:
                task.abandoned = f"the robot stopped reporting for {self.answer_timeout:g} s"
                self.last_error, self.lost = task.abandoned, True
                self._cancel(task.id)  # it may still be driving: stop it
                return True
            return False

    def wait(self, timeout: float) -> None:
        """Sleep until the robot reports or ``timeout`` seconds pass."""
        with self._lock:
            self._lock.wait(timeout)

    def feedback(self) -> Feedback | None:
        with self._lock:
            task = self._current
            if task is None or task.feedback is None:
                return None
            fb = task.feedback
            return Feedback(fb.pose, fb.distance_remaining, fb.navigation_time, fb.estimated_time_remaining)

    def result(self) -> TaskResult:
        with self._lock:
            task = self._current
            if task is None:
                return TaskResult.FAILED if self.last_error else TaskResult.UNKNOWN
            if task.abandoned:  # given up here: what the robot says later changes nothing
                self.last_error = task.abandoned
                return TaskResult.FAILED
            if task.result is None:
                return TaskResult.UNKNOWN
            status = task.result.status
            if status is GoalStatus.SUCCEEDED:
                return TaskResult.SUCCEEDED
            if status is GoalStatus.CANCELED:
                return TaskResult.CANCELED
            code = f" (error {task.result.error_code})" if task.result.error_code else ""
            if status is GoalStatus.ABORTED:
                self.last_error = f"the robot aborted the goal: {task.result.error_msg or 'no reason given'}{code}"
            else:
                self.last_error = "the robot no longer knows the goal"
            return TaskResult.FAILED

    def cancel(self) -> None:
        """Stop the running goal: the robot is asked until it acknowledges (returns at once)."""
        with self._lock:
            task = self._current
            if task is not None and task.phase != "ended":
                self._cancel(task.id)

    def cancel_any(self) -> None:
        """Cancel every goal the robot runs (a session taking it over clears what an earlier one left). No goal is
        sent until the robot has acknowledged it: a cancel of every goal also cancels one accepted before it
        arrives."""
        with self._lock:
            self._cancel_every_goal = self._cancel_every_goal or time.monotonic()
            self._kick()

    def _cancel(self, goal_id: GoalId) -> None:
        self._cancels.setdefault(goal_id, time.monotonic())
        self._kick()

    def _kick(self) -> None:
        """Something new to cancel (under the lock): the canceller goes now, not at its next retry."""
        self._generation += 1
        self._lock.notify_all()

    def unstopped(self) -> list[str]:
        """The goals (hex ids) the robot may still be driving whose cancel it has not acknowledged."""
        with self._lock:
            return [goal_id.hex() for goal_id in self._cancels]

    def _cancel_loop(self) -> None:
        pause = self.cancel_every
        while True:
            try:
                if not self._cancel_round(pause):
                    break
                pause = self._pause
            except Exception:  # the canceller must never die: every stop depends on it
                log.exception("the canceller failed a round; it goes on")
                time.sleep(1.0)
        self._finish()

    def _cancel_round(self, pause: float) -> bool:
        """Wait for something to cancel, then ask the robot once for each; False when nothing is left after close."""
        with self._lock:
            while not self._pending() and not self._closed:
                self._lock.wait()
            if self._closed and not self._pending():
                return False
            # A goal still being sent is cancelled once its send_goal has ended (answered or not): a cancel that
            # overtook the goal would be answered "unknown goal" and the goal then driven.
            wanted = [(g, t) for g, t in self._cancels.items() if self._goals.get(g, _SENT).phase != "sending"]
            if self._cancel_every_goal is not None:
                wanted.append((messages.EVERY_GOAL, self._cancel_every_goal))
        if self.session.is_closed():
            self._give_up("the bus closed")
            return False
        answered = [self._cancel_once(goal_id, asked, min(self.answer_timeout, 1.0)) for goal_id, asked in wanted]
        # Quick retries while the robot answers (or a goal is still on its way), slower while it does not; reports
        # arriving meanwhile do not hasten them, only something new to cancel does.
        self._pause = self.cancel_every if all(answered) else min(1.0, pause * 1.5)
        with self._lock:
            generation, until = self._generation, time.monotonic() + self._pause
            while self._pending() and self._generation == generation and time.monotonic() < until:
                self._lock.wait(until - time.monotonic())
        return True

    def _pending(self) -> bool:
        return bool(self._cancels) or self._cancel_every_goal is not None

    def _cancel_once(self, goal_id: GoalId, asked: float, timeout: float) -> bool:
        """One cancel request; True when the robot answered (acknowledged, or it will be asked again)."""
        answer, why, _ = self._query(CANCEL_GOAL, messages.cancel_request(goal_id), timeout)
        code = None
        if answer is not None:
            try:
                code = messages.read_cancel_response(answer)[0]
            except ValueError as exc:
                why = f"a malformed answer ({exc})"
        what = "every goal" if goal_id == messages.EVERY_GOAL else f"goal {goal_id.hex()[:8]}"
        if code is None or code is CancelCode.REJECTED:
            self._warn(goal_id, f"cancel of {what} not acknowledged ({why if code is None else 'rejected'}); retrying")
            return code is not None
        with self._lock:
            if goal_id == messages.EVERY_GOAL:
                if self._cancel_every_goal == asked:
                    self._cancel_every_goal = None
            else:
                task = self._goals.get(goal_id)
                if code is CancelCode.UNKNOWN_GOAL_ID and task is not None and time.monotonic() < task.unproven_until:
                    return True  # the goal may still be on its way: asked again
                self._cancels.pop(goal_id, None)
                if task is not None and code is not CancelCode.NONE:  # the robot has it no more (or never had)
                    gone = GoalStatus.UNKNOWN if code is CancelCode.UNKNOWN_GOAL_ID else GoalStatus.ABORTED
                    self._end(task, task.result or Result(gone))
            self.stops.append(time.monotonic() - asked)
            del self.stops[:-1000]
            self._lock.notify_all()
        log.info("cancel of %s acknowledged (%s)", what, code.name)
        self._tell(what, True)
        return True

    def _tell(self, what: str, acknowledged: bool) -> None:
        """``on_stop``, whose errors are logged: they must not stop the canceller."""
        if self.on_stop is not None:
            try:
                self.on_stop(what, acknowledged)
            except Exception:
                log.exception("an on_stop listener failed")

    def _warn(self, goal_id: GoalId, message: str) -> None:
        """Log a failed cancel at most every 5 s per goal (it is retried several times a second)."""
        now = time.monotonic()
        if now - self._warned.get(goal_id, -math.inf) >= 5.0:
            self._warned[goal_id] = now
            log.warning(message)

    def _give_up(self, why: str) -> None:
        with self._lock:
            pending = list(self._cancels)
        for goal_id in pending:
            log.error(
                "could not stop the robot: its goal %s was never acknowledged as cancelled (%s)", goal_id.hex(), why
            )
            self._tell(f"goal {goal_id.hex()[:8]}", False)
        self._finish()

    # -- the robot's presence --------------------------------------------------------------------------------

    def offline(self, reason: str = "the robot went offline") -> None:
        """The robot is gone (its liveliness token disappeared): a running task fails now, and no goal is sent
        until :meth:`online`. Whatever it may still drive is cancelled as soon as it answers again (the cancels
        are retried through its absence)."""
        with self._lock:
            self._offline = reason
            task = self._current
            if task is not None and task.phase != "ended" and task.result is None:
                task.abandoned, self.last_error, self.lost = reason, reason, True
                self._cancel(task.id)
            self._lock.notify_all()

    def online(self) -> None:
        """The robot is back: its old goals are cancelled, not resumed."""
        with self._lock:
            self._offline = None
            self._lock.notify_all()
        self.cancel_any()

    def close(self, wait: float | None = None) -> None:
        """No more goals; cancel every goal the robot may still drive, waiting up to ``wait`` seconds (by default
        the answer timeout) for the robot to acknowledge. What it has not acknowledged by then is still retried in
        the background (``on_stop(what, False)`` says so), until it is or the Zenoh session ends; the publishers
        and subscribers go when nothing is left to stop."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            microphone, self._microphone = self._microphone, None  # nobody is left to hear (listen() now refuses)
        if microphone is not None:
            with contextlib.suppress(Exception):
                microphone.undeclare()
        with self._lock:
            # What this navigator sent is cancelled until acknowledged; its cancel of every goal (a courtesy to an
            # earlier session) is not, or it would cancel the next session's goals: that session sends its own.
            self._cancel_every_goal = None
            for goal_id, task in self._goals.items():
                if task.result is None:
                    self._cancel(goal_id)
            self._lock.notify_all()
            deadline = time.monotonic() + (self.answer_timeout if wait is None else wait)
            while self._pending() and time.monotonic() < deadline:
                self._lock.wait(max(0.0, deadline - time.monotonic()))
            pending = list(self._cancels)
        for goal_id in pending:
            log.warning("goal %s: the robot has not acknowledged its cancel yet; still trying", goal_id.hex())
            self._tell(f"goal {goal_id.hex()[:8]}", False)

    def _finish(self) -> None:
        """Undeclare the publishers, subscribers and tokens (once; when nothing is left to stop)."""
        with self._lock:
            if self._finished:
                return
            self._finished = True
            self._lock.notify_all()
        for entity in (*self._tokens, *self._subscribers, self._speech, self._tracked):
            with contextlib.suppress(Exception):
                entity.undeclare()

    # -- speech and faces ------------------------------------------------------------------------------------

    def listen(self, on_audio: Callable[[bytes], None] | None) -> None:
        """Hear the robot's microphone (:data:`AUDIO`): ``on_audio`` is called, on Zenoh's thread, with the bytes
        of each message (16 kHz mono 16-bit PCM, little-endian, by agreement: audio_common's ``audio_capture`` with
        ``format:=wave``, ``channels:=1``, ``sample_rate:=16000``, ``sample_format:=S16LE``); a message that is not
        an ``AudioData`` is dropped (logged once a minute at most, with how many: a flood of them must not flood the
        log). ``None`` stops listening (as does :meth:`close`). Audio is passed on, never kept."""
        with self._lock:
            old, self._microphone = self._microphone, None
            if on_audio is not None and not self._closed:
                malformed = {"count": 0, "logged": -math.inf}

                def receive(sample: Any) -> None:
                    try:
                        pcm = messages.read_audio_data(sample.payload.to_bytes())
                    except ValueError as exc:
                        malformed["count"] += 1
                        if time.monotonic() - malformed["logged"] >= 60.0:
                            malformed["logged"] = time.monotonic()
                            log.warning("ignored %d malformed audio message(s), the last: %s", malformed["count"], exc)
                            malformed["count"] = 0
                        return
                    on_audio(pcm)

                self._microphone = self.session.declare_subscriber(self.link.key(AUDIO), receive)
        if old is not None:
            with contextlib.suppress(Exception):
                old.undeclare()

    def say(self, text: str) -> None:
        """Send a spoken prompt to the robot (``hredm/speech``)."""
        self.speaking_until = max(self.speaking_until, time.monotonic()) + speech_seconds(text)
        self._put(self._speech, messages.string(text))

    def show_expression(self, face: str, name: str, confidence: float, frame_id: str = "camera") -> None:
        """Publish a face's expression, ROS4HRI style, on ``humans/faces/<face>/expression`` (``face``: a ROS4HRI
        id, :func:`~.keys.face_id`)."""
        if not ROBOT_NAME.fullmatch(face):
            raise ConfigError(f"face id {face!r}: expected a ROS 2 name token")
        data = messages.expression(name, confidence, messages.Stamp.now(), frame_id)
        attachment = self.link.attachment()
        key = self.link.expression_key(face)
        self.session.put(key, data, **({"attachment": attachment} if attachment else {}))

    def show_faces(self, faces: list[str], frame_id: str = "camera") -> None:
        """Publish the ids of the faces tracked now on ``humans/faces/tracked`` (ROS4HRI)."""
        self._put(self._tracked, messages.ids_list(faces, messages.Stamp.now(), frame_id))

    def _put(self, publisher: Any, data: bytes) -> None:
        attachment = self.link.attachment()
        publisher.put(data, **({"attachment": attachment} if attachment else {}))


_SENT = _Goal(bytes(16), Pose(0.0, 0.0, 0.0), 0.0, phase="active")  # a goal no longer in the table
