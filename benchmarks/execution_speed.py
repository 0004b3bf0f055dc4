"""Planning and simulation speed in the shipped house: every ordered pair of its places.

Reports the global planner's time per plan, and how much faster than real time the simulated robot drives
(simulated seconds per wall-clock second, without pictures), with the path lengths and travel times.

Run: .venv/bin/python benchmarks/execution_speed.py
"""

from __future__ import annotations

import itertools
import statistics
import time

from hredm.execution.house import load_house
from hredm.execution.planner import GridPlanner, path_length
from hredm.execution.robot import SimulatedRobot
from hredm.execution.tasks import TaskResult


def main() -> None:
    house = load_house()
    planner = GridPlanner(house.map)
    pairs = list(itertools.permutations(house.places.values(), 2))
    started = time.perf_counter()
    lengths = [path_length(planner.plan(a.pose, b.pose)) for a, b in pairs]
    plan_ms = (time.perf_counter() - started) / len(pairs) * 1000
    simulated, reached = 0.0, 0
    started = time.perf_counter()
    for a, b in pairs:
        robot = SimulatedRobot(house.map, a.pose)
        robot.submit(b.pose)
        reached += robot.run() is TaskResult.SUCCEEDED
        simulated += robot.clock
    wall = time.perf_counter() - started
    print(
        f"shipped house {house.map.shape[1]}x{house.map.shape[0]} cells, {len(house.places)} places, "
        f"{len(pairs)} ordered pairs"
    )
    print(
        f"  plan: {plan_ms:.1f} ms per path; length median {statistics.median(lengths):.2f} m, max {max(lengths):.2f} m"
    )
    print(
        f"  drive: {reached}/{len(pairs)} reached; {simulated:.0f} simulated s in {wall:.2f} wall s "
        f"({simulated / wall:.0f}x real time, planning included)"
    )


if __name__ == "__main__":
    main()
