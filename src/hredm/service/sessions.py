"""A live session: the interaction engine in its own thread, the perception of its camera frames, and the
fan-out of its events to the WebSockets watching it."""

from __future__ import annotations

import asyncio
import collections
import threading
import time
from typing import Any

from hredm.catalogs import Catalog
from hredm.decision.personal import PopulationPrior
from hredm.emotions import Emotion
from hredm.execution.bus import BusNavigator, BusSpeaker
from hredm.execution.house import House
from hredm.execution.speech import LogSpeaker
from hredm.interaction.channels import ConsoleUser
from hredm.interaction.engine import InteractionEngine, LoopConfig, Reading
from hredm.interaction.memory import Memory
from hredm.interaction.robots import BusRobot, HouseRobot
from hredm.perception.gestures import Gesture
from hredm.perception.pipeline import PerceptionPipeline
from hredm.perception.sources import Frame, SourceError, decode_image
from hredm.recognition.recognizer import EmotionRecognizer


class Session:
    """One user's session: ``simulation`` (emotions from buttons, the paper's simulation mode) or ``camera``."""

    def __init__(
        self,
        memory: Memory,
        user_id: str,
        catalog: Catalog,
        house: House,
        mode: str,
        speedup: float,
        consent_timeout: float,
        recognizer: EmotionRecognizer | None = None,
        prior: PopulationPrior | None = None,
        navigator: BusNavigator | None = None,
    ) -> None:
        self.user_id, self.catalog, self.mode, self.memory = user_id, catalog, mode, memory
        self.channel = ConsoleUser()
        self.history: collections.deque[dict[str, Any]] = collections.deque(maxlen=200)
        self._subscribers: set[tuple[asyncio.AbstractEventLoop, asyncio.Queue[dict[str, Any]]]] = set()
        self._lock = threading.Lock()
        self.navigator = navigator
        self.robot: HouseRobot | BusRobot
        # The browser speaks proposals too; a robot on the Zenoh bus says them and the skills' sentences itself.
        self.speaker = LogSpeaker() if navigator is None else BusSpeaker(navigator)
        if navigator is None:
            self.robot = HouseRobot(house, catalog, self.speaker, on_feedback=self._robot_moved, speedup=speedup)
        else:
            self.robot = BusRobot(navigator, house, catalog, self.speaker, on_feedback=self._robot_moved)
        config = LoopConfig(consent_timeout=consent_timeout, observe_timeout=1.0, after_timeout=120.0)
        self.engine = InteractionEngine(
            memory,
            user_id,
            catalog,
            self.channel,
            self.robot,
            self.speaker,
            config=config,
            on_event=self.publish,
            session_mode=mode,
            prior=prior,
        )
        self.id = self.engine.session_id
        self.pipeline = PerceptionPipeline(recognizer) if mode == "camera" else None
        self._started, self._frames = time.monotonic(), 0
        self._thread = threading.Thread(target=self._loop, name=f"session-{self.id}", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        try:
            while not self.engine.stopped.is_set():
                self.engine.step()
        finally:
            self.engine.close()
            self.publish({"type": "state", "state": "ended"})

    def _robot_moved(self, state: dict[str, Any]) -> None:
        self.publish({"type": "robot", **state})

    # -- events ----------------------------------------------------------------------------------------------

    def publish(self, event: dict[str, Any]) -> None:
        """Send an event (from any thread) to every watcher."""
        event = {"session": self.id, **event}
        with self._lock:
            if event["type"] != "robot":
                self.history.append(event)
            watchers = list(self._subscribers)
        for loop, queue in watchers:
            loop.call_soon_threadsafe(queue.put_nowait, event)

    def subscribe(self) -> asyncio.Queue[dict[str, Any]]:
        queue: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
        with self._lock:
            self._subscribers.add((asyncio.get_running_loop(), queue))
        return queue

    def unsubscribe(self, queue: asyncio.Queue[dict[str, Any]]) -> None:
        with self._lock:
            self._subscribers = {s for s in self._subscribers if s[1] is not queue}

    # -- input -----------------------------------------------------------------------------------------------

    def set_emotion(self, emotion: Emotion) -> None:
        self.channel.set_emotion(emotion)

    def answer(self, accept: bool, via: str = "click") -> bool:
        return self.channel.answer(accept, via)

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
        if wait:
            self._thread.join(wait)

    def process_frame(self, jpeg: bytes) -> dict[str, Any]:
        """Perceive one camera frame: faces out as an event; a confident target emotion and nods/shakes in.

        Raises:
            SourceError: If the bytes are not an image.
        """
        if self.pipeline is None:
            raise SourceError("this session is in simulation mode: it takes emotions, not camera frames")
        image = decode_image(jpeg, "camera frame")
        self._frames += 1
        result = self.pipeline.process(Frame(image, time.monotonic() - self._started, self._frames, "browser"))
        self.memory.store_frame(self.user_id, jpeg)  # kept only when the user enabled it for themselves
        target = result.target
        if target.emotion is not None and target.certain:
            self.channel.push_reading(Reading(target.emotion, target.confidence))
            if self.navigator is not None and target.ros4hri is not None:  # ROS4HRI, for the robot's side
                self.navigator.show_expression(str(target.track_id), target.ros4hri, target.confidence)
        for gesture in result.gestures:
            if self.channel.asking is not None:
                self.answer(gesture.gesture is Gesture.NOD, gesture.gesture.value)
        event = {
            "type": "faces",
            "width": int(image.shape[1]),
            "height": int(image.shape[0]),
            "faces": [f.to_dict() for f in result.faces],
            "target": target.to_dict(),
            "gestures": [g.to_dict() for g in result.gestures],
        }
        self.publish(event)
        return event

    def state(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "user_id": self.user_id,
            "catalog": self.catalog.name,
            "mode": self.mode,
            "state": "stopped" if self.engine.stopped.is_set() else "paused" if self.engine.paused else "running",
            "asking": self.channel.asking.id if self.channel.asking else None,
            "robot": self.robot.state(),
        }
