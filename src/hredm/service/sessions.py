"""Live sessions and the one manager that starts, finds and ends them. A session itself (its engine's thread, its
camera frames, its user's answers) is ``session.py``; the fan-out of its events, ``events.py``; a fleet's named
robots, ``robot_fleet.py``; they are re-exported here.

Rules the manager keeps (all under one lock):

* a user has at most one live session (also a unique index in the database): starting a second one stops the first;
* at most ``max_sessions`` sessions are live (each has a thread): the next start is a :class:`CapacityError`;
* a session whose loop dies (a storage error, a robot that fails) ends visibly: its watchers get an ``error`` and
  an ``ended`` event, its state says ``failed``, and it is evicted;
* a stopped session is evicted at once, whether the stop came over REST or a WebSocket.
"""

from __future__ import annotations

import logging
import os
import random
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from hredm.catalogs import Catalog, load_catalog
from hredm.decision.personal import PopulationPrior
from hredm.decision.qlearning import get_preset
from hredm.errors import CapacityError, ConfigError, ConflictError, HredmError, NotFoundError
from hredm.execution.bus.camera import CAMERA_TOPIC, check_topic
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.bus.speaker import BusSpeaker
from hredm.execution.house import House
from hredm.execution.speech import LogSpeaker, Speaker
from hredm.interaction.engine import LoopConfig
from hredm.interaction.robots import BusRobot, HouseRobot
from hredm.memory.store import Memory, RobotBusyError
from hredm.perception.pipeline import PerceptionConfig
from hredm.recognition.recognizer import EmotionRecognizer
from hredm.service.events import QUEUE_SIZE, EventHub
from hredm.service.robot_fleet import RobotFleet, RobotGoals
from hredm.service.session import LAPSED, Robot, Session, StudyRun
from hredm.studies.conditions import condition_model
from hredm.studies.store import StudyStore

__all__ = ["LAPSED", "QUEUE_SIZE", "EventHub", "Robot", "RobotFleet", "Session", "SessionManager", "StudyRun"]

log = logging.getLogger(__name__)
LEASE_MARGIN = 0.8  # of the lease after a renewal, this process trusts it holds the session (clocks differ a little)


class SessionManager:
    """Starts, finds and ends the live sessions of one service (see the module's rules).

    Args:
        memory: The service's memory.
        house: The house the simulated robot drives in.
        config: The engine's timeouts.
        speedup: Simulated seconds per real second of the house robot.
        max_sessions: Live sessions at most.
        prior: The population prior of new ``bayes`` users.
        navigator: Builds the bus navigator of a session when a robot is on the bus; ``None``: the house robot.
        recognizer: Builds the emotion recogniser on the first camera session.
        perception: Settings of camera sessions' perception (the face detector among them).
        fleet: Named robots behind a Zenoh router: each session drives one of them, chosen or free.
        robot_microphone: Sessions on a robot hear its own microphone (``Settings.robot_microphone``).
        robot_camera: Camera sessions on a robot may take their frames from its own camera (``Settings.robot_camera``).
        camera_topics: The camera's topic by robot name (``None``: every robot's, else :data:`CAMERA_TOPIC`).
        max_frame_pixels: The largest frame of a robot's camera, in pixels (``Settings.max_frame_pixels``).
    """

    def __init__(
        self,
        memory: Memory,
        house: House,
        config: LoopConfig,
        speedup: float,
        max_sessions: int,
        prior: PopulationPrior | None = None,
        navigator: Callable[[], BusNavigator] | None = None,
        recognizer: Callable[[], EmotionRecognizer] | None = None,
        perception: PerceptionConfig | None = None,
        fleet: RobotFleet | None = None,
        robot_microphone: bool = False,
        robot_camera: bool = False,
        camera_topics: dict[str | None, str] | None = None,
        max_frame_pixels: int | None = None,
    ) -> None:
        self.memory, self.house, self.config, self.speedup = memory, house, config, speedup
        self.robot_microphone = robot_microphone
        self.robot_camera, self.max_frame_pixels = robot_camera, max_frame_pixels
        self.camera_topics = {name: check_topic(topic) for name, topic in (camera_topics or {}).items()}
        self.fleet = fleet
        if fleet is not None:
            fleet.directory.listen(self._robot_changed)
        self.perception = perception
        self.max_sessions, self.prior = max_sessions, prior
        self._navigator, self._make_recognizer = navigator, recognizer or EmotionRecognizer
        self._recognizer: EmotionRecognizer | None = None
        self._sessions: dict[int, Session] = {}
        # Frames perceived at once across all sessions: one per core, so perception threads do not crowd the event
        # loop out of the interpreter (the rest wait their turn; each socket keeps only its latest frame).
        self._perception_slots = threading.Semaphore(max(1, os.cpu_count() or 1))
        self._lock = threading.RLock()  # one start or stop at a time
        self._table = threading.Lock()  # the dict only, never held while waiting (a session's end takes it)
        self._renewer: threading.Thread | None = None
        self._cancelling: list[BusNavigator] = []  # navigators of ended sessions, perhaps still cancelling
        self._closing = threading.Event()
        self._rng = random.Random()
        self.studies = StudyStore(memory)

    def start(
        self,
        user_id: str,
        mode: str,
        catalog: Catalog,
        robot_name: str | None = None,
        camera: str = "browser",
        camera_topic: str | None = None,
    ) -> Session:
        """A new running session for the user (their previous one is stopped first), driving the fleet's robot
        ``robot_name``, or a free one; a camera session takes its frames from the browser, or with ``camera`` =
        ``robot`` from the robot's own camera (on ``camera_topic``, by default the robot's in ``camera_topics``).

        Raises:
            NotFoundError: If there is no such user.
            CapacityError: If ``max_sessions`` sessions are live.
            ConflictError: If the user has not consented to be served; if the robot is offline or driven by
                another session, or no robot is free; if a robot is named and the service drives no named robots.
            ConfigError: If the prior is of another catalog, or a camera topic is malformed.
            ConflictError: If the robot's camera is asked for a simulation session, or when the service takes none
                (``robot_camera`` off) or drives no robot on the bus; if a camera topic is given for the browser's.
        """
        if self.studies.is_participant(user_id):
            raise ConflictError(f"user {user_id} takes part in a study: start their sessions through the study")
        return self._start(user_id, mode, catalog, robot_name, camera=self._camera(mode, camera, camera_topic))

    def camera_topic(self, robot_name: str | None, saved: Mapping[str, str] | None = None) -> str:
        """The topic a camera session on this robot takes unless it asks for another: the one set for the named
        robot over the API (kept in the memory; ``saved``: those already read), else the service's for it
        (``camera_topics``), else :data:`CAMERA_TOPIC`."""
        if robot_name is not None:
            topic = (self.memory.robot_camera_topics() if saved is None else saved).get(robot_name)
            if topic is not None:
                return topic
        return self.camera_topics.get(robot_name) or self.camera_topics.get(None) or CAMERA_TOPIC

    def set_camera_topic(self, robot_name: str, topic: str | None) -> None:
        """Set (``None``: clear) the named robot's camera topic for its later camera sessions (fleet-wide).

        Raises:
            ConflictError: If the service drives no named robots, or takes no robot's camera.
            ConfigError: If the topic is malformed.
            CapacityError: If as many robots as the memory keeps have settings already.
        """
        if self.fleet is None:
            raise ConflictError(
                f"robot {robot_name!r}: this service drives no named robots (start it with --robot-router); "
                "its one robot's camera topic is set with --robot-camera-topic, or per session"
            )
        if not self.robot_camera and topic is not None:
            raise ConflictError("this service takes no robot's camera: start it with --robot-camera")
        self.memory.set_robot_camera_topic(robot_name, None if topic is None else check_topic(topic))

    def _camera(self, mode: str, camera: str, topic: str | None) -> tuple[bool, str | None]:
        """Whether a session takes the robot's camera, and the topic asked for (checked)."""
        if camera not in ("browser", "robot"):
            raise ConfigError(f"camera {camera!r}: expected browser or robot")
        # Valid fields that do not go together: a conflict, as a named robot of a service without a fleet is (the
        # schema cannot say it, and a 422 is for what the schema refuses).
        if camera == "browser":
            if topic is not None:
                raise ConflictError("a camera topic is for the robot's camera (camera: robot)")
            return False, None
        if mode != "camera":
            raise ConflictError("the robot's camera is for camera sessions (mode: camera)")
        if not self.robot_camera:
            raise ConflictError("this service takes no robot's camera: start it with --robot-camera")
        if self._navigator is None and self.fleet is None:
            raise ConflictError("this service drives no robot on the bus: the robot's camera needs one (--robot)")
        return True, None if topic is None else check_topic(topic)

    def start_condition(
        self,
        user_id: str,
        mode: str,
        robot_name: str | None = None,
        camera: str = "browser",
        camera_topic: str | None = None,
    ) -> Session:
        """A session of a study participant's current condition (the first of their order not yet answered), with
        a fresh model of that condition; it ends itself after the study's episodes.

        Raises:
            NotFoundError: If the user is no participant.
            ConflictError: If they answered every condition, or the current one ran all its episodes already (its
                questionnaire comes next); as :meth:`start`.
        """
        robot_camera = self._camera(mode, camera, camera_topic)
        with self._lock:  # the check and the start at once: two clicks never restart the condition
            participant = self.studies.participant(user_id)
            study = self.studies.study(participant.study_id)
            step = self.studies.current(user_id)
            if step is None:
                raise ConflictError(f"participant {participant.pseudonym} has taken part in every condition")
            if step.completed:
                raise ConflictError(f"condition {step.label} ran all its episodes: its questionnaire comes next")
            running = [s.id for s in self.live() if s.user_id == user_id]
            if running:  # a second click must not silently restart the condition's episodes
                raise ConflictError(
                    f"condition {step.label} runs in session {running[0]}; stop it first to run it again"
                )
            catalog = load_catalog(study.catalog)
            run = StudyRun(
                self.studies,
                study.id,
                participant.pseudonym,
                step.condition,
                step.label,
                step.position,
                len(participant.conditions),
                study.episodes,
                study.max_proposals,
                (study.seed, participant.number, step.position),
            )
            return self._start(user_id, mode, catalog, robot_name, run, robot_camera)

    def _start(
        self,
        user_id: str,
        mode: str,
        catalog: Catalog,
        robot_name: str | None,
        study: StudyRun | None = None,
        camera: tuple[bool, str | None] = (False, None),
    ) -> Session:
        with self._lock:
            self.memory.user(user_id)
            self.stop_user(user_id)
            if self._navigator is not None and any(s.navigator is not None for s in self.live()):
                # One robot (--robot-connect): one session drives it at a time (named robots: one each).
                raise ConflictError("the robot is driven by another session; stop that session first")
            if len(self.live()) >= self.max_sessions:
                raise CapacityError(f"{self.max_sessions} sessions are live, the most this service runs; stop one")
            if self.prior is not None:
                self.prior.check_catalog(catalog, "the population prior")
            recognizer = None
            if mode == "camera":
                if self._recognizer is None:
                    self._recognizer = self._make_recognizer()
                recognizer = self._recognizer
            wanted, tried = robot_name, set[str]()
            while True:  # an automatic choice that another replica took a moment ago: the next free robot
                name = self._choose_robot(wanted, tried)
                try:
                    session = self._build(user_id, mode, catalog, recognizer, name, study, camera)
                    break
                except RobotBusyError:
                    if wanted is not None or name is None:
                        raise
                    tried.add(name)
            self._renew_in_background()
            with self._table:
                self._sessions[session.id] = session
            if session.navigator is not None:
                self._take_robot(session, session.navigator)
            fleet, name, navigator = self.fleet, session.robot_name, session.navigator
            if fleet is not None and name is not None and navigator is not None and not fleet.directory.is_online(name):
                navigator.offline(f"robot {name} went offline")  # it left while the session was built
            session.start()
            return session

    def _take_robot(self, session: Session, navigator: BusNavigator) -> None:
        """Only now that the session holds the robot (the database gave it a named one; a single robot is one
        session's at a time): cancel what hredm left running on it (the goals an earlier session sent and never saw
        end, in the memory), never another client's goal nor a task of a session that holds it. Every goal is
        written down before it is sent; none is sent without the session's lease."""
        goals = RobotGoals(self.memory, navigator.config.prefix.strip("/"))
        try:
            left = goals.left()
        except HredmError as exc:  # the robot pre-empts an old goal with the session's first one anyway
            log.warning("session %s: could not read the goals left on the robot: %s", session.id, exc)
            left = []
        navigator.journal = goals
        navigator.on_stop = session.robot_stopped
        navigator.cancel_goals(left)
        # Asked while a goal is sent too: a stop ends that wait at once, the goal then cancelled until answered.
        navigator.guard = lambda: session.lease_refusal() or ("the session was stopped" if session.ended else None)

    def _build(
        self,
        user_id: str,
        mode: str,
        catalog: Catalog,
        recognizer: EmotionRecognizer | None,
        robot_name: str | None,
        study: StudyRun | None = None,
        camera: tuple[bool, str | None] = (False, None),
    ) -> Session:
        events = EventHub()
        wants_camera, asked_topic = camera
        topic = (asked_topic or self.camera_topic(robot_name)) if wants_camera else None
        model, rng = None, None
        if study is not None:  # fresh for the condition: nothing learned in another one carries over
            rng = np.random.default_rng(list(study.seed))
            model = condition_model(study.condition, catalog, get_preset(self.config.preset), rng, self.prior)
        if robot_name is not None:
            assert self.fleet is not None
            navigator: BusNavigator | None = self.fleet.navigator(robot_name)
        else:
            navigator = self._navigator() if self._navigator is not None else None

        def moved(state: dict[str, Any]) -> None:
            events.publish({"type": "robot", **state})

        speaker: Speaker
        robot: Robot
        if navigator is None:
            speaker = LogSpeaker()
            robot = HouseRobot(self.house, catalog, speaker, on_feedback=moved, speedup=self.speedup)
        else:  # the browser speaks proposals too; a robot on the bus says them and the skills' sentences itself
            speaker = BusSpeaker(navigator)
            robot = BusRobot(navigator, self.house, catalog, speaker, on_feedback=moved)
        # An open session of this user in the database that no live session here owns (a loop that died while
        # the database was unavailable) is ended by the memory, which knows it is ours; one that another replica
        # holds under a running lease is a conflict.
        try:
            session = Session(
                self.memory,
                user_id,
                catalog,
                mode,
                robot,
                speaker,
                events,
                self.config,
                recognizer,
                self.prior,
                navigator,
                on_end=self._ended,
                perception_slots=self._perception_slots,
                perception=self.perception,
                robot_name=robot_name,
                model=model,
                study=study,
                rng=rng,
                robot_microphone=self.robot_microphone,
                camera_topic=topic,
                max_frame_pixels=self.max_frame_pixels,
            )
        except BaseException:
            if navigator is not None:
                navigator.close()
            raise
        session.held_until = time.monotonic() + LEASE_MARGIN * self.memory.session_lease
        return session

    def _renew_in_background(self) -> None:
        if self.memory.owner is not None and self._renewer is None:
            self._renewer = threading.Thread(target=self._renew_leases, name="session-leases", daemon=True)
            self._renewer.start()

    def _renew_leases(self) -> None:
        """Every third of the lease: renew the live sessions' leases, and stop a session that must not go on: its
        lease was lost (ended by another replica), it could not be renewed for a whole lease (another replica may
        take the user over now), or its user withdrew consent or was deleted through another replica."""
        renewed: dict[int, float] = {}  # session id → monotonic time of its last renewal
        while not self._closing.wait(self.memory.session_lease / 3):
            try:
                self._renew_once(renewed)
            except Exception:  # never let the renewer die: leases would lapse silently
                log.exception("the lease renewal failed")

    def _renew_once(self, renewed: dict[int, float]) -> None:
        sessions = self.live()
        now = time.monotonic()
        for session in sessions:
            renewed.setdefault(session.id, now)
        for gone in set(renewed) - {s.id for s in sessions}:
            del renewed[gone]
        if not sessions:
            return
        asked = time.monotonic()
        try:
            held = self.memory.renew_sessions([s.id for s in sessions])
        except HredmError as exc:
            log.warning("could not renew the leases of %d session(s): %s", len(sessions), exc)
            for session in sessions:
                if now - renewed[session.id] >= self.memory.session_lease:
                    self._stop_unheld(session, "its lease could not be renewed before it ran out")
            return
        for session in sessions:
            if session.id not in held:
                self._stop_unheld(session, "it lost its lease to another service process")
                continue
            renewed[session.id] = now
            session.held_until = asked + LEASE_MARGIN * self.memory.session_lease
            try:
                reason = self.memory.may_act(session.id, session.user_id)
            except HredmError:
                continue  # the engine checks again before the robot acts, and refuses when it cannot tell
            if reason is not None:
                self._stop_unheld(session, reason)

    def _stop_unheld(self, session: Session, reason: str) -> None:
        if session.ended:
            return
        log.warning("session %d stops: %s", session.id, reason)
        session.events.publish({"type": "error", "detail": f"the session stops: {reason}"})
        session.stop()

    def _choose_robot(self, wanted: str | None, tried: set[str] | None = None) -> str | None:
        """The named robot a new session drives: ``wanted`` if it is online (whether it is free, the database
        decides), else a free one online, at random (replicas choosing at once rarely collide), not in ``tried``."""
        if self.fleet is None:
            if wanted is not None:  # a valid request this service cannot serve as it runs: a conflict, not bad input
                raise ConflictError(
                    f"robot {wanted!r}: this service drives no named robots (start it with --robot-router)"
                )
            return None
        online = self.fleet.directory.online()
        if wanted is not None:
            if wanted not in online:
                raise ConflictError(f"robot {wanted} is not online")
            return wanted  # whether it is free, the database decides (fleet-wide)
        busy = self.memory.robot_sessions()
        free = sorted(name for name in online if name not in busy and name not in (tried or set()))
        if not free:
            raise ConflictError(f"no robot is free: {len(online)} online, all driven by other sessions")
        return self._rng.choice(free)

    def _robot_changed(self, name: str, online: bool) -> None:
        """A robot's token appeared or disappeared: its session's navigator and console hear it at once."""
        for session in self.live():
            if session.robot_name == name and session.navigator is not None:
                if online:
                    session.navigator.online()
                else:
                    session.navigator.offline(f"robot {name} went offline")
                session.events.publish({"type": "robot_link", "robot": name, "online": online})

    def _ended(self, session: Session) -> None:
        if session.navigator is not None:
            # Whatever the robot may still drive is cancelled, retried until it answers, without waiting for it
            # here (the session's end is not held up by a robot that does not answer); then its publishers and
            # subscribers go. A service shutting down waits for it a while (stop_all).
            session.navigator.close(wait=0.0)
            with self._table:
                self._cancelling = [n for n in self._cancelling if n.unstopped() or not n.join(0.0)]
                self._cancelling.append(session.navigator)
        with self._table:
            if self._sessions.get(session.id) is session:
                del self._sessions[session.id]

    def get(self, session_id: int) -> Session:
        """A live session.

        Raises:
            NotFoundError: If there is none of that id (never was, stopped, or failed).
        """
        with self._table:
            session = self._sessions.get(session_id)
        if session is None or session.ended:
            raise NotFoundError(f"no live session {session_id}")
        return session

    def stop(self, session_id: int, wait: float = 10.0) -> Session:
        """Stop a live session and evict it; the stopped session.

        Raises:
            NotFoundError: If there is no live session of that id.
        """
        with self._lock:
            with self._table:
                session = self._sessions.pop(session_id, None)
            if session is None:
                raise NotFoundError(f"no live session {session_id}")
            session.stop(wait=wait)
            return session

    def stop_user(self, user_id: str, wait: float = 10.0) -> None:
        """Stop every live session of a user (before their data is deleted)."""
        with self._lock:
            with self._table:
                sessions = [s for s in self._sessions.values() if s.user_id == user_id]
                for session in sessions:
                    del self._sessions[session.id]
            for session in sessions:
                session.stop(wait=wait)

    def delete_user(self, user_id: str) -> None:
        """Stop the user's live session and delete the user and all their data, with no session start between.

        Raises:
            NotFoundError: If there is no such user.
        """
        with self._lock:
            self.memory.user(user_id)
            self.stop_user(user_id)
            self.memory.delete_user(user_id)

    def delete_study(self, study_id: str) -> None:
        """Stop the live sessions of a study's participants and delete the study with all their data, with no
        session start between.

        Raises:
            NotFoundError: If there is no such study.
        """
        with self._lock:
            for participant in self.studies.participants(study_id):
                self.stop_user(participant.user_id)
            self.studies.delete(study_id)

    def change_user(self, user_id: str, **changes: Any) -> Any:
        """Change a user's settings (``Memory.update_user``); withdrawing consent also stops their live session,
        with no session start between."""
        with self._lock:
            user = self.memory.update_user(user_id, **changes)
            if changes.get("consent") is False:
                self.stop_user(user_id)
            if changes.get("answering") is not None:  # a channel taken away stops counting at once
                for session in self.live():
                    if session.user_id == user_id:
                        session.channel.restrict(user.answering)
            return user

    def stop_all(self, wait: float = 10.0) -> None:
        """Stop every session: all are told at once, then waited for together (at most ``wait`` in all)."""
        self._closing.set()
        with self._lock:
            with self._table:
                sessions = list(self._sessions.values())
                self._sessions.clear()
            for session in sessions:
                session.stop()
            deadline = time.monotonic() + wait
            for session in sessions:
                session.stop(wait=max(0.01, deadline - time.monotonic()))
            self._settle_robots(deadline)

    def _settle_robots(self, deadline: float) -> None:
        """Before the bus closes: wait for the robots to answer the cancels left (until ``deadline``); what they have
        not answered by then is given up (each logged as an error), and the navigators' threads are waited for, so
        that none is inside a Zenoh call when the bus closes."""
        with self._table:
            navigators, self._cancelling = self._cancelling, []
        for navigator in navigators:
            if not navigator.wait_stopped(max(0.0, deadline - time.monotonic())):
                navigator.abandon("the service is shutting down")
        for navigator in navigators:
            navigator.join(timeout=max(0.5, deadline - time.monotonic()))

    def live(self) -> list[Session]:
        with self._table:
            return [s for s in self._sessions.values() if not s.ended]

    def __len__(self) -> int:
        return len(self.live())
