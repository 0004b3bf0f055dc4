"""Robot tasks in the shape of Nav2's simple commander: submit, then poll until complete.

Both the simulated robot and the Zenoh bus client implement :class:`Navigator`, so the decision side does not know
which robot it drives::

    navigator.submit(goal)             # True when accepted
    while not navigator.is_complete():
        navigator.feedback()           # distance remaining, pose
    navigator.result()                 # TaskResult.SUCCEEDED, FAILED (see navigator.last_error) or CANCELED
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

from hredm.execution.house import Pose


class TaskResult(enum.Enum):
    """How a task ended (Nav2's ``TaskResult``); ``UNKNOWN`` while it runs or before any task."""

    UNKNOWN = "unknown"
    SUCCEEDED = "succeeded"
    CANCELED = "canceled"
    FAILED = "failed"


@dataclass(frozen=True)
class Feedback:
    """Progress of the running task."""

    pose: Pose
    distance_remaining: float
    elapsed: float  # simulated (or robot) seconds since the task started
    time_remaining: float | None = None  # the robot's estimate, seconds (Nav2's estimated_time_remaining)


class Navigator(Protocol):
    """Anything that takes a robot to a pose, as Nav2's ``BasicNavigator.goToPose``."""

    last_error: str

    def submit(self, goal: Pose) -> bool: ...

    def is_complete(self) -> bool: ...

    def feedback(self) -> Feedback | None: ...

    def cancel(self) -> None: ...

    def result(self) -> TaskResult: ...
