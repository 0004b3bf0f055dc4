"""A simulated differential-drive robot: kinematics with speed and acceleration limits, and navigation tasks.

The robot plans on the inflated grid (:mod:`hredm.execution.planner`), follows the path with a pure-pursuit
controller (turning on the spot when the path turns sharply), and checks its footprint against the map at every
step: a step that would touch an obstacle stops the task as failed. Time is simulated: :meth:`SimulatedRobot.step`
advances it by ``dt`` seconds however fast the computer runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hredm.execution.house import OccupancyMap, Pose
from hredm.execution.planner import GridPlanner, PlannerConfig, PlanningError, path_length
from hredm.execution.tasks import Feedback, TaskResult


@dataclass(frozen=True)
class RobotConfig:
    """Attributes:
    max_speed: Forward speed limit, m/s.
    max_turn: Turn rate limit, rad/s.
    max_accel: Forward acceleration limit, m/s².
    lookahead: Pure-pursuit look-ahead distance, m.
    goal_tolerance: Distance to the goal that counts as reached, m (Nav2's ``xy_goal_tolerance``).
    yaw_tolerance: Heading error that counts as aligned at the goal, rad.
    dt: Simulation step, s.
    timeout_factor: A task fails after this many times the time the path needs at full speed, plus 20 s.
    """

    max_speed: float = 0.5
    max_turn: float = 1.5
    max_accel: float = 1.0
    lookahead: float = 0.25
    goal_tolerance: float = 0.1
    yaw_tolerance: float = 0.2
    dt: float = 0.05
    timeout_factor: float = 3.0
    planner: PlannerConfig = field(default_factory=PlannerConfig)


class SimulatedRobot:
    """A robot in a house, with one navigation task at a time (see :class:`~hredm.execution.tasks.Navigator`).

    Args:
        occupancy: The map it drives in.
        pose: Where it starts.
        config: Limits and tolerances.
    """

    def __init__(self, occupancy: OccupancyMap, pose: Pose, config: RobotConfig | None = None) -> None:
        self.config = config or RobotConfig()
        self.planner = GridPlanner(occupancy, self.config.planner)
        self.pose, self.speed, self.clock = pose, 0.0, 0.0
        self.trail: list[tuple[float, float]] = [(pose.x, pose.y)]
        self.odometer = 0.0
        self.plan: list[tuple[float, float]] = []
        self.last_error = ""
        self._goal: Pose | None = None
        self._status = TaskResult.UNKNOWN
        self._started = 0.0
        self._deadline = 0.0
        self._next = 1

    # -- the Navigator interface ------------------------------------------------------------------------------

    def submit(self, goal: Pose) -> bool:
        """Start going to ``goal``; a running task is replaced. False (with ``last_error``) when no path exists."""
        self.last_error, self.speed = "", 0.0
        self._goal, self._started = goal, self.clock
        try:
            self.plan = self.planner.plan(self.pose, goal)
        except PlanningError as exc:
            self.plan, self._status, self.last_error = [], TaskResult.FAILED, str(exc)
            return False
        self._status, self._next = TaskResult.UNKNOWN, 1
        length = path_length(self.plan)
        self._deadline = self.clock + self.config.timeout_factor * length / self.config.max_speed + 20.0
        return True

    def is_complete(self) -> bool:
        return self._status is not TaskResult.UNKNOWN or self._goal is None

    def feedback(self) -> Feedback | None:
        if self._goal is None:
            return None
        remaining = path_length([(self.pose.x, self.pose.y), *self.plan[self._next :]]) if self.plan else 0.0
        return Feedback(self.pose, remaining, self.clock - self._started)

    def cancel(self) -> None:
        if self._goal is not None and self._status is TaskResult.UNKNOWN:
            self._status, self.speed = TaskResult.CANCELED, 0.0

    def result(self) -> TaskResult:
        return self._status

    # -- simulation -------------------------------------------------------------------------------------------

    def step(self) -> None:
        """Advance simulated time by one ``dt``: move along the plan of the running task, if any."""
        self.clock += self.config.dt
        if self._goal is None or self._status is not TaskResult.UNKNOWN:
            return
        if self.clock > self._deadline:
            self._fail(f"timeout: goal not reached after {self.clock - self._started:.1f} s")
            return
        goal, cfg = self._goal, self.config
        if self.pose.distance(goal) <= cfg.goal_tolerance:
            error = _wrap(goal.yaw - self.pose.yaw)
            if abs(error) <= cfg.yaw_tolerance:
                self._status, self.speed = TaskResult.SUCCEEDED, 0.0
            else:
                self._move(0.0, math.copysign(min(cfg.max_turn, abs(error) / cfg.dt), error))
            return
        target = self._carrot()
        heading = math.atan2(target[1] - self.pose.y, target[0] - self.pose.x)
        error = _wrap(heading - self.pose.yaw)
        turn = max(-cfg.max_turn, min(cfg.max_turn, 2.5 * error))
        # Slow down near the goal and when facing away from the path; turn on the spot past 30 degrees.
        wanted = 0.0 if abs(error) > math.pi / 6 else cfg.max_speed * math.cos(error) ** 8
        wanted = min(wanted, max(0.05, self.pose.distance(goal)))
        self._move(wanted, turn)

    def run(self, max_seconds: float = 600.0) -> TaskResult:
        """Step until the task completes (or ``max_seconds`` of simulated time pass); the result."""
        end = self.clock + max_seconds
        while not self.is_complete() and self.clock < end:
            self.step()
        return self.result()

    def _carrot(self) -> tuple[float, float]:
        # Drop waypoints already within the look-ahead, then aim at the next one.
        here = (self.pose.x, self.pose.y)
        while self._next < len(self.plan) - 1 and math.dist(here, self.plan[self._next]) < self.config.lookahead:
            self._next += 1
        return self.plan[self._next]

    def _move(self, speed: float, turn: float) -> None:
        cfg = self.config
        limit = cfg.max_accel * cfg.dt
        self.speed = max(self.speed - limit, min(self.speed + limit, speed))
        yaw = _wrap(self.pose.yaw + turn * cfg.dt)
        x = self.pose.x + self.speed * math.cos(yaw) * cfg.dt
        y = self.pose.y + self.speed * math.sin(yaw) * cfg.dt
        if self.planner.map.clearance_at(x, y) < cfg.planner.robot_radius:
            self._fail(f"collision: the footprint at ({x:.2f}, {y:.2f}) touches an obstacle")
            return
        self.odometer += math.hypot(x - self.pose.x, y - self.pose.y)
        self.pose = Pose(x, y, yaw)
        if math.dist(self.trail[-1], (x, y)) >= 0.02:
            self.trail.append((x, y))

    def _fail(self, reason: str) -> None:
        self._status, self.speed, self.last_error = TaskResult.FAILED, 0.0, reason


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
