"""One live session: the interaction engine in its own thread, the perception of its camera frames (the browser's,
or the robot's own camera: ``robot_camera.py``), the voice channel's audio, and the answers of its user; and the
study run a study session follows."""

from __future__ import annotations

import collections
import hashlib
import itertools
import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from hredm.catalogs import Catalog
from hredm.decision.models import DecisionModel
from hredm.decision.personal import PopulationPrior
from hredm.emotions import GOAL, Emotion
from hredm.errors import ConflictError, HredmError, SourceError
from hredm.execution.bus.keys import face_id
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.images import CameraImage, encode_file
from hredm.execution.speech import Speaker
from hredm.interaction.channels import ConsoleUser
from hredm.interaction.consent import ConsentSettings
from hredm.interaction.engine import InteractionEngine, LoopConfig, Reading
from hredm.interaction.gesture_check import INSTRUCTIONS, PHASES, GestureCheckRun, phase_seconds
from hredm.memory.store import Memory, now
from hredm.perception.gestures import Gesture, GestureEvent
from hredm.perception.pipeline import PerceptionConfig, PerceptionPipeline
from hredm.perception.sources import Frame, decode_image
from hredm.recognition.recognizer import EmotionRecognizer
from hredm.service.events import EventHub
from hredm.service.robot_camera import RobotCamera
from hredm.studies.store import StudyStore
from hredm.voice.hearing import (
    BEHIND_SECONDS,
    MAX_CHUNK_BYTES,
    NO,
    RATE,
    RUN_ON_SECONDS,
    YES,
    Heard,
    VoiceListener,
    VoiceSettings,
    pcm_samples,
)

log = logging.getLogger(__name__)
MAX_ROBOT_MESSAGE = 10 * MAX_CHUNK_BYTES
"""The longest message of the robot's microphone: 10 s of audio (audio_capture sends a fraction of a second)."""
LIVE_SECONDS = 3.0
"""A microphone whose audio arrived within this many seconds is live: a yes on another waits for what it heard."""
CROSS_SKEW_SECONDS = 2.0
"""How far two microphones' streams may lag each other (the console's over the network, the robot's over the bus)
and still be judged together: beyond it, a "not" on one and a "yes" on the other may be taken for a yes."""
CROSS_HOLD_SECONDS = 3.0
"""How long past that a yes waits for a microphone that is behind before it is unclear."""
ROBOT_GESTURE_MARGIN = 1.0
"""Seconds a gesture of the robot's camera must begin after the first frame that arrived after the proposal: the
detector dates a motion's start only to within about half a second (a nod begun 0.3 s before the proposal was
dated 0.27 s after it in the robot camera's tests), and the robot says the proposal aloud before anyone answers."""
MIN_GESTURE_FPS = 10.0
"""A gesture of the robot's camera answers only if its frames were perceived at least this often (head pose, read on
every third frame, comes 3.3 times a second then): sparser, its start cannot be dated (the console sends 15)."""
LAPSED = ("paused", "stopped")  # a proposal no one answered because the caregiver stepped in: not a proposal made


class Robot(Protocol):
    def execute(self, behavior: Any, stop: threading.Event) -> Any: ...

    def state(self, behavior: str | None = None) -> dict[str, Any]: ...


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
        robot_microphone: bool = False,
        camera_topic: str | None = None,
        max_frame_pixels: int | None = None,
    ) -> None:
        self.robot_microphone = robot_microphone and navigator is not None
        self.camera_topic = camera_topic if navigator is not None and mode == "camera" else None
        """The robot's camera topic this session takes its frames from (``None``: the browser's frames)."""
        self.max_frame_pixels = max_frame_pixels
        self.camera: RobotCamera | None = None  # the robot's camera, from start() until the session ends
        self._camera_lock = threading.Lock()
        # (stream time, arrival) of the frames perceived lately: a gesture's start on the service's clock
        self._arrivals: collections.deque[tuple[float, float]] = collections.deque(maxlen=2048)
        self._gestures_seen: dict[int, tuple[float, float]] = {}  # by face: its last gesture's end and start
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
        self.voices: dict[str, VoiceListener] = {}  # by source (console, robot): each started by its first audio
        self._voice_lock = threading.Lock()
        # by listener: its speech of the last seconds, (began, ended, taken for yes), dated (monotonic)
        self._speech: dict[int, collections.deque[tuple[float, float, bool]]] = {}
        self._listener_numbers = itertools.count()
        self._keys: dict[str, int] = {}  # each source's listener's number
        self._robot_errors = 0.0  # when the robot's audio was last reported as bad (once a minute at most)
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
        self._end_lock = threading.Lock()
        self._end_state: str | None = None  # what the loop's last state event said (None: not ended yet)
        self._frame_lock = threading.Lock()  # the pipeline is not thread-safe; several sockets may feed one session
        self._check: GestureCheckRun | None = None  # a nod check under way: it reads the gestures, nothing answers
        self._check_lock = threading.Lock()
        self._check_over = threading.Event()  # set to end a check early (the session stops)
        self._started = time.monotonic()
        self._thread = threading.Thread(target=self._loop, name=f"session-{self.id}", daemon=True)

    def _answering(self) -> ConsentSettings:
        """The user's way of answering, read at each proposal (a change counts from the next one); the last one
        known while the memory cannot be read (the loop's own check refuses to act then anyway)."""
        try:
            return self.memory.user(self.user_id).answering
        except HredmError:
            return self.channel.settings if hasattr(self, "channel") else ConsentSettings()

    def _voice_settings(self) -> VoiceSettings:
        """The voice channel's settings for this user: their yes threshold from their voice check, if it adapted
        one (``voice/check.py``); the population's otherwise, and while the memory cannot be read."""
        try:
            check = self.memory.user(self.user_id).voice_check
        except HredmError:
            check = None
        return VoiceSettings(yes_threshold=None if check is None else check.yes_threshold)

    def lease_refusal(self) -> str | None:
        if time.monotonic() < self.held_until:
            return None
        return "this service process could not renew the session's lease in time"

    @property
    def history(self) -> collections.deque[dict[str, Any]]:
        return self.events.history

    def start(self) -> None:
        if self.robot_microphone and self.navigator is not None:  # the robot's own microphone, when allowed
            self.navigator.listen(self._robot_audio)
        if self.camera_topic is not None and self.navigator is not None:  # the robot's own camera, when chosen
            with self._camera_lock:
                self.camera = RobotCamera(
                    self.navigator.session,
                    self.navigator.config,
                    self.camera_topic,
                    self._robot_frame,
                    self.events.publish,
                    self.max_frame_pixels,
                    self._started,
                )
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
            self._close_camera()
            self._publish_end()
            if self._on_end is not None:
                self._on_end(self)

    def _publish_end(self) -> None:
        """The loop's last state: ``ended`` or ``failed``; ``stopping`` while the robot has not answered the cancel
        of what it drove (:meth:`robot_stopped` says ``ended`` when it does)."""
        with self._end_lock:
            self._end_state = "failed" if self.failure else "stopping" if self.robot_stopping else "ended"
            self.events.publish({"type": "state", "state": self._end_state})

    @property
    def robot_stopping(self) -> bool:
        """Whether the robot has yet to answer the cancel of a goal this session sent it (retried until it does)."""
        return self.navigator is not None and bool(self.navigator.unstopped())

    def robot_stopped(self, what: str, acknowledged: bool) -> None:
        """The navigator's word on a cancel (on its thread): told to the console, and the session's end once the
        robot has answered every cancel after the loop ended."""
        self.events.publish({"type": "robot_stop", "what": what, "acknowledged": acknowledged})
        with self._end_lock:
            if self._end_state == "stopping" and not self.robot_stopping:
                self._end_state = "ended"
                self.events.publish({"type": "state", "state": "ended"})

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

    def hear(
        self,
        chunk: bytes,
        source: str = "console",
        at: float | None = None,
        new_stream: bool = False,
        masked: bool = False,
    ) -> None:
        """One chunk of the user's microphone (16 kHz mono 16-bit PCM), decoded on the voice thread of its
        ``source`` (the console's, or the robot's: each a stream of its own), arrived at ``at`` (by default now):
        a clear yes or no said while a proposal is asked answers it, anything unclear asks once more, the rest
        answers nothing. A stream is continuous (silence included); ``new_stream``: the microphone started again
        after a pause, and this chunk begins a fresh stream; ``masked``: silence in place of what was not the
        user's (see :meth:`VoiceListener.feed`).

        Raises:
            ConflictError: If the user does not answer by voice.
            SourceError: If the chunk is malformed (nothing of it is used, and nothing changes).
        """
        if not self.channel.counts("voice"):
            raise ConflictError("this user does not answer by voice: add the voice channel to their settings first")
        pcm_samples(chunk)  # a malformed chunk is refused before anything is built or restarted
        with self._voice_lock:
            if self.ended:
                raise ConflictError("the session has ended")
            voice = self.voices.get(source)
        if voice is None:  # built outside the lock (it loads the models): another source's audio does not wait
            key = next(self._listener_numbers)
            fresh = VoiceListener(lambda heard: self._heard(heard, key), self._voice_settings())
            with self._voice_lock:
                voice = None if self.ended else self.voices.setdefault(source, fresh)
                if voice is fresh:
                    self._keys[source] = key
            if voice is not fresh:  # the session ended, or another chunk of this source built one first
                fresh.close(wait=0.0)
            if voice is None:
                raise ConflictError("the session has ended")
        # One listener a source, for the session: a new stream restarts its detector and dating (found by a hostile
        # review: a listener built for every PCM0 held up the service, and dropped the "not" under way)
        voice.feed(chunk, at, new_stream=new_stream, masked=masked)

    def _robot_audio(self, pcm: bytes) -> None:
        """A message of the robot's microphone (on Zenoh's thread): heard as the console's microphone is, while the
        user answers by voice (otherwise dropped: nothing of it is kept). A malformed one is refused whole. While
        the robot says something of ours (and a moment after), what it hears is its own voice: heard as silence."""
        arrived = time.monotonic()
        if self.ended or not self.channel.counts("voice"):
            return
        try:
            if len(pcm) % 2 or len(pcm) > MAX_ROBOT_MESSAGE:
                raise SourceError(f"audio must be whole 16-bit samples, at most 10 s a message, got {len(pcm)} bytes")
            assert self.navigator is not None
            seconds = len(pcm) / 2 / RATE
            # Said at most BEHIND_SECONDS before its place in the stream (later than that, a yes is unclear anyway):
            # audio held up on its way from the robot is its own voice too (found by a hostile review).
            # the robot's own voice (or some of it) is not the user's answer: heard as silence, and as lost audio
            # where it held sound (VoiceListener.feed)
            masked = arrived - seconds - BEHIND_SECONDS < self.navigator.speaking_until
            for start in range(0, len(pcm), MAX_CHUNK_BYTES):  # a robot may send more than a second at once
                end = min(start + MAX_CHUNK_BYTES, len(pcm))
                # each piece dated by the audio after it: the message's last sample was said by its arrival
                at = arrived - (len(pcm) - end) / 2 / RATE
                self.hear(pcm[start:end], source="robot", at=at, masked=masked)
        except ConflictError:
            return  # the session ended, or the user stopped answering by voice, just now
        except HredmError as exc:
            log.warning("session %s: the robot's audio: %s", self.id, exc)
            if arrived - self._robot_errors >= 60.0:  # the console hears of it, not of every message
                self._robot_errors = arrived
                self.events.publish({"type": "error", "detail": f"the robot's microphone: {exc.public_message()}"})
        except Exception:  # on Zenoh's thread: a bug here must not vanish into its log
            log.exception("session %s: the robot's audio could not be heard", self.id)

    def _close_voice(self) -> None:
        if self.navigator is not None:
            self.navigator.listen(None)
        with self._voice_lock:
            voices, self.voices = list(self.voices.values()), {}
        for voice in voices:
            voice.close(wait=0.5)

    def _heard(self, heard: Heard, listener: int) -> None:
        """An utterance decided by ``listener`` (on its thread). A yes while another microphone is live waits until
        that one has heard as far (:meth:`_decide_yes`)."""
        asked, offered_at = self.channel.proposal, self.channel.offered_at
        with self._voice_lock:
            if not heard.quiet:
                spoken = self._speech.setdefault(listener, collections.deque(maxlen=16))
                # its end by its arrival: the latest it can have ended, whatever the stream's gaps (found by a
                # hostile review: after a gap in a stream, its dates are early)
                spoken.append(
                    (heard.started_at, max(heard.ended_at, heard.started_at + heard.seconds), heard.answer == YES)
                )
            others = [k for k in self._keys.values() if k != listener]
        if heard.answer == YES and others:
            deadline = heard.ended_at + CROSS_SKEW_SECONDS + CROSS_HOLD_SECONDS
            self._decide_yes(heard, listener, asked, offered_at, deadline)
        else:
            self._decided(heard, asked, offered_at)

    def _decide_yes(self, heard: Heard, listener: int, asked: int | None, offered_at: float, deadline: float) -> None:
        """A yes on one microphone is part of what was said on the others: "not" on one and "yes" on the other, or
        "not … yes" where one heard only the yes (found by hostile reviews). It is decided once every other live
        microphone has decoded what arrived until :data:`CROSS_SKEW_SECONDS` after it (and one that stopped has
        decided what it held), and is unclear if any of them heard speech, other than a yes, ending (by its
        arrival) less than :data:`RUN_ON_SECONDS` plus that skew before it began, or later."""
        now = time.monotonic()
        with self._voice_lock:
            others = [(self._keys[source], v) for source, v in self.voices.items() if self._keys[source] != listener]
        waiting = []
        for _, voice in others:
            if voice.fed_at >= now - LIVE_SECONDS:
                if not voice.caught_up(heard.ended_at + CROSS_SKEW_SECONDS):
                    waiting.append(voice)
            elif not voice.idle:  # a stream that stopped with speech under way (found by the second review): decided
                waiting.append(voice)
                voice.end_stalled()
        if waiting and time.monotonic() < deadline and not self.ended:
            timer = threading.Timer(0.1, self._decide_yes, (heard, listener, asked, offered_at, deadline))
            timer.daemon = True
            timer.start()
            return
        if waiting:
            heard = replace(heard, answer=None, kind="unclear", reason="yes-like, but another microphone is behind")
        else:
            with self._voice_lock:
                ends = [
                    ended
                    for k, spoken in self._speech.items()
                    if k != listener
                    for _, ended, yes in spoken
                    if not yes and ended > heard.started_at - RUN_ON_SECONDS - CROSS_SKEW_SECONDS
                ]
            if ends:
                gap = max(heard.started_at - max(ends), 0.0)
                reason = f"a yes {gap:.2f} s after other speech on another microphone"
                heard = replace(heard, answer=None, kind="unclear", reason=reason)
        self._decided(heard, asked, offered_at)

    def _decided(self, heard: Heard, asked: int | None, offered_at: float) -> None:
        # Begun before this proposal was shown (decoded late, sent in a burst, or meant for the last one): it answers
        # nothing. ``started_at`` dates the utterance's first sample by the stream's own clock.
        late = asked is not None and heard.started_at < offered_at
        self.events.publish({"type": "heard", **heard.to_dict(), "proposal": None if late else asked})
        if asked is None or late:
            return
        if heard.answer in (YES, NO):
            self.channel.answer(heard.answer == YES, "voice", asked)
        elif heard.kind == "unclear":
            self.channel.unclear("voice", heard.reason, asked)

    def control(self, action: str) -> str | None:
        """Pause, resume or stop; for a pause, why the open proposal is not paused (answered first), or ``None``.

        Raises:
            ConflictError: To pause or resume a session that has ended, or to resume during a nod check.
        """
        if action != "stop" and self.ended:
            raise ConflictError("the session has ended")
        if action == "pause":
            return self.engine.pause()
        if action == "resume":
            if self.checking:
                raise ConflictError("a nod check is running: resume when it has ended")
            self.engine.resume()
        else:
            self.stop()
        return None

    def stop(self, wait: float = 0.0) -> None:
        """Stop the loop (cancelling the robot's task); with ``wait``, until its thread has finished."""
        self.engine.stop()
        self._check_over.set()
        self.channel.close()
        self._close_voice()
        self._close_camera()
        if wait and self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(wait)

    @property
    def ended(self) -> bool:
        return self.engine.stopped.is_set()

    def process_frame(self, jpeg: bytes, max_pixels: int | None = None) -> dict[str, Any]:
        """Perceive one camera frame of the browser: faces out as an event; a confident target emotion and
        nods/shakes in.

        Raises:
            SourceError: If the session takes no frames (or takes the robot's), or the bytes are not an image.
        """
        if self.pipeline is None:
            raise SourceError("this session is in simulation mode: it takes emotions, not camera frames")
        if self.camera_topic is not None:
            raise SourceError("this session takes its frames from the robot's camera, not the browser's")
        image = decode_image(jpeg, "camera frame", max_pixels=max_pixels)
        arrived = time.monotonic()
        return self._perceive(image, arrived - self._started, arrived, "browser", jpeg, jpeg)

    def _robot_frame(self, frame: CameraImage, at: float, arrived: float, payload: bytes) -> None:
        """A usable frame of the robot's camera (on its thread), at stream time ``at``, arrived at ``arrived``."""
        if self.ended or self.pipeline is None:
            return
        try:
            stamp = frame.stamp.sec + frame.stamp.nanosec / 1e9
            self._perceive(frame.image, at, arrived, "robot", payload, frame.jpeg, stamp)
        except HredmError as exc:  # the memory, say: the camera goes on
            log.warning("session %s: a frame of the robot's camera: %s", self.id, exc)
        except Exception:
            if not self.ended:  # the session ending meanwhile (its robot's publishers going) is no error
                raise

    def _perceive(
        self,
        image: np.ndarray,
        at: float,
        arrived: float,
        source: str,
        data: bytes,
        jpeg: bytes | None,
        stamp: float | None = None,
    ) -> dict[str, Any]:
        """The perception of one frame, whichever camera it came from: ``at`` its time in its stream (the
        pipeline's clock), ``arrived`` when it came (``time.monotonic()``, the service's clock), ``stamp`` the
        robot's stamp of it (seconds by the robot's clock; shown, never compared with the service's)."""
        assert self.pipeline is not None
        with self._frame_lock, self._slots:  # one frame of this session at a time, few of all sessions at once
            self.frames_processed += 1
            frame = Frame(image, at, self.frames_processed, source)
            result = self.pipeline.process(frame)
            self._arrivals.append((at, arrived))
            target = result.target
            check = self._check
            if check is not None:  # a nod check reads this frame's gestures: they answer nothing
                check.frame(arrived - self._started, target.track_id is not None)  # its phases: the service's clock
                for gesture in result.gestures:
                    check.gesture(gesture)
        if jpeg is None and self._keeps_frames():  # a robot's raw or PNG frame, kept as JPEG when the user wants
            jpeg = encode_file(image)
        if jpeg is not None:
            self.memory.store_frame(self.user_id, jpeg)  # kept only when the user enabled it for themselves
        if target.emotion is not None and target.certain:
            self.channel.push_reading(Reading(target.emotion, target.confidence))
            # ROS4HRI, for the robot's side
            if self.navigator is not None and target.ros4hri is not None and target.track_id is not None:
                self.navigator.show_expression(face_id(target.track_id), target.ros4hri, target.confidence)
        if self.navigator is not None:
            self.navigator.show_faces([face_id(f.track_id) for f in result.faces if f.track_id is not None])
        if check is None:
            self._answer_by_gestures(result.gestures)
        camera = self.camera
        event = {
            "type": "faces",
            "frame": hashlib.blake2b(data, digest_size=6).hexdigest(),  # which frame this perceives
            "camera": source,
            "width": int(image.shape[1]),
            "height": int(image.shape[0]),
            "faces": [f.to_dict() for f in result.faces],
            "target": target.to_dict(),
            "gestures": [g.to_dict() for g in result.gestures],
            "processed": self.frames_processed,
            "dropped": self.frames_dropped if camera is None else camera.lagging + sum(camera.bad.values()),
        }
        if stamp is not None:
            event["stamp"] = round(stamp, 6)
        self.events.publish(event)
        return event

    def _keeps_frames(self) -> bool:
        try:
            return bool(self.memory.user(self.user_id).store_frames)
        except HredmError:
            return False

    def _close_camera(self) -> None:
        """Stop the robot's camera, waiting for a frame being perceived (whichever thread asks: the navigator
        closes after this)."""
        with self._camera_lock:
            camera = self.camera
        if camera is not None:
            camera.close()

    def camera_status(self) -> dict[str, Any] | None:
        """Where the session's frames come from and, for the robot's camera, how it is doing (``None``: a
        simulation session)."""
        if self.pipeline is None:
            return None
        camera = self.camera
        if camera is not None:
            return camera.status()
        if self.camera_topic is not None:
            return {"source": "robot", "topic": self.camera_topic, "state": "stopped" if self.ended else "waiting"}
        return {"source": "browser"}

    def _frame_rate(self, since: float) -> float:
        """Frames perceived a second since the stream time ``since`` (to the last one)."""
        arrivals = list(self._arrivals)
        if not arrivals or arrivals[-1][0] <= since:
            return 0.0
        return sum(1 for at, _ in arrivals if at >= since) / (arrivals[-1][0] - since)

    def _shown_in_stream(self) -> float:
        """When the proposal being asked was shown, in the frames' stream time. The browser's frames are timed by
        their arrival: the moment itself. The robot's by its stamps: the time of the first frame that *arrived*
        after it was shown (the service's clock decides; an offset, zero or backwards robot clock cannot move a
        gesture before the proposal to after it); none yet: nothing can answer."""
        offered = self.channel.offered_at
        if self.camera_topic is None:
            return offered - self._started
        for at, arrived in list(self._arrivals):
            if arrived >= offered:
                return at
        return math.inf

    def _answer_by_gestures(self, gestures: list[GestureEvent]) -> None:
        """A nod or shake answers the proposal being asked only if all of its motion came after the proposal was
        shown (the detector reads a window of motion: a nod begun before must not accept what follows), and only
        when the detector is sure of it (:attr:`GestureEvent.decided`); a weak or ambiguous one is unclear and asks
        again, as an unclear word does.

        One motion, one start: the detector reads a window and starts afresh after each event, so a nod that goes
        on makes a second event whose start is the first one's end. A gesture that begins within ``max_gap`` of
        the same face's last event is the same motion, and began when that one did (found by the robot camera's
        tests: the rest of a nod under way when the proposal was shown was dated 0.66 s after the proposal).

        The robot's camera (:meth:`_shown_in_stream`): a gesture must begin :data:`ROBOT_GESTURE_MARGIN` after the
        first frame that arrived after the proposal was shown (the detector dates a motion's start only to within
        about half a second), and its window must have been perceived at :data:`MIN_GESTURE_FPS` frames a second
        at least: sparser, head pose comes too seldom to date the start, and a nod under way when the proposal was
        shown, read late, answered it (found by the robot camera's tests under load)."""
        assert self.pipeline is not None
        shown = self._shown_in_stream()
        config = self.pipeline.config.gestures
        window = config.window
        for gesture in gestures:
            began = gesture.start if gesture.start is not None else gesture.timestamp - window
            last = self._gestures_seen.get(gesture.track_id)
            if last is not None and gesture.start is not None and 0.0 <= gesture.start - last[0] <= config.max_gap:
                began = min(began, last[1])  # the same motion going on
            self._gestures_seen[gesture.track_id] = (gesture.timestamp, began)
            if self.camera_topic is not None:
                began -= ROBOT_GESTURE_MARGIN
                if self._frame_rate(gesture.timestamp - window) < MIN_GESTURE_FPS:
                    began = -math.inf  # seen too seldom to tell when it began
            if self.channel.asking is None or began < shown:
                continue
            if gesture.decided:
                self.answer(gesture.gesture is Gesture.NOD, gesture.gesture.value)
            else:
                self.channel.unclear("nod", f"{gesture.gesture.value} at confidence {gesture.confidence:.2f}")

    # -- the nod check ---------------------------------------------------------------------------------------

    def start_gesture_check(self, seconds: Mapping[str, float | None] | None = None) -> dict[str, Any]:
        """Check how the detector reads this user's head (``interaction/gesture_check.py``): the session pauses
        (no proposal while it runs), then the user keeps still, nods and shakes, each phase announced by a
        ``gesture_check`` event; the result is kept with the user and the session stays paused. Returns the plan.

        Raises:
            ConflictError: If the session takes no camera frames, has ended, runs a check already, or a proposal is
                open (a check never answers one).
            ConfigError: If a phase's length is out of range.
        """
        lengths = phase_seconds(seconds)
        if self.pipeline is None:
            raise ConflictError("a nod check needs a camera session: it reads the user's head")
        with self._check_lock:
            if self.ended:
                raise ConflictError("the session has ended")
            if self._check is not None:
                raise ConflictError("a nod check is running already")
            was_paused = self.engine.paused
            self.engine.pause()
            if self.channel.asking is not None:
                if not was_paused:
                    self.engine.resume()
                raise ConflictError("a proposal is open: let it be answered or time out first (a check never answers)")
            run = GestureCheckRun(time.monotonic() - self._started, lengths)
            self._check_over.clear()
            self._check = run
        threading.Thread(target=self._run_check, args=(run,), name=f"nod-check-{self.id}", daemon=True).start()
        return {"phases": [{"phase": p, "seconds": lengths[p], "instruction": INSTRUCTIONS[p]} for p in PHASES]}

    def _run_check(self, run: GestureCheckRun) -> None:
        try:
            for phase in PHASES:
                seconds = run.seconds[phase]
                self.events.publish(
                    {"type": "gesture_check", "phase": phase, "seconds": seconds, "instruction": INSTRUCTIONS[phase]}
                )
                if self._check_over.wait(seconds):
                    self.events.publish({"type": "gesture_check", "phase": "canceled"})
                    return
            with self._frame_lock:  # the last frame counted
                result = run.result(now())
            try:
                self.memory.save_gesture_check(self.user_id, result)
            except HredmError as exc:
                self.events.publish({"type": "error", "detail": f"the nod check was not kept: {exc.public_message()}"})
            self.events.publish({"type": "gesture_check", "phase": "done", "result": result.to_dict()})
        finally:
            with self._check_lock:
                self._check = None

    @property
    def checking(self) -> bool:
        """Whether a nod check is under way."""
        return self._check is not None

    def state(self) -> dict[str, Any]:
        if self.failure:
            state = "failed"
        elif self.engine.stopped.is_set():
            state = "stopping" if self.robot_stopping else "stopped"
        else:
            state = "paused" if self.engine.paused else "running"
        asking = self.channel.asking
        return {
            "id": self.id,
            "user_id": self.user_id,
            "catalog": self.catalog.name,
            "mode": self.mode,
            "state": state,
            "asking": asking.id if asking else None,
            "proposal": self.channel.proposal,
            "proposal_text": asking.proposal if asking else None,
            "robot": self.robot.state(),
            "robot_name": self.robot_name,
            "failure": self.failure,
            "study": self.study.public() if self.study is not None else None,
            "answering": self.channel.settings.to_dict(),
            "seconds_left": self.channel.seconds_left(),
            "checking": self.checking,
            "camera": self.camera_status(),
        }
