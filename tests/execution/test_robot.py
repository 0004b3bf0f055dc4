import itertools
import math

import pytest

from hredm.execution.house import Pose, load_house
from hredm.execution.planner import GridPlanner, PlanningError, path_length
from hredm.execution.robot import RobotConfig, SimulatedRobot
from hredm.execution.tasks import TaskResult
from tests.execution.helpers import two_rooms, write_map, write_places


@pytest.fixture(scope="module")
def house():
    return load_house()


def test_every_pair_of_places_is_joined_by_a_safe_path_the_robot_follows(house):
    planner = GridPlanner(house.map)
    radius = RobotConfig().planner.robot_radius
    for a, b in itertools.permutations(house.places.values(), 2):
        path = planner.plan(a.pose, b.pose)
        assert path[0] == (a.pose.x, a.pose.y) and path[-1] == (b.pose.x, b.pose.y)
        assert all(planner.line_is_safe(p, q) for p, q in itertools.pairwise(path)), (a.name, b.name)
        robot = SimulatedRobot(house.map, a.pose)
        assert robot.submit(b.pose)
        assert robot.run() is TaskResult.SUCCEEDED, (a.name, b.name, robot.last_error)
        assert robot.pose.distance(b.pose) <= robot.config.goal_tolerance + 1e-9
        assert abs(math.remainder(robot.pose.yaw - b.pose.yaw, 2 * math.pi)) <= robot.config.yaw_tolerance
        # collision-free: the footprint never touched a wall, and the robot drove about the planned length
        assert min(house.map.clearance_at(x, y) for x, y in robot.trail) > radius, (a.name, b.name)
        assert robot.odometer < 1.3 * path_length(path) + 0.3


def test_speed_limits_hold(house):
    robot = SimulatedRobot(house.map, house.place("home").pose)
    robot.submit(house.place("bathroom").pose)
    previous = robot.pose
    while not robot.is_complete():
        robot.step()
        assert robot.pose.distance(previous) <= robot.config.max_speed * robot.config.dt + 1e-9
        assert (
            abs(math.remainder(robot.pose.yaw - previous.yaw, 2 * math.pi))
            <= robot.config.max_turn * robot.config.dt + 1e-9
        )
        previous = robot.pose
    assert robot.result() is TaskResult.SUCCEEDED


def test_a_goal_in_a_closed_room_fails_as_unreachable(tmp_path):
    house = load_house(
        write_map(tmp_path, two_rooms(closed=True)),
        write_places(tmp_path / "places.yaml", {"home": (1.0, 2.0), "desk": (5.0, 2.0)}),
    )
    with pytest.raises(PlanningError, match="unreachable: no safe path") as caught:
        GridPlanner(house.map).plan(house.place("home").pose, house.place("desk").pose)
    assert caught.value.reason == "unreachable"
    robot = SimulatedRobot(house.map, house.place("home").pose)
    assert not robot.submit(house.place("desk").pose)
    assert robot.is_complete() and robot.result() is TaskResult.FAILED
    assert robot.last_error.startswith("unreachable")


def test_goals_outside_the_map_or_in_a_wall_fail_with_the_reason(house):
    robot = SimulatedRobot(house.map, house.place("home").pose)
    assert not robot.submit(Pose(30.0, 2.0))
    assert robot.last_error.startswith("outside the map")
    assert not robot.submit(Pose(4.05, 0.5))
    assert robot.last_error.startswith("goal blocked")


def test_a_cancelled_task_stops_the_robot(house):
    robot = SimulatedRobot(house.map, house.place("home").pose)
    robot.submit(house.place("bathroom").pose)
    for _ in range(40):
        robot.step()
    robot.cancel()
    stopped_at = robot.pose
    for _ in range(40):
        robot.step()
    assert robot.is_complete() and robot.result() is TaskResult.CANCELED
    assert robot.pose == stopped_at
    assert robot.feedback().distance_remaining > 1.0


def test_a_task_that_takes_too_long_times_out(house):
    robot = SimulatedRobot(house.map, house.place("home").pose, RobotConfig(timeout_factor=0.0, max_speed=0.05))
    robot.submit(house.place("bathroom").pose)
    assert robot.run() is TaskResult.FAILED
    assert robot.last_error.startswith("timeout: goal not reached after 20.")


def test_feedback_counts_down(house):
    robot = SimulatedRobot(house.map, house.place("home").pose)
    assert robot.feedback() is None and robot.result() is TaskResult.UNKNOWN
    robot.submit(house.place("kitchen").pose)
    first = robot.feedback().distance_remaining
    for _ in range(100):
        robot.step()
    later = robot.feedback()
    assert later.distance_remaining < first - 1.0 and later.elapsed == pytest.approx(5.0)
