"""Global planning on the inflated grid: A* from ``tcod`` (libtcod's C path-finder) over a cost map.

Cells closer to an obstacle than the robot's radius (plus a safety margin) are lethal; within ``inflation`` metres
cost rises towards the obstacle, as Nav2's inflation layer, so paths keep to the middle of doorways. The cell path is
then shortened to the waypoints between which the straight line stays on safe cells.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from hredm.errors import PlanningError
from hredm.execution.house import OccupancyMap, Pose


@dataclass(frozen=True)
class PlannerConfig:
    """Attributes:
    robot_radius: Radius of the robot's footprint, metres.
    safety: Extra clearance beyond the radius, metres.
    inflation: Distance over which cost rises near obstacles, metres.
    inflation_weight: Highest extra cost per cell next to the lethal zone (1 is a free cell's cost).
    """

    robot_radius: float = 0.22
    safety: float = 0.03
    inflation: float = 0.6
    inflation_weight: float = 8.0

    @property
    def lethal(self) -> float:
        return self.robot_radius + self.safety


class GridPlanner:
    """Shortest safe paths between poses of one map."""

    def __init__(self, occupancy: OccupancyMap, config: PlannerConfig | None = None) -> None:
        self.map, self.config = occupancy, config or PlannerConfig()
        clearance = occupancy.clearance
        self.safe = clearance > self.config.lethal
        excess = np.clip((clearance - self.config.lethal) / self.config.inflation, 0.0, 1.0)
        cost = 1 + np.round(self.config.inflation_weight * (1 - excess) ** 2 * 4) / 4
        # tcod wants integer costs (0: impassable); scale by 4 to keep quarter steps.
        self.cost = np.where(self.safe, cost * 4, 0).astype(np.int32)

    def is_safe(self, x: float, y: float) -> bool:
        """Whether the robot's footprint centred at (x, y) keeps its safety distance from every obstacle."""
        if not self.map.contains(x, y):
            return False
        return bool(self.safe[self.map.to_cell(x, y)])

    def plan(self, start: Pose, goal: Pose) -> list[tuple[float, float]]:
        """Waypoints (metres) from ``start`` to ``goal``, both included.

        Raises:
            PlanningError: With the reason when either end is outside the map or blocked, or no path joins them.
        """
        import tcod.path

        for name, pose in (("start", start), ("goal", goal)):
            if not self.map.contains(pose.x, pose.y):
                raise PlanningError("outside the map", f"{name} ({pose.x:.2f}, {pose.y:.2f})")
            if not self.is_safe(pose.x, pose.y):
                room = self.map.clearance_at(pose.x, pose.y)
                raise PlanningError(f"{name} blocked", f"({pose.x:.2f}, {pose.y:.2f}) is {room:.2f} m from a wall")
        a, b = self.map.to_cell(start.x, start.y), self.map.to_cell(goal.x, goal.y)
        cells = tcod.path.path2d(self.cost, start_points=[a], end_points=[b], cardinal=2, diagonal=3)
        if len(cells) == 0:
            route = f"({start.x:.2f}, {start.y:.2f}) to ({goal.x:.2f}, {goal.y:.2f})"
            raise PlanningError("unreachable", f"no safe path from {route}")
        points = [self.map.to_world(int(r), int(c)) for r, c in cells]
        points[0], points[-1] = (start.x, start.y), (goal.x, goal.y)
        return self._shorten(points)

    def line_is_safe(self, a: tuple[float, float], b: tuple[float, float], margin: float = 0.0) -> bool:
        """Whether every point of the segment a-b keeps the lethal distance plus ``margin`` from obstacles."""
        steps = max(1, math.ceil(math.dist(a, b) / (self.map.resolution / 2)))
        needed = self.config.lethal + margin
        for t in range(steps + 1):
            x, y = a[0] + (b[0] - a[0]) * t / steps, a[1] + (b[1] - a[1]) * t / steps
            if self.map.clearance_at(x, y) <= needed:
                return False
        return True

    def _shorten(self, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        # Greedy string-pulling, bounded to 1.5 m hops so the path keeps the inflation layer's preference for the
        # middle of corridors; a shortcut keeps 10 cm more than the lethal distance, room for the controller to
        # round the corner.
        out, i = [points[0]], 0
        while i < len(points) - 1:
            j = i + 1
            while (
                j + 1 < len(points)
                and math.dist(points[i], points[j + 1]) < 1.5
                and self.line_is_safe(points[i], points[j + 1], margin=0.1)
            ):
                j += 1
            out.append(points[j])
            i = j
        return out


def path_length(points: list[tuple[float, float]]) -> float:
    """Length of a polyline in metres."""
    return float(sum(math.dist(a, b) for a, b in itertools.pairwise(points)))
