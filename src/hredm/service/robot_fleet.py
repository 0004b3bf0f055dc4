"""The named robots of a fleet (``--robot-router``): one navigator per robot, shared by the sessions that drive it."""

from __future__ import annotations

from typing import Any

from hredm.execution.bus.directory import RobotDirectory
from hredm.execution.bus.keys import robot_prefix
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.bus.session import BusConfig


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
