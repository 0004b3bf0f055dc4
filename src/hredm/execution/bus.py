"""The robot bus: Zenoh sessions carrying ROS 2 messages (CDR), so decision side and robot can live apart.

Keys (each under an optional ``prefix``, to namespace several robots):

=================================  ===================================  ====================================
key                                message                              direction
=================================  ===================================  ====================================
``goal_pose``                      ``geometry_msgs/msg/PoseStamped``    decision → robot (what Nav2 reads
                                                                        through zenoh-bridge-ros2dds)
``hredm/robot/cancel``             ``std_msgs/msg/Header`` (goal stamp) decision → robot
``hredm/robot/status``             ``hredm_msgs/msg/TaskStatus``        robot → decision
``hredm/speech``                   ``std_msgs/msg/String``              decision → robot (spoken prompts)
``humans/faces/<id>/expression``   ``hri_msgs/msg/Expression``          decision → robot (ROS4HRI)
=================================  ===================================  ====================================

By default a session is a peer on loopback: multicast scouting off, listening (if at all) on 127.0.0.1 only.
Endpoints are configurable to join a router network: ``hredm bus router`` runs a Zenoh router, and robots and
services connect to it as clients. A named robot lives under ``hredm/robots/<name>/`` (its keys as above, so the
ROS 2 bridge maps the prefix to a namespace) and holds the liveliness token ``hredm/robots/<name>/alive`` while
it runs; :class:`RobotDirectory` lists the live ones and tells the moment a token disappears.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import queue
import re
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hredm.errors import BusError, ConfigError
from hredm.execution import messages
from hredm.execution.house import House, Pose
from hredm.execution.robot import SimulatedRobot
from hredm.execution.speech import Speaker
from hredm.execution.tasks import Feedback, TaskResult

log = logging.getLogger("hredm.bus")
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
GOAL, CANCEL, STATUS, SPEECH = "goal_pose", "hredm/robot/cancel", "hredm/robot/status", "hredm/speech"
_DONE = {"succeeded": TaskResult.SUCCEEDED, "failed": TaskResult.FAILED, "canceled": TaskResult.CANCELED}
ROBOTS, ALIVE = "hredm/robots", "alive"
ROBOT_NAME = re.compile(r"[A-Za-z0-9_-]{1,40}")
PREFIX = re.compile(r"[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*")
MAX_ROBOTS = 1000  # robots a directory keeps track of
SEEN_GOALS = 256  # goal stamps a robot remembers (to ignore a client's repeats), the oldest forgotten first
KNOWN_FACES = 64  # faces whose last expression a robot keeps


def robot_prefix(name: str) -> str:
    """The key prefix of the robot ``name`` on a router network (``hredm/robots/<name>``).

    Raises:
        ConfigError: If the name is not 1-40 letters, digits, ``_`` or ``-`` (it becomes part of keys).
    """
    if not ROBOT_NAME.fullmatch(name):
        raise ConfigError(f"robot name {name!r}: expected 1-40 letters, digits, _ or -")
    return f"{ROBOTS}/{name}"


@dataclass(frozen=True)
class BusConfig:
    """Attributes:
    listen: Endpoints this session listens on (``tcp/127.0.0.1:7447``).
    connect: Endpoints it connects to (a robot, or a Zenoh router).
    mode: ``peer``, ``client`` (talks only through a router) or ``router``.
    prefix: Put before every key (``robot1`` gives ``robot1/goal_pose``).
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

    def __post_init__(self) -> None:
        if self.prefix and not PREFIX.fullmatch(self.prefix.strip("/")):
            raise ConfigError(
                f"key prefix {self.prefix!r}: expected words of letters, digits, _ or - between slashes "
                "(no wildcards, no empty parts)"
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
        session.close()


class RobotServer:
    """A simulated robot behind the bus: takes goals, reports status, speaks prompts.

    Args:
        session: An open Zenoh session.
        config: Keys and prefix.
        house: Where the robot lives; it starts at ``home``.
        speaker: Speaks what arrives on ``hredm/speech``.
        speedup: Simulated seconds per real second.
        report_every: Real seconds between feedback reports while a task runs.
    """

    def __init__(
        self,
        session: Any,
        config: BusConfig,
        house: House,
        speaker: Speaker,
        speedup: float = 10.0,
        report_every: float = 0.1,
    ) -> None:
        self.session, self.config, self.house, self.speaker = session, config, house, speaker
        start = house.places["home"].pose if "home" in house.places else next(iter(house.places.values())).pose
        self.robot = SimulatedRobot(house.map, start)
        self.speedup, self.report_every = speedup, report_every
        self.expressions: collections.OrderedDict[str, tuple[str, float]] = collections.OrderedDict()
        self._inbox: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self._task: messages.Stamp | None = None
        self._seen: collections.OrderedDict[messages.Stamp, None] = collections.OrderedDict()
        self._status = session.declare_publisher(config.key(STATUS))
        self._subscribers = [
            session.declare_subscriber(config.key(name), self._receiver(name)) for name in (GOAL, CANCEL, SPEECH)
        ]
        self._subscribers.append(
            session.declare_subscriber(config.key("humans/faces/*/expression"), self._receiver("expression"))
        )
        if config.prefix.strip("/").startswith(ROBOTS + "/"):  # a named robot: its name must be its own
            holders = [r for r in session.liveliness().get(config.key(ALIVE), timeout=0.5) if r.ok is not None]
            if holders:
                for entity in (*self._subscribers, self._status):
                    entity.undeclare()
                raise BusError(f"a robot named {config.prefix.strip('/').rsplit('/', 1)[-1]!r} is already on the bus")
        self._token = session.liveliness().declare_token(config.key(ALIVE))  # "this robot runs", while it does

    def close(self) -> None:
        """Withdraw the robot from the bus: its token (it is offline at once), subscribers and publisher."""
        for entity in (self._token, *self._subscribers, self._status):
            with contextlib.suppress(Exception):
                entity.undeclare()

    def _receiver(self, name: str) -> Any:
        def receive(sample: Any) -> None:
            self._inbox.put((name if name != "expression" else str(sample.key_expr), sample.payload.to_bytes()))

        return receive

    def serve(self, stop: threading.Event, tick: float = 0.05) -> None:
        """Handle messages and run the simulation until ``stop`` is set."""
        last_report = 0.0
        while not stop.is_set():
            began = time.monotonic()
            while not self._inbox.empty():
                self._handle(*self._inbox.get())
            if self._task is not None:
                for _ in range(max(1, round(self.speedup * tick / self.robot.config.dt))):
                    self.robot.step()
                if self.robot.is_complete():
                    self._report(self.robot.result().value, self.robot.last_error)
                    self._task = None
                elif began - last_report >= self.report_every:
                    self._report("running")
                    last_report = began
            stop.wait(max(0.0, tick - (time.monotonic() - began)))

    def _handle(self, name: str, data: bytes) -> None:
        try:
            if name == GOAL:
                pose, stamp, _ = messages.read_pose_stamped(data)
                if stamp in self._seen:  # a client repeats a goal until it hears from us
                    return
                self._seen[stamp] = None
                while len(self._seen) > SEEN_GOALS:
                    self._seen.popitem(last=False)
                if self._task is not None:
                    self.robot.cancel()
                    self._report("canceled", "replaced by a new goal")
                self._task = stamp
                if self.robot.submit(pose):
                    log.info("goal (%.2f, %.2f) accepted", pose.x, pose.y)
                    self._report("accepted")
                else:
                    self._report("failed", self.robot.last_error)
                    self._task = None
            elif name == CANCEL:
                if self._task is not None and messages.read_cancel(data) in (self._task, messages.ANY_TASK):
                    self.robot.cancel()
                    self._report("canceled")
                    self._task = None
            elif name == SPEECH:
                self.speaker.speak(messages.read_string(data))
            else:
                face = name.rsplit("/", 2)[-2]
                self.expressions[face] = messages.read_expression(data)
                self.expressions.move_to_end(face)
                while len(self.expressions) > KNOWN_FACES:
                    self.expressions.popitem(last=False)
        except ValueError as exc:
            log.warning("ignored a malformed message on %s: %s", name, exc)

    def _report(self, status: str, error: str = "") -> None:
        if self._task is None:
            return
        feedback = self.robot.feedback()
        remaining = feedback.distance_remaining if feedback else 0.0
        elapsed = feedback.elapsed if feedback else 0.0
        report = messages.TaskStatus(self._task, status, self.robot.pose, remaining, elapsed, error)
        self._status.put(report.encode())


class BusNavigator:
    """A :class:`~hredm.execution.tasks.Navigator` for a robot across the bus (the simulated one, or Nav2).

    Args:
        session: An open Zenoh session.
        config: Keys and prefix.
        answer_timeout: Seconds to wait for the robot to answer a goal, and between its reports while it works.
        frame_id: The frame of goals.
    """

    def __init__(self, session: Any, config: BusConfig, answer_timeout: float = 5.0, frame_id: str = "map") -> None:
        self.session, self.config, self.answer_timeout, self.frame_id = session, config, answer_timeout, frame_id
        self.last_error = ""
        self.lost = False
        """True when the last goal ended because the robot did not answer (not because it reported a failure)."""
        self.pose: Pose | None = None
        self.odometer = 0.0
        self._lock = threading.Condition()
        self._task: messages.Stamp | None = None
        self._last: messages.TaskStatus | None = None
        self._heard = 0.0
        self._offline: str | None = None
        self.guard: Callable[[], str | None] | None = None
        """Asked before every goal is sent: a reason not to send it (``None``: send). A session's lease, say."""
        self._goal = session.declare_publisher(config.key(GOAL))
        self._cancel = session.declare_publisher(config.key(CANCEL))
        self._speech = session.declare_publisher(config.key(SPEECH))
        self._subscriber = session.declare_subscriber(config.key(STATUS), self._on_status)

    def _on_status(self, sample: Any) -> None:
        try:
            status = messages.TaskStatus.decode(sample.payload.to_bytes())
        except ValueError as exc:
            log.warning("ignored a malformed status: %s", exc)
            return
        with self._lock:
            if status.stamp != self._task or (self._last is not None and self._last.status in _DONE):
                return  # another task's, or a task already over here (failed when the robot went offline)
            if self.pose is not None:
                self.odometer += self.pose.distance(status.pose)
            self._last, self.pose, self._heard = status, status.pose, time.monotonic()
            self._lock.notify_all()

    def submit(self, goal: Pose) -> bool:
        """Send ``goal``; True once the robot accepts it. False with ``last_error`` if it refuses or is silent."""
        stamp = messages.Stamp.now()
        data = messages.pose_stamped(goal, stamp, self.frame_id)
        deadline = time.monotonic() + self.answer_timeout
        with self._lock:
            refusal = self._offline or (self.guard() if self.guard is not None else None)
            if refusal is not None:
                self._task, self._last, self.last_error, self.lost = None, None, refusal, True
                return False
            self._task, self._last, self.last_error, self.lost = stamp, None, "", False
            # Repeat the goal until the robot answers: the first put can leave before the link is up.
            while self._last is None and self._offline is None and time.monotonic() < deadline:
                self._goal.put(data)
                self._lock.wait(min(0.25, max(0.0, deadline - time.monotonic())))
            if self._last is None:
                self.last_error = self._offline or (
                    f"no robot answered on {self.config.key(GOAL)!r} within {self.answer_timeout:g} s"
                )
                self._task, self.lost = None, True
                return False
            if self._last.status == "failed":
                self.last_error = self._last.error
                return False
            return True

    def is_complete(self) -> bool:
        with self._lock:
            if self._task is None or self._last is None:
                return True
            if self._last.status in _DONE:
                return True
            if time.monotonic() - self._heard > self.answer_timeout:
                self.last_error = f"the robot stopped answering for {self.answer_timeout:g} s"
                self._last = messages.TaskStatus(self._task, "failed", self._last.pose, error=self.last_error)
                self.lost = True
                return True
            return False

    def wait(self, timeout: float) -> None:
        """Sleep until the robot reports or ``timeout`` seconds pass."""
        with self._lock:
            self._lock.wait(timeout)

    def feedback(self) -> Feedback | None:
        with self._lock:
            if self._last is None:
                return None
            return Feedback(self._last.pose, self._last.distance_remaining, self._last.elapsed)

    def cancel(self) -> None:
        with self._lock:
            if self._task is not None and not (self._last and self._last.status in _DONE):
                self._cancel.put(messages.cancel(self._task))

    def result(self) -> TaskResult:
        with self._lock:
            if self._last is None:
                return TaskResult.FAILED if self.last_error else TaskResult.UNKNOWN
            if self._last.status == "failed":
                self.last_error = self._last.error
            return _DONE.get(self._last.status, TaskResult.UNKNOWN)

    def offline(self, reason: str = "the robot went offline") -> None:
        """The robot is gone (its liveliness token disappeared): a running task fails now, and no goal is sent
        until :meth:`online`."""
        with self._lock:
            self._offline = reason
            if self._task is not None and not (self._last and self._last.status in _DONE):
                pose = self._last.pose if self._last is not None else (self.pose or Pose(0.0, 0.0, 0.0))
                self.last_error, self.lost = reason, True
                self._last = messages.TaskStatus(self._task, "failed", pose, error=reason)
            self._lock.notify_all()

    def online(self) -> None:
        """The robot is back: whatever it may still run of a task abandoned while it was away is cancelled."""
        with self._lock:
            self._offline = None
        self.cancel_any()

    def cancel_any(self) -> None:
        """Cancel whatever task the robot runs (a session taking it over clears what an earlier one left)."""
        self._cancel.put(messages.cancel(messages.ANY_TASK))

    def close(self) -> None:
        """Undeclare the publishers and the subscriber (at the end of the session that used them)."""
        for entity in (self._subscriber, self._goal, self._cancel, self._speech):
            with contextlib.suppress(Exception):
                entity.undeclare()

    def say(self, text: str) -> None:
        """Send a spoken prompt to the robot (``hredm/speech``)."""
        self._speech.put(messages.string(text))

    def show_expression(self, face_id: str, name: str, confidence: float) -> None:
        """Publish the user's expression, ROS4HRI style, on ``humans/faces/<id>/expression``."""
        key = self.config.key(f"humans/faces/{face_id}/expression")
        self.session.put(key, messages.expression(name, confidence, messages.Stamp.now(), face_id))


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
