"""The robot's side of the loop: the simulated house (default) or a robot across the Zenoh bus."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from hredm.catalogs import Behavior, Catalog
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.house import House
from hredm.execution.robot import SimulatedRobot
from hredm.execution.skills import ExecutionOutcome, Executor, Skill, check_catalog
from hredm.execution.speech import Speaker

Feedback = Callable[[dict[str, Any]], None]


class HouseRobot:
    """A simulated robot that stays in the house between behaviors.

    Args:
        house: The house.
        catalog: The behaviors it may be asked to execute (checked against the house now).
        speaker: Speaks what the skills say.
        on_feedback: Called with ``{"x", "y", "yaw", "plan", "behavior"}`` about every 0.25 simulated seconds.
        speedup: Simulated seconds per real second (``None``: as fast as possible, for tests and the demo).
    """

    def __init__(
        self,
        house: House,
        catalog: Catalog,
        speaker: Speaker,
        on_feedback: Feedback | None = None,
        speedup: float | None = None,
    ) -> None:
        self.house, self.speaker, self.on_feedback, self.speedup = house, speaker, on_feedback, speedup
        self.skills: dict[str, list[Skill]] = check_catalog(catalog, house)
        start = house.places["home"].pose if "home" in house.places else next(iter(house.places.values())).pose
        self.robot = SimulatedRobot(house.map, start)

    def execute(self, behavior: Behavior, stop: threading.Event) -> ExecutionOutcome:
        robot, every = self.robot, max(1, round(0.25 / self.robot.config.dt))
        steps = 0

        def tick() -> None:
            nonlocal steps
            if stop.is_set():
                robot.cancel()
            robot.step()
            steps += 1
            if self.speedup:
                time.sleep(robot.config.dt / self.speedup)
            if self.on_feedback is not None and steps % every == 0:
                self.on_feedback(self.state(behavior.id))

        executor = Executor.for_simulated(robot, self.speaker, self.house, tick)
        executor.stop = stop
        outcome = executor.execute(behavior, self.skills[behavior.id])
        if self.on_feedback is not None:
            self.on_feedback(self.state(behavior.id))
        return outcome

    def state(self, behavior: str | None = None) -> dict[str, Any]:
        pose = self.robot.pose
        return {
            "x": round(pose.x, 3),
            "y": round(pose.y, 3),
            "yaw": round(pose.yaw, 3),
            "behavior": behavior,
            "plan": [[round(x, 2), round(y, 2)] for x, y in self.robot.plan],
        }


class BusRobot:
    """A robot across the Zenoh bus (the one of ``hredm robot serve``, or a real one speaking the same keys).

    Args:
        navigator: The bus client.
        house: The map and places the robot uses.
        catalog: The behaviors (checked against the house now).
        speaker: Who speaks (a :class:`~hredm.execution.bus.speaker.BusSpeaker` makes the robot say it).
        on_feedback: Called with the robot's reported pose while it works.
    """

    def __init__(
        self,
        navigator: BusNavigator,
        house: House,
        catalog: Catalog,
        speaker: Speaker,
        on_feedback: Feedback | None = None,
    ) -> None:
        self.navigator, self.house, self.speaker, self.on_feedback = navigator, house, speaker, on_feedback
        self.skills = check_catalog(catalog, house)

    def execute(self, behavior: Behavior, stop: threading.Event) -> ExecutionOutcome:
        executor = Executor.for_bus(self.navigator, self.speaker, self.house)
        tick = executor.tick

        def cancelling_tick() -> None:
            if stop.is_set():
                self.navigator.cancel()
            tick()
            if self.on_feedback is not None:
                self.on_feedback(self.state(behavior.id))

        executor.tick = cancelling_tick
        executor.stop = stop
        return executor.execute(behavior, self.skills[behavior.id])

    def state(self, behavior: str | None = None) -> dict[str, Any]:
        """Where the robot is, and (while it drives) the distance and time it says remain (Nav2's feedback); whether
        its action server is on the bus (``present``: the bridge's token, else its answers; ``None``: not known)."""
        pose = self.navigator.pose or self.house.places.get("home", next(iter(self.house.places.values()))).pose
        feedback = self.navigator.feedback() if behavior is not None else None
        remaining = feedback.time_remaining if feedback is not None else None
        return {
            "x": round(pose.x, 3),
            "y": round(pose.y, 3),
            "yaw": round(pose.yaw, 3),
            "behavior": behavior,
            "plan": [],
            "distance_remaining": round(feedback.distance_remaining, 2) if feedback is not None else None,
            "time_remaining": round(remaining, 1) if remaining is not None else None,
            "present": self.navigator.present(),
        }
