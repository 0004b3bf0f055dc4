"""The interaction loop (Figs. 4 and 14): observe → choose → propose → consent → execute → observe → reward → learn.

One :class:`InteractionEngine` serves the service, the demo and the study. It talks to the user through a
:class:`UserChannel` (a simulated user, or the console and camera) and to the robot through a
:class:`RobotAdapter` (the simulated house, or the Zenoh bus). Rules it keeps:

- Nothing is executed without the user's acceptance; a decline or a timeout is recorded, is learned from (the
  emotion stayed, eq. (5)), and that behavior is not proposed again at once in the same emotion (the next
  proposal there is another one).
- An uncertain emotion (no face, low confidence, no input) leads to waiting, never to acting on a guess.
- A caregiver can pause or stop at any moment; stopping cancels the robot's task.
- Every interaction is committed to memory with the model version it produced, atomically.
"""

from __future__ import annotations

import enum
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hredm.catalogs import Behavior, Catalog
from hredm.decision.models import DecisionModel, load_model, new_model, values_table
from hredm.decision.personal import PopulationPrior
from hredm.decision.qlearning import QLearningConfig, get_preset
from hredm.decision.qtable import QTable
from hredm.emotions import GOAL, Emotion
from hredm.errors import ConflictError, HredmError
from hredm.execution.skills import ExecutionOutcome
from hredm.execution.speech import Speaker
from hredm.memory.store import Interaction, Memory

Event = dict[str, Any]
STOPPED = "stopped"
UNANSWERED = (STOPPED, "unclear")
"""How a proposal the user did not answer ends (the ``consent_via`` it is recorded with): the caregiver stopped the
session, or every answer was unclear. Neither is learned as a no."""


class Consent(enum.Enum):
    ACCEPTED = "accepted"
    DECLINED = "declined"
    TIMEOUT = "timeout"  # counts as no


@dataclass(frozen=True)
class Reading:
    """The user's emotion as the loop sees it: ``emotion`` is ``None`` when uncertain, with ``reason``."""

    emotion: Emotion | None
    confidence: float
    reason: str = ""


class UserChannel(Protocol):
    """How the loop perceives and asks the user."""

    def observe(self, timeout: float) -> Reading: ...

    def ask(self, behavior: Behavior, timeout: float) -> tuple[Consent, str]: ...

    def executed(self, behavior: Behavior) -> None: ...


class RobotAdapter(Protocol):
    """Carries out an accepted behavior; stops (cancels) when ``stop`` is set."""

    def execute(self, behavior: Behavior, stop: threading.Event) -> ExecutionOutcome: ...


@dataclass(frozen=True)
class LoopConfig:
    """Attributes:
    preset: Q-learning hyperparameters of the online updates (``online``; ``paper`` for the paper's).
    consent_timeout: Seconds to wait for a yes or no; silence is a no.
    observe_timeout: Seconds to wait for an emotion reading before reporting that the loop waits.
    after_timeout: Seconds to wait for the emotion after an executed behavior (the reward); without one the
        interaction is recorded but not learned from.
    """

    preset: str = "online"
    consent_timeout: float = 20.0
    observe_timeout: float = 10.0
    after_timeout: float = 60.0


class InteractionEngine:
    """The loop for one user and one catalog.

    Args:
        memory: Where the user's model and interactions live.
        user_id: The served user (must exist and have consented to be served).
        catalog: The behaviors.
        channel: The user's side.
        robot: The robot's side.
        speaker: Speaks proposals (the console also speaks them in the browser).
        config: Timeouts and the learning preset.
        rng: Exploration randomness and a fresh model's initial values.
        on_event: Called with every event (dicts with a ``type``), for the console.
        session_mode: Recorded with the session (``simulation`` or ``camera``).
        prior: The population prior a new user of the ``bayes`` learner starts from.
        model: A decision model to use instead of the user's stored or new one.
        robot_name: The named robot of a fleet this session drives (recorded with the session: one session per
            robot).
        study_condition: The study condition this session runs (recorded with the session; the study's report
            reads it). A blinded session emits no ``model`` events: the participant's console must not tell the
            conditions apart by their values.
    """

    def __init__(
        self,
        memory: Memory,
        user_id: str,
        catalog: Catalog,
        channel: UserChannel,
        robot: RobotAdapter,
        speaker: Speaker,
        *,
        config: LoopConfig | None = None,
        rng: np.random.Generator | None = None,
        on_event: Callable[[Event], None] | None = None,
        session_mode: str = "simulation",
        prior: PopulationPrior | None = None,
        model: DecisionModel | None = None,
        robot_name: str | None = None,
        study_condition: str | None = None,
    ) -> None:
        user = memory.user(user_id)
        if not user.consent:
            raise ConflictError(f"user {user_id} has not consented to be served; set their consent first")
        self.memory, self.user_id, self.catalog = memory, user_id, catalog
        self.channel, self.robot, self.speaker = channel, robot, speaker
        self.config = config or LoopConfig()
        self.learning: QLearningConfig = get_preset(self.config.preset)
        self.rng = rng or np.random.default_rng()
        self.on_event = on_event or (lambda event: None)
        stored = memory.stored_model(user_id, catalog)
        if model is not None:  # given by the caller (the study's conditions)
            self.model = model
        elif stored is not None and stored.kind == user.learner:
            self.model = load_model(stored.document, catalog, self.learning, self.rng, f"model of {user_id}")
        else:  # a new user, or one who switched learner: a fresh model (a `bayes` one starts from the prior)
            self.model = new_model(user.learner, catalog, self.learning, self.rng, prior)
        self.blinded = study_condition is not None
        self.session_id = memory.start_session(user_id, session_mode, robot_name, study_condition)
        self._declined: dict[Emotion, int] = {}  # per emotion, the behavior declined last
        self._at_goal = False
        self._acting = False  # from an accepted answer until its interaction is recorded
        self._running = threading.Event()
        self._running.set()
        self.stopped = threading.Event()

    # -- control ---------------------------------------------------------------------------------------------

    def pause(self) -> str | None:
        """Pause: no new proposal, and the open one waits (its clock stopped, no answer taken) until
        :meth:`resume`. Returns why the open proposal is not paused (it was answered first), or ``None``."""
        if self.stopped.is_set():
            return None
        pause = getattr(self.channel, "pause", None)  # a live channel holds the open proposal
        note = pause() if pause is not None else None
        if note is None and self._acting:
            note = "the robot carries out a behavior the user accepted before the pause: Stop stops it"
        self._running.clear()
        self._emit("state", state="paused", **({"note": note} if note else {}))
        return note

    def resume(self) -> None:
        if self.stopped.is_set():  # a stopped session stays stopped
            return
        self._running.set()
        self._emit("state", state="running")
        resume = getattr(self.channel, "resume", None)
        if resume is not None:
            resume()

    def stop(self) -> None:
        """Stop now: a running robot task is cancelled and no further proposal is made."""
        self.stopped.set()
        self._running.set()
        self._emit("state", state="stopped")

    @property
    def paused(self) -> bool:
        return not self._running.is_set()

    def close(self) -> None:
        self.memory.end_session(self.session_id)

    def _wait_if_paused(self) -> bool:
        """Block while paused; False once stopped."""
        while not self._running.wait(0.1):
            if self.stopped.is_set():
                return False
        return not self.stopped.is_set()

    # -- the loop --------------------------------------------------------------------------------------------

    def table(self) -> QTable:
        """The user's current model as a Q-table (the expected-value view for a learner other than the paper's)."""
        return values_table(self.model)

    def run(self, max_interactions: int, until_happy: bool = True, max_waits: int = 100) -> list[Interaction]:
        """Interact until the user is happy (if ``until_happy``), ``max_interactions`` are done, or stopped."""
        done: list[Interaction] = []
        waits = 0
        while len(done) < max_interactions and not self.stopped.is_set() and waits < max_waits:
            record = self.step()
            if record is None:
                waits += 1
                continue
            done.append(record)
            if until_happy and record.emotion_after == GOAL.label:
                break
        return done

    def step(self) -> Interaction | None:
        """One interaction; ``None`` when it only waited (uncertain emotion, user already happy, paused, stopped).

        A user who is happy is the loop's goal (Section IV.C): the robot proposes nothing until the emotion changes.
        """
        if not self._wait_if_paused():
            return None
        before = self.channel.observe(self.config.observe_timeout)
        if self.paused:  # paused while it waited: by the time it resumes, this reading is stale (nothing is proposed)
            return None
        self._emit("observation", **_reading(before))
        if before.emotion is None:
            self._emit("waiting", reason=before.reason or "uncertain emotion")
            return None
        state = before.emotion
        if state is GOAL:  # the goal of the loop: nothing to propose until the emotion changes
            if not self._at_goal:  # said once, not for every camera frame that still shows a happy face
                self._emit("goal", emotion=state.label)
            self._at_goal = True
            return None
        self._at_goal = False
        action = self._choose(state)
        behavior = self.catalog.behaviors[action]
        # A live channel takes answers from the moment it shows the proposal, and only answers that name its id,
        # which the proposal event carries (so no answer meant for an earlier proposal, or sent blind, counts).
        offer = getattr(self.channel, "offer", None)
        proposal = offer(behavior) if offer is not None else None
        self._emit(
            "proposal",
            id=proposal,
            behavior=behavior.id,
            name=behavior.name,
            text=behavior.proposal,
            emotion=state.label,
            answer_seconds=getattr(self.channel, "answer_seconds", self.config.consent_timeout),
        )
        self.speaker.speak(behavior.proposal)
        consent, via = self.channel.ask(behavior, self.config.consent_timeout)
        if self.stopped.is_set():
            # Stopped while the proposal was open: whatever came of it lapses (the caregiver stepped in); it is
            # recorded as stopped and learned as nobody's answer.
            consent, via = Consent.TIMEOUT, STOPPED
        self._emit("consent", behavior=behavior.id, consent=consent.value, via=via)
        if consent is not Consent.ACCEPTED:
            if via in UNANSWERED:
                return self._unanswered_record(state, before, behavior, via)
            return self._declined_record(state, before, action, behavior, via)
        self._acting = True
        try:
            return self._act(state, before, action, behavior, via)
        finally:
            self._acting = False

    def _act(self, state: Emotion, before: Reading, action: int, behavior: Behavior, via: str) -> Interaction | None:
        """Carry out an accepted behavior, wait for the emotion after it (the reward), learn and record."""
        self._declined.clear()
        refusal = self._refusal()
        if refusal is not None:  # consent withdrawn, or the session lost, since the loop began: the robot stays
            self._emit("refused", behavior=behavior.id, reason=refusal)
            self.stop()
            return None
        outcome = self.robot.execute(behavior, self.stopped)
        # Before the outcome is shown, so that what the user says after seeing it is not taken for stale: a live
        # channel drops the readings from before the robot acted (whatever the outcome), and the user reacts.
        forget = getattr(self.channel, "forget_readings", None)
        if forget is not None:
            forget()
        if outcome.succeeded:
            self.channel.executed(behavior)
        self._emit("outcome", **outcome.to_dict())
        executed = outcome.result.value in ("succeeded", "failed")
        stopped = self.stopped.is_set()
        if not stopped:  # the reward waits on the emotion after the behavior: say so (simulation mode asks for it)
            self._emit("after", behavior=behavior.id, seconds=self.config.after_timeout)
        after = Reading(None, 0.0, "stopped") if stopped else self.channel.observe(self.config.after_timeout)
        self._emit("observation", **_reading(after))
        reward = None
        if outcome.succeeded:
            reward = self.model.learn(state, action, True, after.emotion)
        after_label = after.emotion.label if after.emotion is not None else None
        record = self._interaction(
            state, before, behavior, True, via, executed, outcome.result.value, after_label, reward
        )
        return self._commit(record, learned=reward is not None)

    def _choose(self, state: Emotion) -> int:
        return self.model.choose(state, self.rng, self._declined.get(state))

    def _unanswered_record(self, state: Emotion, before: Reading, behavior: Behavior, via: str) -> Interaction:
        """A proposal that got no answer of the user's (stopped, or only unclear answers): recorded, not learned,
        and not taken for a no (a swaying head or a stop must not teach the robot declines nobody gave)."""
        record = self._interaction(state, before, behavior, False, via, False, "unanswered", None, None)
        return self._commit(record, learned=False)

    def _declined_record(
        self, state: Emotion, before: Reading, action: int, behavior: Behavior, via: str
    ) -> Interaction:
        self._declined[state] = action
        # Nothing was done, so the emotion stayed: the model learns from the no (the paper's, as eq. (5)'s reward
        # for staying in it).
        reward = self.model.learn(state, action, False, None)
        record = self._interaction(state, before, behavior, False, via, False, "declined", state.label, reward)
        return self._commit(record, learned=True)

    def _interaction(
        self,
        state: Emotion,
        before: Reading,
        behavior: Behavior,
        accepted: bool,
        via: str,
        executed: bool,
        outcome: str,
        after: str | None,
        reward: float | None,
    ) -> Interaction:
        return Interaction(
            self.user_id,
            self.session_id,
            state.label,
            before.confidence,
            behavior.id,
            accepted,
            via,
            executed,
            outcome,
            after,
            reward,
        )

    def _commit(self, record: Interaction, learned: bool) -> Interaction:
        stored = self.memory.record(record, self.model if learned else None)
        self._emit("interaction", **stored.to_dict())
        if learned and not self.blinded:
            self._emit("model", values=self.model.values().round(4).tolist(), version=stored.model_version)
        return stored

    def _refusal(self) -> str | None:
        """Why the robot must not act now, read from the memory (which other service processes share): the user
        withdrew consent or was deleted there, or this session is no longer this process's. A memory that
        cannot tell is a refusal too."""
        try:
            return self.memory.may_act(self.session_id, self.user_id)
        except HredmError as exc:
            return f"the memory cannot confirm the user's consent now ({exc})"

    def _emit(self, kind: str, **fields: Any) -> None:
        self.on_event({"type": kind, **fields})


def _reading(reading: Reading) -> dict[str, Any]:
    return {
        "emotion": reading.emotion.label if reading.emotion is not None else None,
        "confidence": round(reading.confidence, 3),
        "reason": reading.reason,
    }
