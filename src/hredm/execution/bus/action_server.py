"""The simulated robot on the bus: a Nav2 ``NavigateToPose`` action server, which also speaks and publishes odom."""

from __future__ import annotations

import collections
import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hredm.errors import BusError, ConfigError
from hredm.execution import messages
from hredm.execution.bus.keys import (
    CANCEL_GOAL,
    EXPRESSION,
    FACES_TRACKED,
    FEEDBACK,
    GET_RESULT,
    ODOM,
    SEND_GOAL,
    SPEECH,
    STATUS,
    RosLink,
    action_server_token,
    alive_key,
)
from hredm.execution.bus.session import BusConfig
from hredm.execution.house import House, Pose
from hredm.execution.messages import CancelCode, GoalId, GoalStatus, NavFeedback, Result
from hredm.execution.robot import SimulatedRobot
from hredm.execution.speech import Speaker
from hredm.execution.tasks import TaskResult

log = logging.getLogger("hredm.bus")
KEPT_GOALS = 256  # ended goals a robot remembers (for late get_result and cancel requests), the oldest forgotten
KNOWN_FACES = 64  # faces whose last expression a robot keeps
HELD_RESULTS = 16  # get_result queries a robot holds open per goal
# Nav2-style error codes of the simulated robot's aborted goals (in the Jazzy result; Humble's has none).
NO_VALID_PATH, CONTROLLER_FAILED, PREEMPTED = 308, 105, 9000
_COVARIANCE = np.zeros(36)  # unknown


def _payload(query: Any) -> bytes:
    return query.payload.to_bytes() if query.payload is not None else b""


def _reply(query: Any, data: bytes) -> None:
    """Answer a query; its attachment goes back with the answer (rmw_zenoh: the request's number and GID)."""
    attachment = getattr(query, "attachment", None)
    if attachment is not None:
        query.reply(query.key_expr, data, attachment=attachment)
    else:
        query.reply(query.key_expr, data)


@dataclass
class _ServerGoal:
    id: GoalId
    accepted_at: messages.Stamp
    status: GoalStatus = GoalStatus.EXECUTING
    result: Result | None = None
    waiting: list[Any] = field(default_factory=list)  # get_result queries answered when the goal ends


class RobotServer:
    """The simulated robot as a Nav2 ``NavigateToPose`` action server on the bus; also speaks prompts.

    It behaves as Nav2's ``bt_navigator`` does where hredm can tell: one goal at a time, a new goal pre-empts (aborts)
    the running one, a goal it cannot plan is accepted and then aborted with an error code, a cancel ends the goal
    at once (the robot stands still), get_result is answered when the goal ends. It rejects goals in another frame
    than its map's and goals naming a behavior tree (it has only its default one).

    Args:
        session: An open Zenoh session.
        config: Keys and namespace.
        house: Where the robot lives; it starts at ``home``.
        speaker: Speaks what arrives on ``hredm/speech``.
        speedup: Simulated seconds per real second.
        report_every: Real seconds between feedback messages while a goal runs.
        name: The robot's name on a router network: it holds ``hredm/robots/<name>/alive`` while it runs.
        layout: The NavigateToPose result layout it answers in: ``jazzy`` (error code and message) or ``humble``.
        odom_every: Real seconds between its ``odom`` messages (pose and speed, as a Nav2 robot publishes).
        announce: With the bridge's keys, hold the liveliness token zenoh-bridge-ros2dds declares for the action
            server it serves (:func:`~.keys.action_server_token`), as a robot behind the bridge does.
    """

    def __init__(
        self,
        session: Any,
        config: BusConfig,
        house: House,
        speaker: Speaker,
        speedup: float = 10.0,
        report_every: float = 0.1,
        name: str | None = None,
        layout: str = "jazzy",
        odom_every: float = 0.2,
        announce: bool = True,
    ) -> None:
        if layout not in messages.LAYOUTS:
            raise ConfigError(f"NavigateToPose layout {layout!r}: expected one of {', '.join(messages.LAYOUTS)}")
        self.session, self.config, self.house, self.speaker = session, config, house, speaker
        start = house.places["home"].pose if "home" in house.places else next(iter(house.places.values())).pose
        self.robot = SimulatedRobot(house.map, start)
        self.speedup, self.report_every, self.layout, self.odom_every = speedup, report_every, layout, odom_every
        self.link = link = RosLink(config, "robot")
        self.expressions: collections.OrderedDict[str, tuple[str, float, str]] = collections.OrderedDict()
        self.tracked: list[str] = []
        self.goals: collections.OrderedDict[GoalId, _ServerGoal] = collections.OrderedDict()
        self.active: _ServerGoal | None = None
        self._inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
        self._publishers = {key: session.declare_publisher(link.key(key)) for key in (FEEDBACK, STATUS, ODOM)}
        self._entities: list[Any] = [
            session.declare_queryable(link.key(key), self._receiver(key))
            for key in (SEND_GOAL, CANCEL_GOAL, GET_RESULT)
        ]
        for key in (SPEECH, FACES_TRACKED):
            self._entities.append(session.declare_subscriber(link.key(key), self._sample_receiver(key)))
        self._entities.append(session.declare_subscriber(link.expression_key("*"), self._sample_receiver(EXPRESSION)))
        self._entities.extend(self._publishers.values())
        self._entities.extend(
            link.declare_node(
                session,
                publishers=[FEEDBACK, STATUS, ODOM],
                subscribers=[SPEECH, FACES_TRACKED],
                servers=[SEND_GOAL, CANCEL_GOAL, GET_RESULT],
            )
        )
        if announce and link.rmw is None:
            zid = str(session.zid())
            self._entities.append(session.liveliness().declare_token(action_server_token(config, zid)))
        self._token = None
        if name is not None:  # a named robot: its name must be its own
            holders = [r for r in session.liveliness().get(alive_key(name), timeout=0.5) if r.ok is not None]
            if holders:
                self.close()
                raise BusError(f"a robot named {name!r} is already on the bus")
            self._token = session.liveliness().declare_token(alive_key(name))  # "this robot runs", while it does

    def close(self) -> None:
        """Withdraw the robot from the bus: its token (it is offline at once), queryables, subscribers, publishers."""
        for entity in (self._token, *self._entities):
            if entity is not None:
                with contextlib.suppress(Exception):
                    entity.undeclare()

    def _receiver(self, name: str) -> Callable[[Any], None]:
        def receive(query: Any) -> None:
            self._inbox.put((name, query))

        return receive

    def _sample_receiver(self, name: str) -> Callable[[Any], None]:
        def receive(sample: Any) -> None:
            key = str(sample.key_expr) if name == EXPRESSION else name
            self._inbox.put((key, sample.payload.to_bytes()))

        return receive

    def serve(self, stop: threading.Event, tick: float = 0.05) -> None:
        """Answer requests as they come and run the simulation every ``tick`` seconds until ``stop`` is set."""
        next_step = last_report = last_odom = time.monotonic()
        while not stop.is_set():
            try:
                self._handle(*self._inbox.get(timeout=max(0.0, min(tick, next_step - time.monotonic()))))
                continue
            except queue.Empty:
                pass
            now = time.monotonic()
            if now < next_step:
                continue
            next_step = now + tick
            if self.active is not None:
                for _ in range(max(1, round(self.speedup * tick / self.robot.config.dt))):
                    self.robot.step()
                if self.robot.is_complete():
                    self._end_by_robot(self.active)
                elif now - last_report >= self.report_every:
                    self._feedback(self.active)
                    last_report = now
            if now - last_odom >= self.odom_every:
                self._put(ODOM, self._odometry())
                last_odom = now

    def _handle(self, name: str, item: Any) -> None:
        try:
            if name == SEND_GOAL:
                self._send_goal(item)
            elif name == CANCEL_GOAL:
                self._cancel_goal(item)
            elif name == GET_RESULT:
                self._get_result(item)
            elif name == SPEECH:
                self.speaker.speak(messages.read_string(item))
            elif name == FACES_TRACKED:
                self.tracked = messages.read_ids_list(item)
            else:  # humans/faces/<face>/expression[/<type>/<hash>]
                face = name.split("humans/faces/", 1)[1].split("/", 1)[0]
                self.expressions[face] = messages.read_expression(item)
                self.expressions.move_to_end(face)
                while len(self.expressions) > KNOWN_FACES:
                    self.expressions.popitem(last=False)
        except ValueError as exc:
            log.warning("ignored a malformed message on %s: %s", name, exc)
            if name in (SEND_GOAL, CANCEL_GOAL, GET_RESULT):
                with contextlib.suppress(Exception):
                    item.reply_err(f"malformed request: {exc}".encode())

    def _send_goal(self, query: Any) -> None:
        goal_id, pose, frame = messages.read_send_goal_request(_payload(query))
        tree = messages.decode(_payload(query), messages.SEND_GOAL_REQUEST).goal.behavior_tree
        known = self.goals.get(goal_id)
        if known is not None:  # the same request again: the same answer (a goal id names one goal only)
            _reply(query, messages.send_goal_response(True, known.accepted_at))
            return
        if frame != self.house.frame_id or tree:
            why = f"frame {frame!r}, not {self.house.frame_id!r}" if frame != self.house.frame_id else f"tree {tree!r}"
            log.warning("goal rejected: %s", why)
            _reply(query, messages.send_goal_response(False, messages.ZERO))
            return
        if self.active is not None:  # as bt_navigator: the new goal pre-empts the running one, which is aborted
            self.robot.cancel()
            self._end(self.active, Result(GoalStatus.ABORTED, PREEMPTED, "preempted by a new goal"))
        goal = _ServerGoal(goal_id, messages.Stamp.now())
        self.goals[goal_id] = goal
        while len(self.goals) > KEPT_GOALS:
            old = self.goals.popitem(last=False)[1]
            for waiting in old.waiting:
                _reply(waiting, messages.get_result_response(Result(GoalStatus.UNKNOWN), self.layout))
        _reply(query, messages.send_goal_response(True, goal.accepted_at))
        self.active = goal
        if self.robot.submit(pose):
            log.info("goal (%.2f, %.2f) accepted", pose.x, pose.y)
            self._publish_status()
            self._feedback(goal)
        else:
            self._end(goal, Result(GoalStatus.ABORTED, NO_VALID_PATH, self.robot.last_error))

    def _cancel_goal(self, query: Any) -> None:
        goal_id, before = messages.read_cancel_request(_payload(query))
        # action_msgs' rules: a zero id and a zero stamp cancel every goal; a stamp also cancels every goal
        # accepted at or before it; otherwise the goal of that id.
        running = [g for g in self.goals.values() if g.result is None]
        targets = [g for g in running if g.id == goal_id or (before != messages.ZERO and g.accepted_at <= before)]
        if goal_id == messages.EVERY_GOAL and before == messages.ZERO:
            targets = running
        code = CancelCode.NONE
        if not targets and goal_id != messages.EVERY_GOAL:
            code = CancelCode.GOAL_TERMINATED if goal_id in self.goals else CancelCode.UNKNOWN_GOAL_ID
        canceling = [(g.id, g.accepted_at) for g in targets]
        for goal in targets:
            if goal is self.active:
                self.robot.cancel()
            self._end(goal, Result(GoalStatus.CANCELED))
        _reply(query, messages.cancel_response(code, canceling))
        log.info("cancel: %s, %d goal(s) canceled", code.name, len(canceling))

    def _get_result(self, query: Any) -> None:
        goal = self.goals.get(messages.read_get_result_request(_payload(query)))
        if goal is None:
            _reply(query, messages.get_result_response(Result(GoalStatus.UNKNOWN), self.layout))
        elif goal.result is not None:
            _reply(query, messages.get_result_response(goal.result, self.layout))
        else:
            goal.waiting.append(query)
            del goal.waiting[:-HELD_RESULTS]  # a client renews its query: the oldest have timed out there

    def _end_by_robot(self, goal: _ServerGoal) -> None:
        self._feedback(goal)  # where it ended, before the result
        outcome = self.robot.result()
        if outcome is TaskResult.SUCCEEDED:
            self._end(goal, Result(GoalStatus.SUCCEEDED))
        elif outcome is TaskResult.CANCELED:
            self._end(goal, Result(GoalStatus.CANCELED))
        else:
            error = self.robot.last_error
            code = CONTROLLER_FAILED if error.startswith(("collision", "timeout")) else NO_VALID_PATH
            self._end(goal, Result(GoalStatus.ABORTED, code, error))

    def _end(self, goal: _ServerGoal, result: Result) -> None:
        goal.status, goal.result = result.status, result
        if self.active is goal:
            self.active = None
        for waiting in goal.waiting:
            with contextlib.suppress(Exception):
                _reply(waiting, messages.get_result_response(result, self.layout))
        goal.waiting.clear()
        self._publish_status()
        log.info("goal %s: %s %s", goal.id.hex()[:8], result.status.name.lower(), result.error_msg)

    def _publish_status(self) -> None:
        recent = list(self.goals.values())[-16:]
        self._put(STATUS, messages.status_array([(g.id, g.accepted_at, g.status) for g in recent]))

    def _feedback(self, goal: _ServerGoal) -> None:
        progress = self.robot.feedback()
        if progress is None:
            return
        speed = max(abs(self.robot.speed), 0.1 * self.robot.config.max_speed)
        feedback = NavFeedback(
            progress.pose, progress.elapsed, progress.distance_remaining / speed, 0, progress.distance_remaining
        )
        data = messages.feedback_message(goal.id, feedback, messages.Stamp.now(), self.house.frame_id)
        self._put(FEEDBACK, data)

    def _put(self, key: str, data: bytes) -> None:
        attachment = self.link.attachment()
        if attachment is None:
            self._publishers[key].put(data)
        else:
            self._publishers[key].put(data, attachment=attachment)

    def _odometry(self) -> bytes:
        types = messages.typestore().types
        pose = self.robot.pose
        twist = types["geometry_msgs/msg/Twist"](
            linear=types["geometry_msgs/msg/Vector3"](x=float(self.robot.speed), y=0.0, z=0.0),
            angular=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        )
        message = types["nav_msgs/msg/Odometry"](
            header=messages.header(messages.Stamp.now(), self.house.frame_id),
            child_frame_id="base_link",
            pose=types["geometry_msgs/msg/PoseWithCovariance"](
                pose=messages.pose_message(pose), covariance=_COVARIANCE
            ),
            twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=_COVARIANCE),
        )
        return messages.encode(message)


def read_odometry(data: bytes) -> tuple[Pose, float]:
    """The pose and forward speed of an ``odom`` message."""
    message = messages.decode(data, "nav_msgs/msg/Odometry")
    return messages.read_pose(message.pose.pose), float(message.twist.twist.linear.x)
