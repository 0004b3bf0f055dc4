"""Robots and clients through a real Zenoh router on loopback: names, liveliness, a robot killed mid-task."""

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from hredm.errors import ConfigError
from hredm.execution import messages
from hredm.execution.bus.action_server import KEPT_GOALS, KNOWN_FACES, RobotServer
from hredm.execution.bus.directory import RobotDirectory
from hredm.execution.bus.keys import SEND_GOAL, STATUS, robot_prefix
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.bus.session import BusConfig, open_session
from hredm.execution.house import load_house
from hredm.execution.speech import LogSpeaker
from hredm.execution.tasks import TaskResult
from tests.execution.helpers import free_port


@pytest.fixture(scope="module")
def house():
    return load_house()


def wait_for(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


@contextlib.contextmanager
def router():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(BusConfig(listen=(endpoint,), mode="router")):
        yield endpoint


@contextlib.contextmanager
def served_robot(house, config, name=None, speedup=40.0):
    """The simulated robot (a Nav2 action server) served in a thread on ``config``'s session; yields it."""
    stop, ready, holder = threading.Event(), threading.Event(), {}

    def serve():
        with open_session(config) as session:
            server = holder["server"] = RobotServer(session, config, house, LogSpeaker(), speedup=speedup, name=name)
            ready.set()
            try:
                server.serve(stop)
            finally:
                server.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    assert ready.wait(10)
    try:
        yield holder["server"]
    finally:
        stop.set()
        thread.join(10)


@contextlib.contextmanager
def named_robot(house, endpoint, name, speedup=40.0):
    config = BusConfig(connect=(endpoint,), mode="client", prefix=robot_prefix(name))
    with served_robot(house, config, name, speedup) as server:
        yield server


def listening(port):
    import socket

    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) == 0


def client(endpoint):
    return open_session(BusConfig(connect=(endpoint,), mode="client"))


def test_robots_through_a_router_are_listed_by_name_and_each_reached_alone(house):
    with router() as endpoint, client(endpoint) as session:
        directory = RobotDirectory(session)
        with named_robot(house, endpoint, "r1") as one, named_robot(house, endpoint, "r2") as two:
            wait_for(lambda: set(directory.online()) == {"r1", "r2"})
            config = BusConfig(prefix=robot_prefix("r1"))
            navigator = BusNavigator(session, config, answer_timeout=3)
            start_two = two.robot.pose
            assert navigator.submit(house.place("kitchen").pose)
            while not navigator.is_complete():
                navigator.wait(0.05)
            assert navigator.result() is TaskResult.SUCCEEDED
            assert one.robot.pose.distance(house.place("kitchen").pose) < 0.3
            assert two.robot.pose == start_two  # the other robot never heard the goal
            navigator.close()
        wait_for(lambda: directory.online() == {})  # both withdrew their tokens as they stopped
        directory.close()


def test_a_robot_process_killed_mid_task_is_offline_at_once_and_nothing_more_is_sent(house, tmp_path):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    hredm = [sys.executable, "-m", "hredm"]
    log = open(tmp_path / "processes.log", "w")  # noqa: SIM115 - closed at the end
    router_process = subprocess.Popen([*hredm, "bus", "router", "--listen", endpoint], stdout=log, stderr=log)
    robot_process = None
    try:
        wait_for(lambda: listening(port), timeout=30)
        with client(endpoint) as session:
            changes = []
            directory = RobotDirectory(session, lambda name, online: changes.append((name, online)))
            robot_process = subprocess.Popen(
                [*hredm, "robot", "serve", "--connect", endpoint, "--name", "r1", "--speedup", "0.5"],
                stdout=log,
                stderr=log,
            )
            wait_for(lambda: directory.is_online("r1"), timeout=30)
            navigator = BusNavigator(session, BusConfig(prefix=robot_prefix("r1")), answer_timeout=5)
            directory.listen(lambda name, online: navigator.offline() if name == "r1" and not online else None)
            assert navigator.submit(house.place("door").pose)  # far, and slow: still running when killed
            assert not navigator.is_complete()
            killed = time.monotonic()
            os.kill(robot_process.pid, signal.SIGKILL)
            wait_for(navigator.is_complete, timeout=5)
            assert time.monotonic() - killed < 3  # the router sees the link drop; no 5-s answer timeout
            # Gone by whichever token went first: hredm's for the robot, or the (simulated) bridge's for its action
            assert navigator.result() is TaskResult.FAILED
            assert "offline" in navigator.last_error or "action server left the bus" in navigator.last_error
            wait_for(lambda: changes[-1] == ("r1", False) and not directory.is_online("r1"))
            assert not navigator.submit(house.place("kitchen").pose)  # refused at once while it is offline
            assert "offline" in navigator.last_error or "action server left the bus" in navigator.last_error
            directory.close()
    finally:
        for process in (robot_process, router_process):
            if process is not None and process.poll() is None:
                process.send_signal(signal.SIGTERM)
                process.wait(10)
        log.close()


def test_a_robots_memory_of_goals_and_faces_is_bounded(house):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = BusConfig(listen=(endpoint,))
    with open_session(config) as session:
        server = RobotServer(session, config, house, LogSpeaker())
        first = messages.new_goal_id()
        for i in range(KEPT_GOALS + 50):
            goal_id = first if i == 0 else messages.new_goal_id()
            request = messages.send_goal_request(goal_id, house.place("kitchen").pose, messages.Stamp(i, 0))
            query = FakeQuery(request)
            server._handle(SEND_GOAL, query)
            assert messages.read_send_goal_response(query.replies[0])[0]  # each accepted, pre-empting the last
        for i in range(KNOWN_FACES + 20):
            data = messages.expression("happy", 0.9, messages.Stamp(i, 0), "camera")
            server._handle(f"humans/faces/face{i}/expression", data)
        assert len(server.goals) == KEPT_GOALS and first not in server.goals
        assert len(server.expressions) == KNOWN_FACES and f"face{KNOWN_FACES + 19}" in server.expressions
        server.close()


class FakeQuery:
    """A Zenoh query as a queryable's callback gets it, for calling the robot's handlers directly."""

    key_expr = "navigate_to_pose/_action/send_goal"

    def __init__(self, payload):
        self.payload = type("Payload", (), {"to_bytes": lambda _self: payload})()
        self.replies, self.errors = [], []

    def reply(self, key, data):
        self.replies.append(data)

    def reply_err(self, data):
        self.errors.append(data)


def test_a_closed_navigator_leaves_nothing_declared(house):
    with router() as endpoint, named_robot(house, endpoint, "r1") as robot, client(endpoint) as session:
        navigator = BusNavigator(session, BusConfig(prefix=robot_prefix("r1")), answer_timeout=3)
        status = robot._publishers[STATUS]
        wait_for(lambda: status.matching_status.matching)  # the navigator listens to the robot's status
        navigator.close()
        wait_for(lambda: not status.matching_status.matching)


def test_robot_names_are_checked():
    assert robot_prefix("robot_1a") == "robot_1a"  # the robot's ROS namespace
    for bad in ("", "a/b", "a*", "x" * 41, "ünï", "robot-1", "1robot", "_r", "a__b"):
        with pytest.raises(ConfigError, match="robot name"):
            robot_prefix(bad)
    with pytest.raises(ConfigError, match="expected peer, client or router"), open_session(BusConfig(mode="broker")):
        pass


def test_the_robot_cli_refuses_a_name_with_a_prefix(cli):
    result = cli("robot", "serve", "--name", "r1", "--prefix", "x")
    assert result.exit_code == 1 and "give --name or --prefix, not both" in result.stderr
    result = cli("robot", "goto", "kitchen", "--name", "a/b")
    assert result.exit_code == 1 and "robot name 'a/b'" in result.stderr


def test_a_real_robot_is_announced_beside_its_bridge_and_withdrawn_when_it_stops():
    with router() as endpoint, client(endpoint) as session:
        directory = RobotDirectory(session)
        command = [sys.executable, "-m", "hredm", "robot", "announce", "--name", "tiago", "--connect", endpoint]
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            wait_for(lambda: directory.is_online("tiago"), timeout=30)
        finally:
            process.send_signal(signal.SIGTERM)
            assert process.wait(15) == 0
        wait_for(lambda: not directory.is_online("tiago"))
        directory.close()


# -- what the second hostile review found ----------------------------------------------------------------------


def test_a_stop_during_a_wait_ends_the_behavior_and_sends_no_further_goal(house):
    from hredm.catalogs import Behavior
    from hredm.execution.robot import SimulatedRobot
    from hredm.execution.skills import Executor, Navigate, Wait

    robot = SimulatedRobot(house.map, house.place("home").pose)
    stop, ticks = threading.Event(), []

    def tick():
        ticks.append(robot.clock)
        if robot.clock > 12:  # well into the wait
            stop.set()
        robot.step()

    executor = Executor.for_simulated(robot, LogSpeaker(), house, tick)
    executor.stop = stop
    skills = [Navigate("door"), Wait(600.0), Navigate("kitchen")]
    behavior = Behavior("b", "B", "Shall I?", "")
    submitted = []
    real_submit = robot.submit
    robot.submit = lambda goal: submitted.append(goal) or real_submit(goal)
    outcome = executor.execute(behavior, skills)
    assert outcome.result is TaskResult.CANCELED and "stopped" in outcome.reason
    assert len(submitted) == 1 and robot.clock < 30  # the wait was cut short; the kitchen never asked for


def test_a_robot_found_again_cancels_what_it_still_runs_and_late_reports_change_nothing(house):
    with router() as endpoint, named_robot(house, endpoint, "r1", speedup=0.5) as server, client(endpoint) as bus:
        navigator = BusNavigator(bus, BusConfig(prefix=robot_prefix("r1")), answer_timeout=3)
        assert navigator.submit(house.place("door").pose)
        navigator.offline("robot r1 went offline")  # as if the link dropped while it drove
        assert navigator.result() is TaskResult.FAILED
        # The cancel is retried through the robot's absence: here the link was fine, so it reaches the robot at
        # once, and the task given up stays failed (no flip to "canceled" or back to running).
        wait_for(lambda: server.active is None)
        assert server.robot.speed == 0
        assert navigator.is_complete() and navigator.result() is TaskResult.FAILED
        navigator.online()  # back: whatever is left to cancel goes at once (here nothing: it answered already)
        wait_for(lambda: navigator.unstopped() == [])
        navigator.guard = lambda: "the lease ran out"
        assert not navigator.submit(house.place("kitchen").pose) and navigator.last_error == "the lease ran out"
        navigator.close()


def test_a_robots_name_is_its_own_and_prefixes_hold_no_wildcards(house):
    from hredm.errors import BusError

    with router() as endpoint, named_robot(house, endpoint, "r1"):
        config = BusConfig(connect=(endpoint,), mode="client", prefix=robot_prefix("r1"))
        with open_session(config) as session, pytest.raises(BusError, match="a robot named 'r1' is already on the bus"):
            RobotServer(session, config, house, LogSpeaker(), name="r1")
    for bad in ("hredm/robots/*", "a//b", "x/**", "a/$b", "ünï", "a/1b", "a-b"):
        with pytest.raises(ConfigError, match="namespace"):
            BusConfig(prefix=bad)


def test_a_stray_token_with_a_bad_name_is_ignored(house):
    with router() as endpoint, client(endpoint) as session, client(endpoint) as stray:
        directory = RobotDirectory(session)
        token = stray.liveliness().declare_token("hredm/robots/!x/alive")
        with named_robot(house, endpoint, "r1"):
            wait_for(lambda: directory.is_online("r1"))
            time.sleep(0.2)
            assert set(directory.online()) == {"r1"}
        token.undeclare()
        directory.close()
