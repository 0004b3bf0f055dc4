"""The robot bus: Zenoh sessions carrying ROS 2 messages (CDR), so decision side and robot can live apart.

A robot is driven through Nav2's own ``NavigateToPose`` action, keyed the way zenoh-bridge-ros2dds maps a ROS 2
action server to Zenoh (each key under the robot's namespace, ``prefix``):

==============================================  ==============================================  ===============
key                                             message (request / reply)                        Zenoh
==============================================  ==============================================  ===============
``navigate_to_pose/_action/send_goal``          ``NavigateToPose_SendGoal`` request / response   query
``navigate_to_pose/_action/get_result``         ``NavigateToPose_GetResult`` request / response  query (long)
``navigate_to_pose/_action/cancel_goal``        ``action_msgs/srv/CancelGoal``                   query
``navigate_to_pose/_action/feedback``           ``NavigateToPose_FeedbackMessage``               robot → hredm
``navigate_to_pose/_action/status``             ``action_msgs/msg/GoalStatusArray``              robot → hredm
``odom``                                        ``nav_msgs/msg/Odometry``                        robot → hredm
``audio``                                       ``audio_common_msgs/msg/AudioData``              robot → hredm
``hredm/speech``                                ``std_msgs/msg/String``                          hredm → robot
``humans/faces/tracked``                        ``hri_msgs/msg/IdsList`` (ROS4HRI)               hredm → robot
``humans/faces/<id>/expression``                ``hri_msgs/msg/Expression`` (ROS4HRI)            hredm → robot
==============================================  ==============================================  ===============

One goal per task, named by a fresh UUID and never resent as a new goal: :class:`BusNavigator` is the action
client, :class:`RobotServer` the simulated robot as a Nav2 action server on the same keys, so the simulated robot
and a real one are interchangeable. **A stop always reaches the robot**: every goal that the robot may still be
driving is remembered until the robot reports it ended, and a cancel is retried until the robot acknowledges it,
through its absences and after the session that sent the goal has ended (only the Zenoh session's end stops it).

By default a session is a peer on loopback: multicast scouting off, listening (if at all) on 127.0.0.1 only.
Endpoints are configurable to join a router network: ``hredm bus router`` runs a Zenoh router, and robots and
services connect to it as clients. A named robot's keys live under its name as ROS namespace (``robot1/...``) and
it holds the liveliness token ``hredm/robots/<name>/alive`` while it runs (``hredm robot announce`` holds it for a
real robot); :class:`RobotDirectory` lists the live ones and tells the moment a token disappears.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import queue
import re
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hredm.errors import BusError, ConfigError
from hredm.execution import messages
from hredm.execution.house import House, Pose
from hredm.execution.messages import CancelCode, GoalId, GoalStatus, NavFeedback, Result
from hredm.execution.robot import SimulatedRobot
from hredm.execution.speech import Speaker
from hredm.execution.tasks import Feedback, TaskResult

log = logging.getLogger("hredm.bus")
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
ACTION = "navigate_to_pose/_action"
SEND_GOAL, GET_RESULT, CANCEL_GOAL = f"{ACTION}/send_goal", f"{ACTION}/get_result", f"{ACTION}/cancel_goal"
FEEDBACK, STATUS = f"{ACTION}/feedback", f"{ACTION}/status"
ODOM, SPEECH, FACES_TRACKED = "odom", "hredm/speech", "humans/faces/tracked"
AUDIO = "audio"
"""The robot's microphone, as audio_common's ``audio_capture`` publishes it (``format:=wave``, 16 kHz, one
channel, ``S16LE``): what a user says to the robot, for the voice consent channel (:meth:`BusNavigator.listen`)."""
EXPRESSION = "humans/faces/{face}/expression"
# Each ROS 2 name's interface type: rmw_zenoh puts it (and its hash) in the key.
TYPES = {
    SEND_GOAL: "nav2_msgs/action/NavigateToPose_SendGoal",
    GET_RESULT: "nav2_msgs/action/NavigateToPose_GetResult",
    CANCEL_GOAL: "action_msgs/srv/CancelGoal",
    FEEDBACK: messages.FEEDBACK_MESSAGE,
    STATUS: messages.STATUS_ARRAY,
    ODOM: "nav_msgs/msg/Odometry",
    AUDIO: messages.AUDIO_DATA,
    SPEECH: messages.STRING,
    FACES_TRACKED: messages.IDS_LIST,
    EXPRESSION: messages.EXPRESSION,
}
ROS_TRANSPORTS = ("bridge", "rmw_zenoh")
ROBOTS, ALIVE = "hredm/robots", "alive"
# ROS 2 name tokens: a letter, then letters, digits and underscores, never two underscores in a row (ROS 2's
# rule); written without look-arounds, so that the API's JSON schema says exactly the same.
TOKEN = r"[A-Za-z](?:_?[A-Za-z0-9])*_?"
ROBOT_NAME = re.compile(rf"(?=.{{1,40}}$){TOKEN}")
PREFIX = re.compile(rf"{TOKEN}(?:/{TOKEN})*")
MAX_ROBOTS = 1000  # robots a directory keeps track of
KEPT_GOALS = 256  # ended goals a robot remembers (for late get_result and cancel requests), the oldest forgotten
KNOWN_FACES = 64  # faces whose last expression a robot keeps
HELD_RESULTS = 16  # get_result queries a robot holds open per goal
# Nav2-style error codes of the simulated robot's aborted goals (in the Jazzy result; Humble's has none).
NO_VALID_PATH, CONTROLLER_FAILED, PREEMPTED = 308, 105, 9000
_COVARIANCE = np.zeros(36)  # unknown
DETAILS_GRACE = 1.0  # seconds an abort's status waits for its reason from get_result


def robot_prefix(name: str) -> str:
    """The ROS namespace, and so the key prefix, of the robot ``name`` on a router network (the name itself).

    Raises:
        ConfigError: If the name is not a ROS 2 name token of at most 40 characters.
    """
    if not ROBOT_NAME.fullmatch(name):
        raise ConfigError(
            f"robot name {name!r}: expected a ROS 2 name of 1-40 characters: a letter, then letters, digits or _ "
            "(no __)"
        )
    return name


def alive_key(name: str) -> str:
    """The liveliness token a named robot holds while it runs."""
    return f"{ROBOTS}/{robot_prefix(name)}/{ALIVE}"


def face_id(track_id: int | str) -> str:
    """A tracked face's ROS4HRI id: a valid ROS name token, stable for the track (``face3``)."""
    return f"face{track_id}"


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


class RosLink:
    """How the ROS 2 names of a robot's namespace become Zenoh keys, and what goes with each message.

    ``bridge`` (zenoh-bridge-ros2dds, the default): the namespace, then the name (``robot1/odom``), plain CDR.
    ``rmw_zenoh`` (a robot on ROS 2's Zenoh middleware, no bridge; see :mod:`hredm.execution.rmw_zenoh`): keys of
    ``<domain>/<namespace>/<name>/<DDS type>/<type hash>``, an attachment (sequence number, time, GID) on every
    put, query and reply, and liveliness tokens so that hredm is seen as a ROS 2 node with its endpoints.
    """

    def __init__(self, config: BusConfig, node_name: str = "hredm") -> None:
        from hredm.execution.rmw_zenoh import RmwZenohTransport

        self.config = config
        self.rmw = (
            RmwZenohTransport(config.domain_id, config.prefix.strip("/"), node_name)
            if config.ros_transport == "rmw_zenoh"
            else None
        )

    def key(self, name: str) -> str:
        """The key of a topic or service of :data:`TYPES` (``name`` relative to the namespace)."""
        if self.rmw is None:
            return self.config.key(name)
        kind = TYPES[name if name in TYPES else EXPRESSION]
        service = "/srv/" in kind or kind.endswith(("_SendGoal", "_GetResult"))
        return self.rmw.service_key(name, kind) if service else self.rmw.topic_key(name, kind)

    def expression_key(self, face: str) -> str:
        """The key of a face's ROS4HRI expression (``face``: a ROS name token, or ``*`` for every face)."""
        if face == "*":
            return self.expression_key("face0").replace("/face0/", "/*/")
        return self.key(EXPRESSION.format(face=face))

    def attachment(self) -> bytes | None:
        return self.rmw.attachment() if self.rmw is not None else None

    def declare_node(self, session: Any, **endpoints: list[str]) -> list[Any]:
        """rmw_zenoh: this node's liveliness tokens (``publishers=[name, …]`` and so on; names of :data:`TYPES`)."""
        if self.rmw is None:
            return []
        specs = {group: [(name, TYPES[name]) for name in names] for group, names in endpoints.items()}
        return self.rmw.declare_node(session, **specs)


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
        session.close()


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


def speech_seconds(text: str) -> float:
    """How long a robot may take to say ``text``, generously: a second to begin and the audio's way back, then
    0.09 s a character (text-to-speech at 160 words a minute takes about 0.07)."""
    return 1.0 + 0.09 * len(text)


def read_odometry(data: bytes) -> tuple[Pose, float]:
    """The pose and forward speed of an ``odom`` message."""
    message = messages.decode(data, "nav_msgs/msg/Odometry")
    return messages.read_pose(message.pose.pose), float(message.twist.twist.linear.x)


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
        id, :func:`face_id`)."""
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


@dataclass
class BusSpeaker:
    """A :class:`~hredm.execution.speech.Speaker` that sends sentences to the robot to say."""

    navigator: BusNavigator
    spoken: list[str] = field(default_factory=list)

    def speak(self, text: str) -> None:
        self.spoken.append(text)
        self.navigator.say(text)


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
