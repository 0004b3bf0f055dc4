"""One behavior carried out in the simulated house, start to end, optionally recorded as pictures (Fig. 10)."""

from __future__ import annotations

from dataclasses import dataclass

from hredm.catalogs import Catalog
from hredm.execution.house import House
from hredm.execution.render import EpisodeRecorder
from hredm.execution.robot import RobotConfig, SimulatedRobot
from hredm.execution.skills import ExecutionOutcome, Executor, check_catalog
from hredm.execution.speech import Speaker


@dataclass
class Episode:
    """The outcome and, when recorded, the frames."""

    outcome: ExecutionOutcome
    robot: SimulatedRobot
    recorder: EpisodeRecorder | None


def simulate_behavior(
    house: House,
    catalog: Catalog,
    behavior_id: str,
    speaker: Speaker,
    *,
    start: str = "home",
    label: str = "",
    record: bool = True,
    config: RobotConfig | None = None,
) -> Episode:
    """Propose ``behavior_id`` aloud, then execute its skills with a simulated robot starting at ``start``.

    The caller has the user's consent already: this runs what it is given.

    Raises:
        ConfigError: For an unknown behavior or place.
        DataFileError: If the catalog's executions are malformed or name places the house lacks.
    """
    behavior = catalog.behavior(behavior_id)
    skills = check_catalog(catalog, house)[behavior_id]
    robot = SimulatedRobot(house.map, house.place(start).pose, config)
    recorder = EpisodeRecorder(house, robot) if record else None

    def tick() -> None:
        robot.step()
        if recorder is not None:
            recorder.capture()

    executor = Executor.for_simulated(robot, speaker, house, tick)
    if recorder is not None:
        recorder.capture(label or behavior.name, force=True)
    speaker.speak(behavior.proposal)
    outcome = executor.execute(behavior, skills)
    if recorder is not None:
        recorder.capture(force=True)
    return Episode(outcome, robot, recorder)
