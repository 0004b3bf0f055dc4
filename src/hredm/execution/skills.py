"""Skills and the executor: each catalog behavior names its execution as a sequence of skills.

In a catalog file, ``execution`` is a list of one-key mappings::

    execution:
      - navigate: dining_table                                # go to a place
      - speak: Your meal is ready at the table.               # say a sentence
      - wait: 5                                               # wait (seconds)
      - fetch: {item: water, from: kitchen, to: user_seat}    # go, pick up, bring to a place, hand over
      - keep_distance: {from: user_seat, distance: 2.5}       # stand that far from a place, facing it
      - play_audio: {name: music, seconds: 30}                # play a sound (logged in the simulation)

The :class:`Executor` runs the sequence on any :class:`~hredm.execution.tasks.Navigator` and reports an
:class:`ExecutionOutcome`. It runs only what it is given: consent is the caller's job (the interaction loop).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hredm.catalogs import Behavior, Catalog
from hredm.errors import DataFileError
from hredm.execution.house import House, Pose
from hredm.execution.planner import GridPlanner, PlanningError, path_length
from hredm.execution.robot import SimulatedRobot
from hredm.execution.speech import Speaker
from hredm.execution.tasks import Navigator, TaskResult

if TYPE_CHECKING:
    from hredm.execution.bus.navigator import BusNavigator

HANDOVER_DISTANCE = 0.7  # metres from a place when something is handed to the person there
PICK_SECONDS = 3.0
STOP_GRACE = 0.3
"""Seconds a stopped goal on the bus waits for the robot to report its end: a robot that answers does so within
milliseconds; one that does not is cancelled on in the background, while the session ends (and its console's stop
is answered) without waiting for it."""


@dataclass(frozen=True)
class Navigate:
    place: str


@dataclass(frozen=True)
class Speak:
    text: str


@dataclass(frozen=True)
class Wait:
    seconds: float


@dataclass(frozen=True)
class Fetch:
    item: str
    source: str
    target: str


@dataclass(frozen=True)
class KeepDistance:
    place: str
    distance: float


@dataclass(frozen=True)
class PlayAudio:
    name: str
    seconds: float = 30.0


Skill = Navigate | Speak | Wait | Fetch | KeepDistance | PlayAudio


@dataclass(frozen=True)
class StepRecord:
    """One skill as it ran."""

    skill: str
    result: TaskResult
    seconds: float
    detail: str = ""


@dataclass
class ExecutionOutcome:
    """What happened when a behavior was executed."""

    behavior: str
    place: str | None
    result: TaskResult = TaskResult.UNKNOWN
    reason: str = ""
    steps: list[StepRecord] = field(default_factory=list)
    path_length: float = 0.0
    seconds: float = 0.0

    @property
    def succeeded(self) -> bool:
        return self.result is TaskResult.SUCCEEDED

    def to_dict(self) -> dict[str, Any]:
        return {
            "behavior": self.behavior,
            "place": self.place,
            "reached": self.succeeded,
            "result": self.result.value,
            "reason": self.reason,
            "path_length": round(self.path_length, 3),
            "simulated_seconds": round(self.seconds, 2),
            "steps": [
                {"skill": s.skill, "result": s.result.value, "seconds": round(s.seconds, 2), "detail": s.detail}
                for s in self.steps
            ],
        }


def parse_execution(behavior: Behavior, source: Path | None = None) -> list[Skill]:
    """The skills of a behavior's ``execution`` field.

    Raises:
        DataFileError: Naming the catalog file and the field when the list is missing or malformed.
    """
    path = source or Path(f"<catalog behavior {behavior.id}>")
    where = f"behavior {behavior.id!r}: field 'execution'"
    if not isinstance(behavior.execution, list) or not behavior.execution:
        raise DataFileError(path, f"{where}: expected a list of skills (navigate, speak, wait, fetch, ...)")
    return [_skill(path, f"{where}[{i}]", item) for i, item in enumerate(behavior.execution)]


def destination(skills: list[Skill]) -> str | None:
    """The last place the skills send the robot to (the behavior's place in ``result.json``)."""
    places = [place for skill in skills for place in _places_of(skill)[-1:]]
    return places[-1] if places else None


def check_catalog(catalog: Catalog, house: House) -> dict[str, list[Skill]]:
    """Parse every behavior's execution and check that its places exist in ``house``.

    Raises:
        DataFileError: For the first behavior with a bad execution or an unknown place.
    """
    parsed = {}
    for behavior in catalog.behaviors:
        skills = parse_execution(behavior, catalog.path)
        for skill in skills:
            for place in _places_of(skill):
                if place not in house.places:
                    raise DataFileError(
                        catalog.path or Path(catalog.name),
                        f"behavior {behavior.id!r}: unknown place {place!r}; the house has {', '.join(house.places)}",
                    )
        parsed[behavior.id] = skills
    return parsed


class Executor:
    """Runs skills on a robot.

    Args:
        navigator: The robot (simulated, or a real one behind the bus).
        speaker: Who speaks for the robot.
        house: The map and places (for planning approach poses).
        tick: Advances time a little: a simulated robot's ``step``, or a short sleep for a real one.
        now: The robot's clock in seconds.
        where: The robot's current pose.
        odometer: Metres the robot has travelled (for the outcome's path length); none: 0.
    """

    def __init__(
        self,
        navigator: Navigator,
        speaker: Speaker,
        house: House,
        tick: Callable[[], None],
        now: Callable[[], float],
        where: Callable[[], Pose],
        odometer: Callable[[], float] = lambda: 0.0,
    ) -> None:
        self.navigator, self.speaker, self.house = navigator, speaker, house
        self.tick, self.now, self.where, self.odometer = tick, now, where, odometer
        self.planner = GridPlanner(house.map)
        self.played: list[str] = []
        self.stop: threading.Event | None = None
        """Set: the behavior ends now (no further skill, no goal sent, waits cut short), ``CANCELED``."""
        self.stop_grace: float | None = None
        """Seconds a stopped goal waits for the robot to report its end before the behavior ends without it (the
        navigator goes on cancelling it); ``None``: until the robot reports it (or falls silent)."""

    @property
    def stopped(self) -> bool:
        return self.stop is not None and self.stop.is_set()

    @classmethod
    def for_simulated(
        cls, robot: SimulatedRobot, speaker: Speaker, house: House, tick: Callable[[], None] | None = None
    ) -> Executor:
        """An executor driving a simulated robot in simulated time; ``tick`` (which must step the robot) may add
        work to every step, such as recording or pacing."""
        return cls(
            robot, speaker, house, tick or robot.step, lambda: robot.clock, lambda: robot.pose, lambda: robot.odometer
        )

    @classmethod
    def for_bus(cls, navigator: BusNavigator, speaker: Speaker, house: House) -> Executor:
        """An executor driving a robot across the bus, in real time."""
        start = time.monotonic()

        def where() -> Pose:
            return navigator.pose or house.places.get("home", next(iter(house.places.values()))).pose

        executor = cls(
            navigator,
            speaker,
            house,
            lambda: navigator.wait(0.05),
            lambda: time.monotonic() - start,
            where,
            lambda: navigator.odometer,
        )
        executor.stop_grace = STOP_GRACE  # a stop never waits on a robot that does not answer
        return executor

    def execute(self, behavior: Behavior, skills: list[Skill]) -> ExecutionOutcome:
        """Run ``skills`` in order; stop at the first that fails. The outcome names the failing skill and why."""
        outcome = ExecutionOutcome(behavior.id, destination(skills))
        start, distance0 = self.now(), self.odometer()
        for skill in skills:
            began = self.now()
            result, detail = (TaskResult.CANCELED, "stopped") if self.stopped else self._run(skill)
            outcome.steps.append(StepRecord(_describe(skill), result, self.now() - began, detail))
            if result is not TaskResult.SUCCEEDED:
                outcome.result, outcome.reason = result, f"{_describe(skill)}: {detail}"
                break
        else:
            outcome.result = TaskResult.SUCCEEDED
        outcome.seconds = self.now() - start
        outcome.path_length = self.odometer() - distance0
        return outcome

    def _run(self, skill: Skill) -> tuple[TaskResult, str]:
        if isinstance(skill, Navigate):
            return self._go(self.house.place(skill.place).pose)
        if isinstance(skill, Speak):
            self.speaker.speak(skill.text)
            return TaskResult.SUCCEEDED, skill.text
        if isinstance(skill, Wait):
            waited = self._wait(skill.seconds)
            return waited, f"{skill.seconds:g} s" if waited is TaskResult.SUCCEEDED else "stopped"
        if isinstance(skill, PlayAudio):
            self.played.append(skill.name)
            waited = self._wait(skill.seconds)
            return waited, f"{skill.name} for {skill.seconds:g} s" if waited is TaskResult.SUCCEEDED else "stopped"
        if isinstance(skill, KeepDistance):
            pose = self.approach(skill.place, skill.distance)
            return (
                self._go(pose) if pose else (TaskResult.FAILED, f"no free spot {skill.distance} m from {skill.place}")
            )
        return self._fetch(skill)

    def _fetch(self, skill: Fetch) -> tuple[TaskResult, str]:
        result, detail = self._go(self.house.place(skill.source).pose)
        if result is not TaskResult.SUCCEEDED:
            return result, f"going to {skill.source}: {detail}"
        if self._wait(PICK_SECONDS) is not TaskResult.SUCCEEDED:
            return TaskResult.CANCELED, "stopped"
        pose = self.approach(skill.target, HANDOVER_DISTANCE)
        if pose is None:
            return TaskResult.FAILED, f"no free spot beside {skill.target}"
        result, detail = self._go(pose)
        if result is not TaskResult.SUCCEEDED:
            return result, f"bringing the {skill.item} to {skill.target}: {detail}"
        self.speaker.speak(f"Here is your {skill.item}.")
        return TaskResult.SUCCEEDED, f"{skill.item} from {skill.source} to {skill.target}"

    def approach(self, place: str, distance: float) -> Pose | None:
        """A safe pose ``distance`` metres from ``place``, facing it, nearest (by path) to the robot."""
        centre, here = self.house.place(place).pose, self.where()
        best: tuple[float, Pose] | None = None
        for k in range(24):
            angle = 2 * math.pi * k / 24
            x, y = centre.x + distance * math.cos(angle), centre.y + distance * math.sin(angle)
            if not self.planner.is_safe(x, y):
                continue
            pose = Pose(x, y, math.atan2(centre.y - y, centre.x - x))
            try:
                length = path_length(self.planner.plan(here, pose))
            except PlanningError:
                continue
            if best is None or length < best[0]:
                best = (length, pose)
        return best[1] if best else None

    def _go(self, goal: Pose) -> tuple[TaskResult, str]:
        """Drive to ``goal``. A robot that does not answer (gone, or never there) gives ``UNKNOWN``, not
        ``FAILED``: nothing is known to have been done, so nothing is recorded as executed."""
        if self.stopped:
            return TaskResult.CANCELED, "stopped"
        if not self.navigator.submit(goal):
            if self.stopped:  # the stop came while the goal was sent (it is cancelled, if it got there)
                return TaskResult.CANCELED, "stopped"
            lost = getattr(self.navigator, "lost", False)
            return (TaskResult.UNKNOWN if lost else TaskResult.FAILED), self.navigator.last_error or "goal rejected"
        stopped_at = None
        while not self.navigator.is_complete():
            self.tick()
            if self.stopped and self.stop_grace is not None:
                stopped_at = stopped_at or time.monotonic()
                if time.monotonic() - stopped_at >= self.stop_grace:
                    return TaskResult.CANCELED, "stopped; the robot has not confirmed it yet (still cancelling)"
        result = self.navigator.result()
        if result is TaskResult.FAILED and getattr(self.navigator, "lost", False):
            return TaskResult.UNKNOWN, self.navigator.last_error
        return result, self.navigator.last_error if result is TaskResult.FAILED else f"at ({goal.x:.2f}, {goal.y:.2f})"

    def _wait(self, seconds: float) -> TaskResult:
        end = self.now() + seconds
        while self.now() < end:
            if self.stopped:
                return TaskResult.CANCELED
            self.tick()
        return TaskResult.SUCCEEDED


def _skill(path: Path, where: str, item: object) -> Skill:
    if not isinstance(item, dict) or len(item) != 1:
        raise DataFileError(path, f"{where}: expected one skill as a one-key mapping, got {item!r}")
    ((name, value),) = item.items()
    try:
        if name == "navigate":
            return Navigate(_text(value))
        if name == "speak":
            return Speak(_text(value))
        if name == "wait":
            return Wait(_seconds(value))
        if name == "fetch":
            return Fetch(_text(value["item"]), _text(value["from"]), _text(value["to"]))
        if name == "keep_distance":
            return KeepDistance(_text(value["from"]), _seconds(value["distance"]))
        if name == "play_audio":
            return PlayAudio(_text(value["name"]), _seconds(value.get("seconds", 30.0)))
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        raise DataFileError(path, f"{where}: malformed {name!r} skill ({exc!s}): {value!r}") from None
    expected = "navigate, speak, wait, fetch, keep_distance or play_audio"
    raise DataFileError(path, f"{where}: unknown skill {name!r}; expected {expected}")


def _text(value: object) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError("expected a non-empty string")
    return value.strip()


def _seconds(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value < 3600:
        raise ValueError("expected a number from 0 to 3600")
    return float(value)


def _places_of(skill: Skill) -> list[str]:
    if isinstance(skill, Navigate | KeepDistance):
        return [skill.place]
    if isinstance(skill, Fetch):
        return [skill.source, skill.target]
    return []


def _describe(skill: Skill) -> str:
    if isinstance(skill, Navigate):
        return f"navigate to {skill.place}"
    if isinstance(skill, Speak):
        return "speak"
    if isinstance(skill, Wait):
        return "wait"
    if isinstance(skill, Fetch):
        return f"fetch {skill.item}"
    if isinstance(skill, KeepDistance):
        return f"keep {skill.distance:g} m from {skill.place}"
    return f"play {skill.name}"
