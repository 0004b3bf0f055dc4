"""The user's side of the loop: a simulated user (the paper's simulation mode), or a person at the console."""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from hredm.catalogs import Behavior, Catalog
from hredm.decision.users import UserModel
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError
from hredm.interaction.engine import Consent, Reading

ENTERED = "entered"
"""The reason of a reading a person entered (a button, a simulated user's emotion), not perceived."""


class SimulatedUser:
    """A :class:`~hredm.decision.users.UserModel` answering the robot: it "inputs its current emotion" (the
    paper's simulation mode, Section IV.C), accepts proposals with the model's probabilities, and changes emotion
    after an executed behavior as the model says. After happiness its next mood is drawn uniformly.

    Args:
        user: The simulated user's model.
        catalog: The behaviors it reacts to.
        rng: Its randomness.
        emotion: Its first emotion (uniform if ``None``).
    """

    def __init__(self, user: UserModel, catalog: Catalog, rng: np.random.Generator, emotion: Emotion | None = None):
        self.catalog, self.rng = catalog, rng
        self.transitions = user.transition_matrix(catalog)
        self.acceptance = user.acceptance(catalog)
        self.emotion = emotion if emotion is not None else Emotion(int(rng.integers(len(EMOTIONS))))
        self._seen_happy = False

    def observe(self, timeout: float) -> Reading:
        if self._seen_happy and self.emotion is GOAL:  # the loop has seen the goal: a new mood
            self.emotion = Emotion(int(self.rng.integers(len(EMOTIONS))))
        self._seen_happy = self.emotion is GOAL
        return Reading(self.emotion, 1.0, ENTERED)

    def ask(self, behavior: Behavior, timeout: float) -> tuple[Consent, str]:
        p = self.acceptance[self.emotion, self.catalog.index(behavior.id)]
        return (Consent.ACCEPTED if self.rng.random() < p else Consent.DECLINED), "simulated"

    def executed(self, behavior: Behavior) -> None:
        p = self.transitions[self.emotion, self.catalog.index(behavior.id)]
        self.emotion = Emotion(int(self.rng.choice(len(EMOTIONS), p=p)))


class ConsoleUser:
    """A person at the console: emotions come from the camera (perception) or from buttons (simulation mode);
    consent from Accept/Decline clicks or a nod/shake. Thread-safe: the service pushes, the loop waits.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._reading: Reading | None = None
        self._fresh = False
        self._answer: tuple[bool, str] | None = None
        self._asking: Behavior | None = None
        self._proposal = 0  # the id of the latest proposal offered; an answer must name it
        self._closed = False

    def push_reading(self, reading: Reading) -> None:
        """A new emotion reading (a perception result, or an emotion button). An emotion the caregiver entered
        that the loop has not seen yet is not replaced by a perception reading: the camera's next frame must not
        undo a click (the browser test lost it to a confident camera one time in a few)."""
        with self._cond:
            entered_unseen = self._fresh and self._reading is not None and self._reading.reason == ENTERED
            if entered_unseen and reading.reason != ENTERED:
                return
            self._reading, self._fresh = reading, True
            self._cond.notify_all()

    def set_emotion(self, emotion: Emotion) -> None:
        self.push_reading(Reading(emotion, 1.0, ENTERED))

    def answer(self, accept: bool, via: str, proposal: int | None = None) -> bool:
        """The user's yes or no to the proposal being asked; False if nothing is being asked, or if ``proposal``
        names another one (an answer meant for an earlier proposal never answers a later one). Only ``True``
        itself is a yes. ``proposal=None`` answers whatever is asked: for nods and shakes seen while it is asked."""
        with self._cond:
            if self._asking is None or (proposal is not None and proposal != self._proposal):
                return False
            if self._answer is None:  # the first answer counts
                self._answer = (accept is True, via)
                self._cond.notify_all()
            return True

    @property
    def asking(self) -> Behavior | None:
        return self._asking

    @property
    def proposal(self) -> int | None:
        """The id of the proposal being asked, or ``None``."""
        return self._proposal if self._asking is not None else None

    def observe(self, timeout: float) -> Reading:
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self._fresh:
                left = deadline - time.monotonic()
                if left <= 0 or self._closed:
                    return Reading(None, 0.0, "no emotion input")
                self._cond.wait(left)
            self._fresh = False
            assert self._reading is not None  # set together with _fresh
            return self._reading

    def offer(self, behavior: Behavior) -> int:
        """The proposal is about to be shown: from now on an answer naming its id (the one returned, sent with the
        ``proposal`` event) answers it, even before :meth:`ask`."""
        with self._cond:
            self._proposal += 1
            self._asking, self._answer = behavior, None
            return self._proposal

    def ask(self, behavior: Behavior, timeout: float) -> tuple[Consent, str]:
        deadline = time.monotonic() + timeout
        with self._cond:
            if self._asking is not behavior:  # not offered first: answers count from now
                self._proposal += 1
                self._asking, self._answer = behavior, None
            try:
                while self._answer is None:
                    left = deadline - time.monotonic()
                    if left <= 0 or self._closed:
                        return Consent.TIMEOUT, "timeout"
                    self._cond.wait(left)
                accept, via = self._answer
                return (Consent.ACCEPTED if accept else Consent.DECLINED), via
            finally:
                self._asking = None

    def executed(self, behavior: Behavior) -> None:
        # The person's next emotion is observed, not predicted: a reading from before the behavior is stale.
        self.forget_readings()

    def forget_readings(self) -> None:
        """The robot acted (or tried to): a reading from before is stale; only a newer one is observed."""
        with self._cond:
            self._fresh = False

    def close(self) -> None:
        """The session ends: a waiting loop sees no input and no answer, at once."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()


class FaceShowingUser:
    """A simulated user whose emotion the robot has to *see*: each observation shows the recogniser a real face
    crop of the user's true emotion (from an image-folder set such as FER2013), and the loop gets what the
    recogniser reads, ``uncertain`` below ``threshold``.

    Args:
        user: The simulated user (its true emotion, answers and reactions).
        faces: Face crops per emotion.
        recognizer: Anything with ``predict(list_of_images) -> N×5 probabilities``.
        rng: Which face is shown.
        threshold: Confidence below which the reading is uncertain.
    """

    def __init__(
        self,
        user: SimulatedUser,
        faces: dict[Emotion, list[np.ndarray]],
        recognizer: Any,
        rng: np.random.Generator,
        threshold: float = 0.45,
    ) -> None:
        missing = [e.label for e in EMOTIONS if not faces.get(e)]
        if missing:
            raise ConfigError(f"no face images for {', '.join(missing)}")
        self.user, self.faces, self.recognizer, self.rng, self.threshold = user, faces, recognizer, rng, threshold
        self.shown = 0
        self.correct = 0

    def observe(self, timeout: float) -> Reading:
        truth = self.user.observe(timeout).emotion
        assert truth is not None  # a simulated user always knows its emotion
        pool = self.faces[truth]
        probabilities = self.recognizer.predict([pool[int(self.rng.integers(len(pool)))]])[0]
        seen = Emotion(int(np.argmax(probabilities)))
        self.shown += 1
        self.correct += seen is truth
        confidence = float(probabilities.max())
        if confidence < self.threshold:
            return Reading(None, confidence, f"uncertain face (best {seen.label} at {confidence:.2f})")
        return Reading(seen, confidence, f"face read as {seen.label} (truly {truth.label})")

    def ask(self, behavior: Behavior, timeout: float) -> tuple[Consent, str]:
        return self.user.ask(behavior, timeout)

    def executed(self, behavior: Behavior) -> None:
        self.user.executed(behavior)
