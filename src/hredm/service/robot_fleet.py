"""The named robots of a fleet (``--robot-router``): one navigator per robot, shared by the sessions that drive it."""

from __future__ import annotations

from typing import Any

from hredm.execution.bus.directory import RobotDirectory
from hredm.execution.bus.keys import robot_prefix
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.bus.session import BusConfig
from hredm.execution.messages import GoalId
from hredm.memory.store import Memory


class RobotGoals:
    """A navigator's journal in the memory (:class:`~hredm.execution.bus.navigator.GoalJournal`): the goals sent
    to one robot (by its namespace) that hredm has not seen end, each written before it is sent, so that the next
    session on that robot cancels exactly what hredm itself left running (another client's goals are not hredm's).

    Args:
        memory: The service's memory (shared by its replicas).
        robot: The robot's namespace (a fleet robot's name; ``""`` for a robot without one).
    """

    def __init__(self, memory: Memory, robot: str) -> None:
        self.memory, self.robot = memory, robot

    def sent(self, goal_id: GoalId) -> None:
        self.memory.add_robot_goal(self.robot, goal_id.hex())

    def ended(self, goal_ids: list[GoalId]) -> None:
        self.memory.forget_robot_goals([goal_id.hex() for goal_id in goal_ids])

    def left(self) -> list[GoalId]:
        """The goals an earlier session left on the robot (not seen to end)."""
        return [bytes.fromhex(goal_id) for goal_id in self.memory.robot_goals(self.robot)]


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
