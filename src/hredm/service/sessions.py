"""Live sessions: the interaction engine of each in its own thread, the perception of its camera frames, the
fan-out of its events to the WebSockets watching it, and the one manager that starts, finds and ends them.

Rules the manager keeps (all under one lock):

* a user has at most one live session (also a unique index in the database): starting a second one stops the first;
* at most ``max_sessions`` sessions are live (each has a thread): the next start is a :class:`CapacityError`;
* a session whose loop dies (a storage error, a robot that fails) ends visibly: its watchers get an ``error`` and
  an ``ended`` event, its state says ``failed``, and it is evicted;
* a stopped session is evicted at once, whether the stop came over REST or a WebSocket.
"""

from __future__ import annotations

import asyncio
import collections
import hashlib
import logging
import math
import os
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hredm.catalogs import Catalog, load_catalog
from hredm.decision.models import DecisionModel
from hredm.decision.personal import PopulationPrior
from hredm.decision.qlearning import get_preset
from hredm.emotions import GOAL, Emotion
from hredm.errors import CapacityError, ConflictError, HredmError, NotFoundError, SourceError
from hredm.execution.bus import BusConfig, BusNavigator, BusSpeaker, RobotDirectory, face_id, robot_prefix
from hredm.execution.house import House
from hredm.execution.speech import LogSpeaker, Speaker
from hredm.interaction.channels import ConsoleUser
from hredm.interaction.consent import ConsentSettings
from hredm.interaction.engine import InteractionEngine, LoopConfig, Reading
from hredm.interaction.memory import Memory, RobotBusyError
from hredm.interaction.robots import BusRobot, HouseRobot
from hredm.interaction.voice import NO, YES, Heard, VoiceListener
from hredm.perception.gestures import Gesture
from hredm.perception.pipeline import PerceptionConfig, PerceptionPipeline
from hredm.perception.sources import Frame, decode_image
from hredm.recognition.recognizer import EmotionRecognizer
from hredm.studies.conditions import condition_model
from hredm.studies.store import StudyStore

log = logging.getLogger(__name__)
LEASE_MARGIN = 0.8  # of the lease after a renewal, this process trusts it holds the session (clocks differ a little)

LAPSED = ("paused", "stopped")  # a proposal no one answered because the caregiver stepped in: not a proposal made
QUEUE_SIZE = 256  # events waiting for one slow watcher; the oldest are dropped beyond it


class Robot(Protocol):
    def execute(self, behavior: Any, stop: threading.Event) -> Any: ...

    def state(self, behavior: str | None = None) -> dict[str, Any]: ...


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


@dataclass
class StudyRun:
    """The study condition a participant's session runs: it ends itself after ``episodes`` episodes (each until
    the participant is happy, or ``max_proposals`` proposals), and its watchers see only the neutral label."""

    store: StudyStore
    study_id: str
    participant: str  # the pseudonym, P01
    condition: str  # never shown to the participant or sent to a console
    label: str
    position: int
    of: int
    episodes: int
    max_proposals: int
    seed: tuple[int, ...] = ()
    """Of the condition's randomness (its model's and the loop's): the study's seed, the participant's number and
    the position, so that a study run again with its seed (simulated volunteers) makes the same choices."""
    done: int = 0
    proposals: int = 0  # in the episode under way

    def public(self) -> dict[str, Any]:
        return {
            "id": self.study_id,
            "participant": self.participant,
            "label": self.label,
            "position": self.position,
            "of": self.of,
            "episodes": self.episodes,
            "episodes_done": self.done,
        }


class Session:
    """One user's session: ``simulation`` (emotions from buttons, the paper's simulation mode) or ``camera``.

    The caller (:class:`SessionManager`) builds its robot adapter and speaker and calls :meth:`start`.
    """

    def __init__(
        self,
        memory: Memory,
        user_id: str,
        catalog: Catalog,
        mode: str,
        robot: Robot,
        speaker: Speaker,
        events: EventHub,
        config: LoopConfig,
        recognizer: EmotionRecognizer | None = None,
        prior: PopulationPrior | None = None,
        navigator: BusNavigator | None = None,
        on_end: Callable[[Session], None] | None = None,
        perception_slots: threading.Semaphore | None = None,
        perception: PerceptionConfig | None = None,
        robot_name: str | None = None,
        model: DecisionModel | None = None,
        study: StudyRun | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.user_id, self.catalog, self.mode, self.memory = user_id, catalog, mode, memory
        self.study = study
        self.robot_name = robot_name
        self.held_until = math.inf
        """Monotonic time until which this process surely holds the session (its last renewal plus most of the
        lease): after it no goal is sent, even while the renewal hangs (another replica may take over)."""
        self._slots = perception_slots or threading.Semaphore(1)
        self.robot, self.speaker, self.events, self.navigator = robot, speaker, events, navigator
        self.channel = ConsoleUser(
            settings=self._answering,
            on_event=events.publish,
            speak=speaker.speak,
            default_seconds=config.consent_timeout,
        )
        self.voice: VoiceListener | None = None  # started by the first audio of a user who answers by voice
        self._voice_lock = threading.Lock()
        self.engine = InteractionEngine(
            memory,
            user_id,
            catalog,
            self.channel,
            robot,
            speaker,
            config=config,
            on_event=events.publish,
            session_mode=mode,
            prior=prior,
            robot_name=robot_name,
            model=model,
            study_condition=study.condition if study is not None else None,
            rng=rng,
        )
        self.id = self.engine.session_id
        events.session_id = self.id
        self.pipeline = PerceptionPipeline(recognizer, config=perception) if mode == "camera" else None
        self.failure: str | None = None
        self.frames_processed = 0
        self.frames_dropped = 0  # frames replaced by a newer one before they were perceived (the sockets count)
        self._on_end = on_end
        self._frame_lock = threading.Lock()  # the pipeline is not thread-safe; several sockets may feed one session
        self._started = time.monotonic()
        self._thread = threading.Thread(target=self._loop, name=f"session-{self.id}", daemon=True)

    def _answering(self) -> ConsentSettings:
        """The user's way of answering, read at each proposal (a change counts from the next one); the last one
        known while the memory cannot be read (the loop's own check refuses to act then anyway)."""
        try:
            return self.memory.user(self.user_id).answering
        except HredmError:
            return self.channel.settings if hasattr(self, "channel") else ConsentSettings()

    def lease_refusal(self) -> str | None:
        if time.monotonic() < self.held_until:
            return None
        return "this service process could not renew the session's lease in time"

    @property
    def history(self) -> collections.deque[dict[str, Any]]:
        return self.events.history

    def start(self) -> None:
        self._thread.start()

    def _loop(self) -> None:
        try:
            while not self.engine.stopped.is_set():
                record = self.engine.step()
                if record is not None and self.study is not None and record.consent_via not in LAPSED:
                    self._count_episode(record.emotion_after)
        except Exception as exc:  # the loop must end visibly, whatever killed it
            self.failure = (
                exc.public_message() if isinstance(exc, HredmError) else f"internal error ({type(exc).__name__})"
            )
            if not isinstance(exc, HredmError):
                log.exception("session %s failed", self.id)
            self.events.publish({"type": "error", "detail": f"the session ended: {self.failure}"})
            self.engine.stopped.set()
            self.channel.close()
        finally:
            try:
                self.engine.close()
            except HredmError as exc:  # the database may still be unavailable: the session row stays open
                log.warning("session %s: could not record its end: %s", self.id, exc)
            self._close_voice()  # however the loop ended (a finished study, a refusal, a failure)
            self.events.publish({"type": "state", "state": "failed" if self.failure else "ended"})
            if self._on_end is not None:
                self._on_end(self)

    def _count_episode(self, after: str | None) -> None:
        """A study session: one more proposal of the episode under way; an episode ends when the participant is
        happy or after the study's most proposals, and the session when all its episodes did."""
        run = self.study
        assert run is not None
        run.proposals += 1
        if after != GOAL.label and run.proposals < run.max_proposals:
            return
        run.done, run.proposals = run.done + 1, 0
        self.events.publish(
            {"type": "episode", "label": run.label, "done": run.done, "of": run.episodes, "happy": after == GOAL.label}
        )
        if run.done >= run.episodes:
            run.store.complete_session(self.id)
            self.events.publish({"type": "condition_done", "label": run.label, "position": run.position, "of": run.of})
            self.engine.stop()

    # -- input -----------------------------------------------------------------------------------------------

    def set_emotion(self, emotion: Emotion) -> None:
        self.channel.set_emotion(emotion)

    def answer(self, accept: bool, via: str = "click", proposal: int | None = None) -> bool:
        """The user's answer to the proposal being asked (only if ``proposal`` is its id, when given); only
        ``True`` itself is a yes."""
        return self.channel.answer(accept, via, proposal)  # the channel takes only True itself as a yes

    def press(self, key: str, proposal: int | None = None) -> bool:
        """A switch press (see :meth:`ConsoleUser.press`); False when it answered nothing."""
        return self.channel.press(key, proposal)

    def extend(self, seconds: float, proposal: int | None = None) -> float:
        """More time for the proposal being asked; the seconds now left (see :meth:`ConsoleUser.extend`)."""
        return self.channel.extend(seconds, proposal)

    def hear(self, chunk: bytes) -> None:
        """One chunk of the user's microphone (16 kHz mono 16-bit PCM), decoded on the voice thread: a clear yes or
        no said while a proposal is asked answers it, anything unclear asks once more, the rest answers nothing.

        Raises:
            ConflictError: If the user does not answer by voice.
            SourceError: If the chunk is malformed (nothing of it is used).
        """
        if not self.channel.counts("voice"):
            raise ConflictError("this user does not answer by voice: add the voice channel to their settings first")
        with self._voice_lock:
            if self.ended:
                raise ConflictError("the session has ended")
            if self.voice is None:
                self.voice = VoiceListener(self._heard)
            voice = self.voice
        voice.feed(chunk)

    def _close_voice(self) -> None:
        with self._voice_lock:
            voice, self.voice = self.voice, None
        if voice is not None:
            voice.close(wait=0.5)

    def _heard(self, heard: Heard) -> None:
        asked = self.channel.proposal
        # Begun before this proposal was shown (decoded late, sent in a burst, or meant for the last one): it answers
        # nothing. ``started_at`` dates the utterance's first sample by the stream's own clock.
        late = asked is not None and heard.started_at < self.channel.offered_at
        self.events.publish({"type": "heard", **heard.to_dict(), "proposal": None if late else asked})
        if asked is None or late:
            return
        if heard.answer in (YES, NO):
            self.channel.answer(heard.answer == YES, "voice", asked)
        elif heard.kind == "unclear":
            self.channel.unclear("voice", heard.reason, asked)

    def control(self, action: str) -> None:
        if action == "pause":
            self.engine.pause()
        elif action == "resume":
            self.engine.resume()
        else:
            self.stop()

    def stop(self, wait: float = 0.0) -> None:
        """Stop the loop (cancelling the robot's task); with ``wait``, until its thread has finished."""
        self.engine.stop()
        self.channel.close()
        self._close_voice()
        if wait and self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(wait)

    @property
    def ended(self) -> bool:
        return self.engine.stopped.is_set()

    def process_frame(self, jpeg: bytes, max_pixels: int | None = None) -> dict[str, Any]:
        """Perceive one camera frame: faces out as an event; a confident target emotion and nods/shakes in.

        Raises:
            SourceError: If the session takes no frames, or the bytes are not an image.
        """
        if self.pipeline is None:
            raise SourceError("this session is in simulation mode: it takes emotions, not camera frames")
        image = decode_image(jpeg, "camera frame", max_pixels=max_pixels)
        with self._frame_lock, self._slots:  # one frame of this session at a time, few of all sessions at once
            self.frames_processed += 1
            frame = Frame(image, time.monotonic() - self._started, self.frames_processed, "browser")
            result = self.pipeline.process(frame)
        self.memory.store_frame(self.user_id, jpeg)  # kept only when the user enabled it for themselves
        target = result.target
        if target.emotion is not None and target.certain:
            self.channel.push_reading(Reading(target.emotion, target.confidence))
            # ROS4HRI, for the robot's side
            if self.navigator is not None and target.ros4hri is not None and target.track_id is not None:
                self.navigator.show_expression(face_id(target.track_id), target.ros4hri, target.confidence)
        if self.navigator is not None:
            self.navigator.show_faces([face_id(f.track_id) for f in result.faces if f.track_id is not None])
        # A nod or shake answers the proposal being asked only if all of its motion came after the proposal was
        # shown (the detector reads a window of motion: a nod begun before must not accept what follows).
        shown = self.channel.offered_at - self._started
        window = self.pipeline.config.gestures.window
        for gesture in result.gestures:
            if self.channel.asking is not None and gesture.timestamp - window >= shown:
                self.answer(gesture.gesture is Gesture.NOD, gesture.gesture.value)
        event = {
            "type": "faces",
            "frame": hashlib.blake2b(jpeg, digest_size=6).hexdigest(),  # which frame this perceives
            "width": int(image.shape[1]),
            "height": int(image.shape[0]),
            "faces": [f.to_dict() for f in result.faces],
            "target": target.to_dict(),
            "gestures": [g.to_dict() for g in result.gestures],
            "processed": self.frames_processed,
            "dropped": self.frames_dropped,
        }
        self.events.publish(event)
        return event

    def state(self) -> dict[str, Any]:
        if self.failure:
            state = "failed"
        elif self.engine.stopped.is_set():
            state = "stopped"
        else:
            state = "paused" if self.engine.paused else "running"
        return {
            "id": self.id,
            "user_id": self.user_id,
            "catalog": self.catalog.name,
            "mode": self.mode,
            "state": state,
            "asking": self.channel.asking.id if self.channel.asking else None,
            "proposal": self.channel.proposal,
            "robot": self.robot.state(),
            "robot_name": self.robot_name,
            "failure": self.failure,
            "study": self.study.public() if self.study is not None else None,
            "answering": self.channel.settings.to_dict(),
            "seconds_left": self.channel.seconds_left(),
        }


class RobotFleet:
    """The named robots behind a Zenoh router, as one service process sees them.

    Args:
        bus: An open Zenoh session connected to the router.
        answer_timeout: Seconds a robot has to answer a goal.
        frame_id: The frame of goals.
        link: Whose ``ros_transport`` and ``domain_id`` the robots' keys follow.
    """

    def __init__(
        self, bus: Any, answer_timeout: float = 5.0, frame_id: str = "map", link: BusConfig | None = None
    ) -> None:
        self.bus, self.answer_timeout, self.frame_id = bus, answer_timeout, frame_id
        self.link = link or BusConfig()
        self.directory = RobotDirectory(bus)

    def navigator(self, name: str) -> BusNavigator:
        config = BusConfig(
            prefix=robot_prefix(name), ros_transport=self.link.ros_transport, domain_id=self.link.domain_id
        )
        return BusNavigator(self.bus, config, self.answer_timeout, self.frame_id)

    def close(self) -> None:
        self.directory.close()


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
    ) -> None:
        self.memory, self.house, self.config, self.speedup = memory, house, config, speedup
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
        self._closing = threading.Event()
        self._rng = random.Random()
        self.studies = StudyStore(memory)

    def start(self, user_id: str, mode: str, catalog: Catalog, robot_name: str | None = None) -> Session:
        """A new running session for the user (their previous one is stopped first), driving the fleet's robot
        ``robot_name``, or a free one.

        Raises:
            NotFoundError: If there is no such user.
            CapacityError: If ``max_sessions`` sessions are live.
            ConflictError: If the user has not consented to be served; if the robot is offline or driven by
                another session, or no robot is free; if a robot is named and the service drives no named robots.
            ConfigError: If the prior is of another catalog.
        """
        if self.studies.is_participant(user_id):
            raise ConflictError(f"user {user_id} takes part in a study: start their sessions through the study")
        return self._start(user_id, mode, catalog, robot_name)

    def start_condition(self, user_id: str, mode: str, robot_name: str | None = None) -> Session:
        """A session of a study participant's current condition (the first of their order not yet answered), with
        a fresh model of that condition; it ends itself after the study's episodes.

        Raises:
            NotFoundError: If the user is no participant.
            ConflictError: If they answered every condition, or the current one ran all its episodes already (its
                questionnaire comes next); as :meth:`start`.
        """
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
            return self._start(user_id, mode, catalog, robot_name, run)

    def _start(
        self, user_id: str, mode: str, catalog: Catalog, robot_name: str | None, study: StudyRun | None = None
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
                    session = self._build(user_id, mode, catalog, recognizer, name, study)
                    break
                except RobotBusyError:
                    if wanted is not None or name is None:
                        raise
                    tried.add(name)
            self._renew_in_background()
            with self._table:
                self._sessions[session.id] = session
            if session.navigator is not None:
                # Only now that the session holds the robot (the database gave it a named one; a single robot is
                # one session's at a time): cancel whatever it still runs (a goal an earlier session left when it
                # lost the robot), never a task of a session that holds it. No goal without the session's lease.
                session.navigator.cancel_any()
                session.navigator.guard = lambda: session.lease_refusal()
            fleet, name, navigator = self.fleet, session.robot_name, session.navigator
            if fleet is not None and name is not None and navigator is not None and not fleet.directory.is_online(name):
                navigator.offline(f"robot {name} went offline")  # it left while the session was built
            session.start()
            return session

    def _build(
        self,
        user_id: str,
        mode: str,
        catalog: Catalog,
        recognizer: EmotionRecognizer | None,
        robot_name: str | None,
        study: StudyRun | None = None,
    ) -> Session:
        events = EventHub()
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
            # Whatever the robot may still drive is cancelled (retried until acknowledged), then its publishers
            # and subscribers go.
            session.navigator.on_stop = lambda what, acknowledged: session.events.publish(
                {"type": "robot_stop", "what": what, "acknowledged": acknowledged}
            )
            session.navigator.close()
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

    def live(self) -> list[Session]:
        with self._table:
            return [s for s in self._sessions.values() if not s.ended]

    def __len__(self) -> int:
        return len(self.live())
