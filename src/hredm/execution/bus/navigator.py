"""The robot across the bus as a Navigator: Nav2's ``NavigateToPose`` action client, which also speaks and hears.

It has the shape of Nav2's simple commander (``submit``, ``is_complete``, ``feedback``, ``cancel``, ``result``);
stops are retried by a thread of its own until the robot answers them.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Protocol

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
    action_server_token,
)
from hredm.execution.bus.session import BusConfig
from hredm.execution.bus.speaker import speech_seconds
from hredm.execution.house import Pose
from hredm.execution.messages import CancelCode, GoalId, GoalStatus, NavFeedback, Result
from hredm.execution.tasks import Feedback, TaskResult

log = logging.getLogger("hredm.bus")
retries = logging.getLogger("hredm.bus.retries")  # a cancel not answered yet (a command line may say it its way)
DETAILS_GRACE = 1.0  # seconds an abort's status waits for its reason from get_result
RESULT_TIMEOUT = 600.0
"""Seconds a get_result query is held open. Neither Zenoh's routers nor zenoh-bridge-ros2dds time a query out
before the querier's own timeout (the bridge keeps it until the action server answers), so one query serves a goal
of up to 10 minutes; it is asked again only when it ends without an answer (the link dropped, or a longer goal)."""
ANSWERED_KEPT = 1024  # goals whose cancel the robot answered, remembered so that none is cancelled twice


class GoalJournal(Protocol):
    """Where a navigator writes down the goals it sends (the service's: the memory), so that a later session cancels
    what hredm itself left running, and nothing else (not another client's goals)."""

    def sent(self, goal_id: GoalId) -> None:
        """Called before the goal is sent; an exception keeps it from being sent."""

    def ended(self, goal_ids: list[GoalId]) -> None:
        """These goals run no more (the robot reported their end, or answered their cancel); from the canceller's
        thread."""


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
    stop: str = ""  # the robot's answer to its cancel: "" (none yet), "canceling" or "ending" (it ends anyway)


class BusNavigator:
    """A :class:`~hredm.execution.tasks.Navigator` for a robot across the bus: Nav2's NavigateToPose action client.

    ``submit`` sends one goal (a fresh UUID) and waits for the robot to accept it; feedback and status are read
    for that goal only; the result comes from one get_result query held open for :data:`RESULT_TIMEOUT`. Stopping is
    never a single message: ``cancel`` (and ``close``, and a goal whose outcome is unknown) puts the goal in a set
    that a thread of its own keeps cancelling until the robot answers the cancel, once: a goal whose cancel the
    robot acknowledged (``ERROR_NONE``) or said was ending anyway (``ERROR_GOAL_TERMINATED``) is never cancelled
    again, and waits for its result. That thread outlives ``close`` while a cancel is unanswered (it keeps the
    navigator's subscribers until then), and retries through the robot's absences: only :meth:`abandon` or the
    Zenoh session's end stops it.

    A goal sent without an answer (the robot silent, gone, or a garbled reply) may still have reached the robot, so
    it is cancelled too, unless nothing on the bus served its send_goal while it was sent; an "unknown goal" answer
    counts as proof that the robot does not have it only once the goal has had ``answer_timeout`` more to arrive (a
    cancel may overtake the goal on its way).

    The robot's presence: where zenoh-bridge-ros2dds announces the action server (:func:`~.keys.action_server_token`),
    from that token: when it goes, a running task fails at once and no goal is sent until it is back; when it comes
    back, the cancels go at once. Where none is announced (rmw_zenoh, the bridge's older releases, a robot of its
    own), from the robot's answers and reports: silent for ``answer_timeout`` mid-goal, the task fails; heard again,
    the cancels go at once.

    Args:
        session: An open Zenoh session.
        config: Keys and namespace.
        answer_timeout: Seconds to wait for the robot to answer a request, and between its reports while it works.
        frame_id: The frame of goals.
        result_timeout: Seconds each get_result query is held open (asked again only if it ends unanswered).
        cancel_every: Seconds between attempts to cancel what the robot has not answered (up to 1 s while it
            does not answer).
    """

    def __init__(
        self,
        session: Any,
        config: BusConfig,
        answer_timeout: float = 5.0,
        frame_id: str = "map",
        result_timeout: float = RESULT_TIMEOUT,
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
        """Seconds from each cancel request to the robot's answer (the latest last; for benchmarks)."""
        self.guard: Callable[[], str | None] | None = None
        """Asked before every goal is sent (and re-sent): a reason not to send it (``None``: send). A lease, say."""
        self.journal: GoalJournal | None = None
        """Told of every goal before it is sent, and when it runs no more (``None``: nobody keeps them)."""
        self.on_stop: Callable[[str, bool], None] | None = None
        """Called with (what, True) when the robot answers a cancel, and once with (what, False) when it has not
        answered one yet (still retried)."""
        self._lock = threading.Condition()
        self._goals: dict[GoalId, _Goal] = {}  # every goal the robot may still be driving
        self._current: _Goal | None = None
        self._cancels: dict[GoalId, float] = {}  # goals to cancel → when the cancel was asked for
        self._answered: collections.OrderedDict[GoalId, None] = collections.OrderedDict()  # never cancelled again
        self._told: set[GoalId] = set()  # on_stop(…, False) said already
        self._ended: list[GoalId] = []  # for the journal, written by the canceller (never on Zenoh's thread)
        self._offline: str | None = None
        self._server_gone: str | None = None
        self._servers: set[str] = set()  # the bridge's tokens of the action server, while it serves it
        self._silent = False  # the last cancel attempt went unanswered: the robot's next report retries at once
        self._heard_at = -math.inf  # the robot's last answer or report (presence where no token is declared)
        self._closed = False
        self._abandoned = False
        self._finished = False
        self._warned: dict[GoalId, float] = {}
        self._generation, self._pause = 0, cancel_every
        self._threads: list[threading.Thread] = []
        self._microphone: Any = None  # the subscriber of listen(), while it listens
        self.speaking_until = -math.inf
        """Until when (``time.monotonic``) the robot is, at a guess, still saying what it was last sent (:meth:`say`:
        :func:`speech_seconds`): its microphone hears its own voice until then."""
        self.link = link = RosLink(config)
        self._speech = session.declare_publisher(link.key(SPEECH))
        self._tracked = session.declare_publisher(link.key(FACES_TRACKED))
        self._goal_route = session.declare_querier(link.key(SEND_GOAL))  # whether anything serves send_goal
        self._subscribers = [
            session.declare_subscriber(link.key(FEEDBACK), self._on_feedback),
            session.declare_subscriber(link.key(STATUS), self._on_status),
        ]
        if link.rmw is None:  # the bridge's own announcement of the action server
            watch = session.liveliness().declare_subscriber(
                action_server_token(config), self._on_server_token, history=True
            )
            self._subscribers.append(watch)
        self._tokens = link.declare_node(
            session,
            publishers=[SPEECH, FACES_TRACKED],
            subscribers=[FEEDBACK, STATUS],
            clients=[SEND_GOAL, GET_RESULT, CANCEL_GOAL],
        )
        self._canceller = self._thread(self._cancel_loop, "bus-canceller")

    def _thread(self, target: Callable[..., None], name: str, *args: Any) -> threading.Thread:
        """A thread of this navigator: :meth:`join` waits for it (none may be in a Zenoh call at the process's end)."""
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        with self._lock:
            self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        thread.start()
        return thread

    # -- requests --------------------------------------------------------------------------------------------

    def _query(
        self,
        key: str,
        payload: bytes,
        timeout: float,
        interrupted: Callable[[], bool] | None = None,
        poll: float = 0.02,
    ) -> tuple[bytes | None, str, bool]:
        """One Zenoh query: (the reply's bytes or ``None``, why not, whether anything received the query).

        ``interrupted``: polled while waiting, soon at first and then every ``poll`` seconds (an answer is not held
        up, a long wait costs little); when it turns true, the wait ends (``None``, "interrupted").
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
            pause = 0.0002
            while True:
                if interrupted is None:
                    reply = replies.recv()
                else:
                    reply = replies.try_recv()
                    if reply is None:
                        if interrupted():
                            return None, "interrupted", True
                        time.sleep(pause)
                        pause = min(poll, pause * 2)
                        continue
                if reply.ok is not None:
                    self._heard()
                    return reply.ok.payload.to_bytes(), "", True
                why = reply.err.payload.to_string()[:200]
                return None, "no answer in time" if why.lower() == "timeout" else f"the robot answered {why!r}", True
        except zenoh.ZError:  # the query ended without a reply (or the session is closed)
            if self.session.is_closed():
                return None, "the bus is closed", True
        return None, f"nothing on the bus answers {self.link.key(key)!r}", False

    def _routed(self) -> bool:
        """Whether anything on the bus serves send_goal now (a goal sent while nothing does cannot be anywhere)."""
        try:
            return bool(self._goal_route.matching_status.matching)
        except Exception:  # the session closing: assume the worst (the goal may be out there)
            return True

    def _refusal(self) -> str | None:
        """Why no goal may be sent now (under the lock), or ``None``."""
        if self._closed:
            return "the navigator is closed"
        return self._offline or self._server_gone or (self.guard() if self.guard is not None else None)

    def _refused(self) -> str | None:
        with self._lock:
            return self._refusal()

    def _halted(self) -> bool:
        """Whether a goal's send stops waiting for its answer: a guard's refusal (a stop, the lease) or the robot
        gone. Not a close: the answer says whether the goal is there to cancel."""
        with self._lock:
            guarded = self.guard() if self.guard is not None else None
            return (self._offline or self._server_gone or guarded) is not None

    def submit(self, goal: Pose) -> bool:
        """Send ``goal``; True once the robot accepts it. False with ``last_error`` if it refuses or is silent."""
        task = self._register(goal)
        if task is None:
            return False
        request = messages.send_goal_request(task.id, goal, messages.Stamp.now(), self.frame_id)
        answer, why, delivered, halted = self._send(request)
        try:
            accepted = messages.read_send_goal_response(answer)[0] if answer is not None else None
        except ValueError as exc:
            accepted, why = None, f"a malformed answer ({exc})"
        with self._lock:
            if accepted is None or (accepted and self._closed):
                self._unanswered(task, why, delivered, closed=bool(accepted))
                if halted:  # not the robot's silence: the wait was cut short (a stop, the lease, the robot gone)
                    self.last_error = why
                return False
            if not accepted:
                self._forget(task)
                self._current, self.last_error = None, "the robot rejected the goal"
                return False
            # An rclcpp server answers before it registers the goal: "unknown goal" is no proof for a moment.
            task.phase, task.heard = "active", time.monotonic()
            task.unproven_until = task.heard + self.answer_timeout
            self._lock.notify_all()
        self._thread(self._await_result, "bus-result", task)
        return True

    def _register(self, goal: Pose) -> _Goal | None:
        """A new goal, written to the journal before anything is sent; ``None`` (with ``last_error``) if refused."""
        with self._lock:
            refusal = self._refusal()
            if refusal is not None:
                self._current, self.last_error, self.lost = None, refusal, True
                return None
        goal_id = messages.new_goal_id()
        if self.journal is not None:
            try:
                self.journal.sent(goal_id)
            except Exception as exc:  # never sent unless written down: a later session could not cancel it
                with self._lock:
                    self._current, self.lost = None, False
                    self.last_error = f"the goal was not sent: it could not be recorded ({exc})"
                return None
        with self._lock:
            refusal = self._refusal()  # asked again: the journal may have taken a while
            if refusal is not None:
                self._current, self.last_error, self.lost = None, refusal, True
                self._ended.append(goal_id)
                self._kick()
                return None
            task = _Goal(goal_id, goal, time.monotonic())
            self._goals[task.id], self._current, self.last_error, self.lost = task, task, "", False
            return task

    def _send(self, request: bytes) -> tuple[bytes | None, str, bool, bool]:
        """Send a goal's request: (the answer or ``None``, why not, whether it may have reached the robot, whether a
        refusal cut it short). Re-sent only while nothing received it (the link may still be coming up): never as
        a new goal."""
        deadline = time.monotonic() + self.answer_timeout
        delivered = False
        while True:
            delivered = delivered or self._routed()
            # The wait itself ends on a refusal (a stop, the lease, the robot gone): a stop never waits on a robot
            # that does not answer.
            answer, why, reached = self._query(SEND_GOAL, request, max(0.05, deadline - time.monotonic()), self._halted)
            if why == "interrupted":
                return None, self._refused() or why, delivered or self._routed(), True
            delivered = delivered or reached or self._routed()
            if reached or time.monotonic() >= deadline:
                break
            time.sleep(0.05)
            refusal = self._refused()  # the lease, a stop, the robot gone: asked again before each re-send
            if refusal is not None:
                return answer, refusal, delivered, True
        if not reached and why.startswith("nothing on the bus"):
            why = f"nothing on the bus answered {self.link.key(SEND_GOAL)!r} within {self.answer_timeout:g} s"
        return answer, why, delivered, False

    def _unanswered(self, task: _Goal, why: str, delivered: bool, closed: bool) -> None:
        """A goal sent without an answer (under the lock). Unless nothing on the bus served send_goal while it was
        sent, it may have reached the robot all the same (a link that dropped before the reply, a garbled reply, a
        late one): it is cancelled until the robot says it has not got it."""
        self.last_error, self.lost = f"the robot did not answer the goal: {why}", True
        if closed:
            self.last_error = "the navigator was closed while the goal was sent"
        if not delivered:
            self._forget(task)
            self._current = None
            return
        task.phase, task.abandoned = "active", "the navigator was closed" if closed else why
        task.unproven_until = time.monotonic() + self.answer_timeout
        self._cancel(task.id)

    def _await_result(self, task: _Goal) -> None:
        request = messages.get_result_request(task.id)

        def over() -> bool:  # no result to wait for any more (an ended goal's reason may still be on its way)
            with self._lock:
                late = task.phase == "ended" and time.monotonic() - task.ended_at > DETAILS_GRACE
                return task.detailed or self._finished or late or (task.phase == "ended" and task.result is None)

        while not over():
            # Held open for result_timeout: asked again only when it ended without an answer (see RESULT_TIMEOUT).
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
            time.sleep(0.2)  # the query ended unanswered (the link dropped, or it ran its time) or came too early

    # -- what the robot reports ------------------------------------------------------------------------------

    def _heard(self) -> None:
        """The robot answered or reported: it is there (presence where no token is declared). After a cancel that
        went unanswered, the cancels are retried now, not at the next (backed-off) attempt."""
        with self._lock:
            self._heard_at = time.monotonic()
            if self._silent and self._cancels:
                self._silent = False
                self._kick()

    def _on_feedback(self, sample: Any) -> None:
        try:
            goal_id, feedback = messages.read_feedback_message(sample.payload.to_bytes())
        except ValueError as exc:
            log.warning("ignored a malformed feedback message: %s", exc)
            return
        self._heard()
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
        self._heard()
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
        if task.phase == "ended":
            return
        task.phase = "ended"
        self._goals.pop(task.id, None)
        self._settled(task.id)

    def _settled(self, goal_id: GoalId) -> None:
        """The goal runs no more, or its cancel was answered (under the lock): never cancelled again."""
        self._cancels.pop(goal_id, None)
        self._warned.pop(goal_id, None)
        self._answered[goal_id] = None
        while len(self._answered) > ANSWERED_KEPT:
            self._answered.popitem(last=False)
        if self.journal is not None:
            self._ended.append(goal_id)
            self._kick()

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
                if task.stop:  # it answered the cancel: it is not cancelled twice
                    task.abandoned = (
                        f"the robot answered the cancel, then reported nothing for {self.answer_timeout:g} s"
                    )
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
        """Stop the running goal: the robot is asked until it answers (returns at once; asking again once it has
        answered sends nothing)."""
        with self._lock:
            task = self._current
            if task is not None and task.phase != "ended":
                self._cancel(task.id)

    def cancel_goals(self, goal_ids: Iterable[GoalId]) -> None:
        """Cancel these goals (sent earlier, by this navigator or another: a journal's), each until the robot
        answers; never anything else (a robot may serve other clients too). Returns at once."""
        with self._lock:
            for goal_id in goal_ids:
                self._cancel(goal_id)

    def _cancel(self, goal_id: GoalId) -> None:
        """Ask for the goal's cancel (under the lock), unless the robot has answered it, or reported its end."""
        if goal_id in self._answered or self._abandoned:
            return
        self._cancels.setdefault(goal_id, time.monotonic())
        self._kick()

    def _kick(self) -> None:
        """Something new to do (under the lock): the canceller goes now, not at its next retry."""
        self._generation += 1
        self._lock.notify_all()

    def unstopped(self) -> list[str]:
        """The goals (hex ids) the robot may still be driving whose cancel it has not answered."""
        with self._lock:
            return [goal_id.hex() for goal_id in self._cancels]

    def wait_stopped(self, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds for the robot to answer every cancel; whether it has."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while self._cancels and time.monotonic() < deadline:
                self._lock.wait(max(0.0, deadline - time.monotonic()))
            return not self._cancels

    def present(self) -> bool | None:
        """Whether the robot's action server is on the bus: from the bridge's token where one was seen, else from
        its answers and reports (heard within ``answer_timeout``); ``None`` while neither has said anything."""
        with self._lock:
            if self._servers or self._server_gone:
                return bool(self._servers)
            if self._heard_at == -math.inf:
                return None
            return time.monotonic() - self._heard_at <= self.answer_timeout

    # -- the canceller ---------------------------------------------------------------------------------------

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
        """Wait for something to do, then ask the robot once for each cancel; False when nothing is left after close."""
        with self._lock:
            while not self._cancels and not self._ended and not self._closed:
                self._lock.wait()
            ended, self._ended = self._ended, []
            if self._closed and not self._cancels and not ended:
                return False
            # A goal still being sent is cancelled once its send_goal has ended (answered or not): a cancel that
            # overtook the goal would be answered "unknown goal" and the goal then driven.
            wanted = [(g, t) for g, t in self._cancels.items() if self._goals.get(g, _SENT).phase != "sending"]
        self._write_ended(ended)
        if self.session.is_closed():
            self._give_up("the bus closed")
            return False
        answered = [self._cancel_once(goal_id, asked, min(self.answer_timeout, 1.0)) for goal_id, asked in wanted]
        # Quick retries while the robot answers (or a goal is still on its way), slower while it does not; reports
        # arriving meanwhile do not hasten them (a robot back after a silence does), only something new to do.
        self._pause = self.cancel_every if all(answered) else min(1.0, pause * 1.5)
        with self._lock:
            self._silent = not all(answered)
            generation, until = self._generation, time.monotonic() + self._pause
            while self._cancels and self._generation == generation and time.monotonic() < until:
                self._lock.wait(until - time.monotonic())
        return True

    def _write_ended(self, ended: list[GoalId]) -> None:
        if ended and self.journal is not None:
            try:
                self.journal.ended(ended)
            except Exception as exc:  # only a later session's courtesy cancel depends on it: logged, not retried
                log.warning("could not note that %d goal(s) ended: %s", len(ended), exc)

    def _cancel_once(self, goal_id: GoalId, asked: float, timeout: float) -> bool:
        """One cancel request; True when the robot answered (whatever it said)."""
        answer, why, _ = self._query(CANCEL_GOAL, messages.cancel_request(goal_id), timeout)
        code = None
        if answer is not None:
            try:
                code = messages.read_cancel_response(answer)[0]
            except ValueError as exc:
                why = f"a malformed answer ({exc})"
        what = f"goal {goal_id.hex()[:8]}"
        if code is None or code is CancelCode.REJECTED:
            self._not_answered(goal_id, what, why if code is None else "the robot rejected it")
            return code is not None
        with self._lock:
            task = self._goals.get(goal_id)
            if code is CancelCode.UNKNOWN_GOAL_ID and task is not None and time.monotonic() < task.unproven_until:
                return True  # the goal may still be on its way: asked again
            if goal_id in self._cancels:  # not when its status said it ended first: then the answer only confirms
                self._answer(goal_id, task, code)
            self.stops.append(time.monotonic() - asked)
            del self.stops[:-1000]
        log.info("cancel of %s answered (%s)", what, code.name)
        self._tell(what, True)
        return True

    def _answer(self, goal_id: GoalId, task: _Goal | None, code: CancelCode) -> None:
        """The robot answered the cancel (under the lock). Acknowledged (canceling) or ending anyway (Nav2's
        ERROR_GOAL_TERMINATED: a goal that succeeds, aborts or is canceled as the cancel comes): its result follows
        and is waited for, the cancel is never sent again. An unknown goal (proven): the robot has it no more."""
        self._settled(goal_id)
        if task is not None:
            task.heard = time.monotonic()
            if code is CancelCode.UNKNOWN_GOAL_ID:
                self._end(task, task.result or Result(GoalStatus.UNKNOWN))
            else:
                task.stop = "canceling" if code is CancelCode.NONE else "ending"
        self._lock.notify_all()

    def _not_answered(self, goal_id: GoalId, what: str, why: str) -> None:
        """A cancel the robot did not answer (or refused): asked again, unless the goal ended meanwhile or the bus
        closed (then nothing is said of retrying)."""
        with self._lock:
            pending = goal_id in self._cancels and not self._abandoned
            first = pending and goal_id not in self._told
            if first:
                self._told.add(goal_id)
        if not pending or why == "the bus is closed":
            return
        self._warn(goal_id, f"cancel of {what} not answered ({why}); still cancelling")
        if first:
            self._tell(what, False)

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
            retries.warning(message)

    def _give_up(self, why: str) -> list[str]:
        """Cancel no more (the bus closed, or :meth:`abandon`): each goal left unanswered is logged as an error."""
        with self._lock:
            pending = list(self._cancels)
            self._cancels.clear()
            self._abandoned = True
            self._lock.notify_all()
        for goal_id in pending:
            log.error(
                "could not stop the robot: its goal %s was never acknowledged as cancelled (%s)", goal_id.hex(), why
            )
            self._tell(f"goal {goal_id.hex()[:8]}", False)
        return [goal_id.hex() for goal_id in pending]

    # -- the robot's presence --------------------------------------------------------------------------------

    def _on_server_token(self, sample: Any) -> None:
        """The bridge announced the action server, or withdrew it (its liveliness token; Zenoh's thread)."""
        import zenoh

        key = str(sample.key_expr)
        with self._lock:
            had = bool(self._servers)
            if sample.kind == zenoh.SampleKind.DELETE:
                self._servers.discard(key)
            else:
                self._servers.add(key)
            if had and not self._servers:
                self._server_gone = "the robot's action server left the bus (its bridge's liveliness token is gone)"
                self._drop_current(self._server_gone)
            elif self._servers and not had:
                self._server_gone = None
                self._kick()  # back: whatever is to cancel goes now
        log.info("the robot's action server is %s", "on the bus" if self._servers else "gone")

    def _drop_current(self, reason: str) -> None:
        """The robot is gone (under the lock): a running task fails now; what it may still drive is cancelled as
        soon as it answers again."""
        task = self._current
        stopping = task is not None and (task.id in self._cancels or bool(task.stop))  # its end is what counts
        if task is not None and task.phase != "ended" and task.result is None and not stopping:
            task.abandoned, self.last_error, self.lost = reason, reason, True
            self._cancel(task.id)
        self._lock.notify_all()

    def offline(self, reason: str = "the robot went offline") -> None:
        """The robot is gone (its liveliness token disappeared): a running task fails now, and no goal is sent
        until :meth:`online`. Whatever it may still drive is cancelled as soon as it answers again (the cancels
        are retried through its absence)."""
        with self._lock:
            self._offline = reason
            self._drop_current(reason)

    def online(self) -> None:
        """The robot is back: its old goals are cancelled now (not resumed), and goals may be sent again."""
        with self._lock:
            self._offline = None
            self._kick()

    def close(self, wait: float | None = None) -> None:
        """No more goals; cancel every goal the robot may still drive, waiting up to ``wait`` seconds (by default
        the answer timeout) for the robot to answer. What it has not answered by then is still retried in the
        background (``on_stop(what, False)`` says so, once; with ``wait=0`` the canceller does, when a first attempt
        goes unanswered), until it is, :meth:`abandon` or the Zenoh session's end; the publishers and subscribers go
        when nothing is left to stop."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            microphone, self._microphone = self._microphone, None  # nobody is left to hear (listen() now refuses)
        if microphone is not None:
            with contextlib.suppress(Exception):
                microphone.undeclare()
        with self._lock:
            for goal_id, task in self._goals.items():
                if task.result is None:
                    self._cancel(goal_id)
            self._lock.notify_all()
            deadline = time.monotonic() + (self.answer_timeout if wait is None else wait)
            if wait == 0:  # nothing to say yet: the canceller tells of a first cancel the robot does not answer
                return
            while self._cancels and time.monotonic() < deadline:
                self._lock.wait(max(0.0, deadline - time.monotonic()))
            pending = [(goal_id, goal_id not in self._told) for goal_id in self._cancels]
            self._told.update(self._cancels)
        for goal_id, untold in pending:
            log.warning("goal %s: the robot has not acknowledged its cancel yet; still trying", goal_id.hex())
            if untold:
                self._tell(f"goal {goal_id.hex()[:8]}", False)

    def abandon(self, why: str) -> list[str]:
        """Stop cancelling, and close: what the robot has not answered is left running (each logged as an error,
        ``on_stop(what, False)``); the goals left (hex ids). For a user who chose to leave it (a second Ctrl-C) or
        a process that must end now."""
        left = self._give_up(why)
        self.close(wait=0.0)
        return left

    def join(self, timeout: float = 5.0) -> bool:
        """Wait up to ``timeout`` seconds for this navigator's threads to end (after :meth:`close`, once nothing is
        left to cancel, or after :meth:`abandon`); whether they have. Before the Zenoh session closes and the
        process exits: none of them must be inside a Zenoh call then."""
        deadline = time.monotonic() + timeout
        with self._lock:
            threads = list(self._threads)
        for thread in threads:
            thread.join(max(0.0, deadline - time.monotonic()))
        return not any(thread.is_alive() for thread in threads)

    def _finish(self) -> None:
        """Undeclare the publishers, subscribers and tokens (once; when nothing is left to stop)."""
        with self._lock:
            if self._finished:
                return
            self._finished = True
            self._lock.notify_all()
        for entity in (*self._tokens, *self._subscribers, self._goal_route, self._speech, self._tracked):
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
