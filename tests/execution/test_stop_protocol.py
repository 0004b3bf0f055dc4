"""Stops read right: one cancel per goal, Nav2's ERROR_GOAL_TERMINATED is not an abort, get_result is asked once,
the robot's presence from the bridge's token (or its answers), and only hredm's own goals cancelled at a start.

Against the simulated robot (a Nav2 action server, real Zenoh sessions on loopback) where it can show the case, and
against a robot written by hand where the case needs an answer the simulated robot never gives.
"""

import contextlib
import logging
import threading
import time

import pytest

from hredm.errors import StorageError
from hredm.execution import messages
from hredm.execution.bus.action_server import RobotServer
from hredm.execution.bus.keys import action_server_token
from hredm.execution.bus.navigator import RESULT_TIMEOUT, BusNavigator
from hredm.execution.bus.session import BusConfig, close_session, open_session
from hredm.execution.house import load_house
from hredm.execution.messages import CancelCode, GoalStatus, Result
from hredm.execution.speech import LogSpeaker
from hredm.execution.tasks import TaskResult
from tests.execution.helpers import free_port
from tests.execution.test_action_faults import GOAL, HandWrittenRobot, accept, robot_and_navigator
from tests.execution.test_router import wait_for


@pytest.fixture(scope="module")
def house():
    return load_house()


@contextlib.contextmanager
def robot_and_client(house, speedup=0.3, announce=True):
    """The simulated robot served in a thread (listening), and a client session connected to it."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    stop, ready, holder = threading.Event(), threading.Event(), {}

    def serve():
        config = BusConfig(listen=(endpoint,))
        with open_session(config) as session:
            server = RobotServer(session, config, house, LogSpeaker(), speedup=speedup, announce=announce)
            holder["server"], holder["session"] = server, session
            ready.set()
            try:
                server.serve(stop)
            finally:
                server.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    assert ready.wait(10)
    try:
        with open_session(BusConfig(connect=(endpoint,))) as bus:
            yield holder["server"], holder["session"], bus
    finally:
        stop.set()
        thread.join(10)


def counting(server, name):
    """The requests the simulated robot gets on one of its services (``_cancel_goal``, ``_get_result``)."""
    seen, real = [], getattr(server, name)

    def counted(query):
        seen.append(query.payload.to_bytes())
        real(query)

    setattr(server, name, counted)
    return seen


def test_a_cancel_the_simulated_robot_acknowledged_is_sent_once(house, caplog):
    with robot_and_client(house) as (server, _, bus):
        cancels = counting(server, "_cancel_goal")
        navigator = BusNavigator(bus, BusConfig(), answer_timeout=2.0, cancel_every=0.05)
        assert navigator.submit(house.place("study").pose)
        wait_for(lambda: navigator.feedback() is not None)
        with caplog.at_level(logging.INFO, "hredm.bus"):
            while not navigator.is_complete():  # as goto and the service's executor do: a cancel every tick
                navigator.cancel()
                navigator.wait(0.05)
            assert navigator.result() is TaskResult.CANCELED
            navigator.close(wait=1.0)  # closing cancels nothing more either
            assert navigator.join(3.0)
        assert len(cancels) == 1 and server.active is None
        assert "retrying" not in caplog.text and "still cancelling" not in caplog.text
        assert "cancel of goal" in caplog.text and "answered (NONE)" in caplog.text


def slow_to_end(robot, code, status, after=0.8):
    """A cancel answered with ``code`` at once; the goal's end (``status``, on its status topic and get_result)
    only ``after`` seconds later, as Nav2 reports a goal canceling or finishing."""

    def cancel(payload):
        goal_id, _ = messages.read_cancel_request(payload)

        def later():
            time.sleep(after)
            robot["robot"].status.put(messages.status_array([(goal_id, messages.Stamp.now(), status)]))
            for query in list(robot["robot"].held):
                query.reply(query.key_expr, messages.get_result_response(Result(status)))

        threading.Thread(target=later, daemon=True).start()
        return messages.cancel_response(code, [(goal_id, messages.ZERO)] if code is CancelCode.NONE else [])

    return cancel


@pytest.mark.parametrize(
    ("code", "status", "result"),
    [
        (CancelCode.NONE, GoalStatus.CANCELED, TaskResult.CANCELED),
        (CancelCode.GOAL_TERMINATED, GoalStatus.SUCCEEDED, TaskResult.SUCCEEDED),
    ],
)
def test_an_answered_cancel_is_never_sent_again_and_the_goal_ends_as_the_robot_says(code, status, result, caplog):
    holder = {}

    def make(session):
        holder["robot"] = HandWrittenRobot(session, send_goal=accept, cancel=slow_to_end(holder, code, status))
        return holder["robot"]

    with caplog.at_level(logging.INFO, "hredm.bus"), robot_and_navigator(timeout=3.0, make_robot=make) as (robot, nav):
        assert nav.submit(GOAL)
        nav.cancel()
        wait_for(lambda: nav.unstopped() == [])
        for _ in range(10):  # the goal has not ended yet: asked again, as every tick does, it sends nothing
            nav.cancel()
            nav.wait(0.03)
        # ERROR_GOAL_TERMINATED: the goal was ending anyway (here: it succeeds). Not an abort: its result is awaited.
        assert not nav.is_complete() and nav.result() is TaskResult.UNKNOWN
        wait_for(nav.is_complete)
        assert nav.result() is result and nav.last_error == ""
        nav.close(wait=0.5)
        assert len(robot.cancels()) == 1
    assert "retrying" not in caplog.text and "still cancelling" not in caplog.text
    assert f"answered ({code.name})" in caplog.text


def test_get_result_is_asked_once_and_held(house):
    assert RESULT_TIMEOUT == 600.0
    with robot_and_client(house, speedup=0.3) as (server, _, bus):
        asked = counting(server, "_get_result")
        navigator = BusNavigator(bus, BusConfig(), answer_timeout=2.0)
        assert navigator.submit(house.place("study").pose)  # a long way at 0.3x: it drives all along
        time.sleep(11.0)  # past the 10 s at which it used to be asked again
        assert not navigator.is_complete()
        (goal,) = server.goals.values()
        assert len(asked) == 1 and len(goal.waiting) == 1  # one query, held by the robot until the goal ends
        navigator.cancel()
        wait_for(navigator.is_complete)
        assert navigator.result() is TaskResult.CANCELED and len(asked) == 1 and goal.waiting == []
        navigator.close(wait=1.0)


def test_the_simulated_robot_announces_its_action_server_as_the_bridge_does(house):
    with robot_and_client(house) as (_, robot_session, bus):
        (token,) = [r.ok for r in bus.liveliness().get(action_server_token(BusConfig()), timeout=2.0) if r.ok]
        assert str(token.key_expr) == (
            f"@/{robot_session.zid()}/@ros2_lv/AS/navigate_to_pose/nav2_msgs§action§NavigateToPose"
        )
    assert action_server_token(BusConfig(prefix="robot1")) == "@/*/@ros2_lv/AS/robot1§navigate_to_pose/*"


def test_presence_follows_the_bridges_token_where_it_declares_one(house):
    with robot_and_client(house, announce=False) as (server, robot_session, bus):
        navigator = BusNavigator(bus, BusConfig(), answer_timeout=5.0)
        bridge = robot_session.liveliness().declare_token(action_server_token(BusConfig(), str(robot_session.zid())))
        wait_for(lambda: navigator.present() is True)
        assert navigator.submit(house.place("study").pose)
        bridge.undeclare()  # the bridge withdraws the action server (Nav2 gone, the bridge stopping, its link lost)
        began = time.monotonic()
        wait_for(navigator.is_complete)
        assert time.monotonic() - began < 1.0  # at once, not after 5 s of silence
        assert navigator.result() is TaskResult.FAILED and "action server left the bus" in navigator.last_error
        assert navigator.present() is False
        wait_for(lambda: server.active is None)  # the goal it may still drive is cancelled (here it answers)
        began = time.monotonic()
        assert not navigator.submit(house.place("home").pose)  # no goal while it is gone, and no wait
        assert "action server left the bus" in navigator.last_error and time.monotonic() - began < 0.5
        bridge = robot_session.liveliness().declare_token(action_server_token(BusConfig(), str(robot_session.zid())))
        wait_for(lambda: navigator.present() is True)
        assert navigator.submit(house.place("home").pose)
        navigator.close(wait=1.0)
        bridge.undeclare()


def test_presence_comes_from_the_robots_answers_where_no_token_is_declared():
    with robot_and_navigator(timeout=0.5, send_goal=accept) as (_, navigator):
        assert navigator.present() is None  # nothing heard, no token: not known
        assert navigator.submit(GOAL)
        assert navigator.present() is True  # it answered
        time.sleep(0.7)
        assert navigator.present() is False  # silent for longer than it has to answer


class Journal:
    """A goal journal in a list, which checks that each goal is written down before the robot has it."""

    def __init__(self, server=None, fail=False):
        self.server, self.fail, self.sent_ids, self.ended_ids = server, fail, [], []

    def sent(self, goal_id):
        if self.fail:
            raise StorageError("the database is locked")
        assert self.server is None or goal_id not in self.server.goals
        self.sent_ids.append(goal_id)

    def ended(self, goal_ids):
        self.ended_ids.extend(goal_ids)


def test_goals_are_written_down_before_they_are_sent_and_struck_off_when_they_end(house):
    with robot_and_client(house, speedup=40.0) as (server, _, bus):
        navigator = BusNavigator(bus, BusConfig(), answer_timeout=3.0)
        navigator.journal = journal = Journal(server)
        assert navigator.submit(house.place("living_room").pose)
        wait_for(navigator.is_complete)
        assert navigator.result() is TaskResult.SUCCEEDED
        wait_for(lambda: journal.ended_ids == journal.sent_ids == list(server.goals))
        navigator.journal = Journal(fail=True)  # a goal that cannot be written down is not sent
        assert not navigator.submit(house.place("home").pose)
        assert "could not be recorded (the database is locked)" in navigator.last_error and not navigator.lost
        assert len(server.goals) == 1
        navigator.close(wait=1.0)


def test_cancelling_the_goals_hredm_left_leaves_another_clients_goal_running(house):
    with robot_and_client(house) as (server, _, bus):
        other = BusNavigator(bus, BusConfig(), answer_timeout=3.0)  # another client of the robot
        assert other.submit(house.place("study").pose)
        taking_over = BusNavigator(bus, BusConfig(), answer_timeout=3.0)
        left = messages.new_goal_id()  # what an earlier session left (this robot has forgotten it)
        taking_over.cancel_goals([left])
        wait_for(lambda: taking_over.unstopped() == [])
        time.sleep(0.3)
        assert server.active is not None and not other.is_complete()  # the other client's goal drives on
        other.close(wait=1.0)
        taking_over.close(wait=1.0)
        wait_for(lambda: server.active is None)


def test_a_bus_that_does_not_close_in_time_is_one_warning_not_a_traceback(caplog):
    import zenoh

    class Frozen:
        def close(self):
            raise zenoh.ZError("close operation timed out!")

    with caplog.at_level(logging.WARNING, "hredm.bus"):
        assert close_session(Frozen()) is False
    assert caplog.messages == ["the bus did not close cleanly: close operation timed out!"]
