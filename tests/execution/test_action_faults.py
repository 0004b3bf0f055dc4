"""The action client against a robot that misbehaves: silent, garbled, or reporting another goal's progress.

The robot here is an action server written by hand in each test (real Zenoh queryables and publishers on
loopback), so that each fault is exactly the one under test; a stop must still reach it.
"""

import contextlib
import logging
import threading
import time

import pytest

from hredm.execution import messages
from hredm.execution.bus.keys import CANCEL_GOAL, FEEDBACK, GET_RESULT, SEND_GOAL, STATUS
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.bus.session import BusConfig, open_session
from hredm.execution.house import Pose
from hredm.execution.messages import CancelCode, GoalStatus, NavFeedback, Result
from hredm.execution.tasks import TaskResult
from tests.execution.helpers import free_port
from tests.execution.test_router import served_robot, wait_for

GOAL = Pose(1.0, 1.0)


class HandWrittenRobot:
    """Queryables for the action's three services; each answer is a function of the request (``None``: silence)."""

    def __init__(self, session, send_goal=None, cancel=None, get_result=None):
        self.session, self.lock = session, threading.Lock()
        self.requests = {SEND_GOAL: [], CANCEL_GOAL: [], GET_RESULT: []}
        self.held = []  # queries never answered, kept so that they are not finalised either
        answers = {SEND_GOAL: send_goal, CANCEL_GOAL: cancel, GET_RESULT: get_result}
        self.entities = [session.declare_queryable(key, self._answer(key, answers[key])) for key in answers]
        self.feedback = session.declare_publisher(FEEDBACK)
        self.status = session.declare_publisher(STATUS)

    def _answer(self, key, answer):
        def receive(query):
            payload = query.payload.to_bytes()
            with self.lock:
                self.requests[key].append(payload)
            reply = answer(payload) if answer is not None else None
            if reply is None:
                self.held.append(query)
            else:
                query.reply(query.key_expr, reply)

        return receive

    def goal_ids(self):
        with self.lock:
            return [messages.read_send_goal_request(p)[0] for p in self.requests[SEND_GOAL]]

    def cancels(self):
        with self.lock:
            return [messages.read_cancel_request(p)[0] for p in self.requests[CANCEL_GOAL]]

    def close(self):
        for entity in (*self.entities, self.feedback, self.status):
            entity.undeclare()


def accept(_):
    return messages.send_goal_response(True, messages.Stamp.now())


def acknowledge(payload):
    goal_id, _ = messages.read_cancel_request(payload)
    return messages.cancel_response(CancelCode.NONE, [(goal_id, messages.ZERO)])


@contextlib.contextmanager
def robot_and_navigator(timeout=1.0, make_robot=None, **answers):
    """A robot (by default a :class:`HandWrittenRobot` with these ``answers``) and a navigator, linked on loopback."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(BusConfig(listen=(endpoint,))) as robot_bus, open_session(BusConfig(connect=(endpoint,))) as bus:
        robot = make_robot(robot_bus) if make_robot is not None else HandWrittenRobot(robot_bus, **answers)
        navigator = BusNavigator(bus, BusConfig(), answer_timeout=timeout, cancel_every=0.05)
        try:
            yield robot, navigator
        finally:
            navigator.close(wait=0.5)
            robot.close()


def test_a_goal_never_answered_is_cancelled_until_the_robot_says_so():
    acknowledging = threading.Event()

    def cancel(payload):
        return acknowledge(payload) if acknowledging.is_set() else None

    with robot_and_navigator(send_goal=lambda _: None, cancel=cancel) as (robot, navigator):
        started = time.monotonic()
        assert not navigator.submit(GOAL)
        assert time.monotonic() - started < 3
        assert navigator.lost and navigator.last_error == "the robot did not answer the goal: no answer in time"
        (goal_id,) = robot.goal_ids()  # sent once, never again
        wait_for(lambda: robot.cancels().count(goal_id) >= 2)  # the robot may have it: asked to cancel, again
        assert navigator.unstopped() == [goal_id.hex()]
        acknowledging.set()
        wait_for(lambda: navigator.unstopped() == [])
        assert robot.goal_ids() == [goal_id]


def test_a_result_never_answered_still_ends_with_the_robots_status():
    with robot_and_navigator(send_goal=accept) as (robot, navigator):
        assert navigator.submit(GOAL)
        (goal_id,) = robot.goal_ids()
        robot.status.put(messages.status_array([(goal_id, messages.Stamp.now(), GoalStatus.SUCCEEDED)]))
        wait_for(navigator.is_complete)
        assert navigator.result() is TaskResult.SUCCEEDED


def test_an_aborted_goal_ends_with_nav2s_reason():
    def result(payload):
        return messages.get_result_response(Result(GoalStatus.ABORTED, 105, "failed to make progress"))

    with robot_and_navigator(send_goal=accept, get_result=result) as (_, navigator):
        assert navigator.submit(GOAL)
        wait_for(navigator.is_complete)
        assert navigator.result() is TaskResult.FAILED and not navigator.lost
        assert navigator.last_error == "the robot aborted the goal: failed to make progress (error 105)"


def test_a_cancel_not_acknowledged_by_closing_time_is_retried_after_it_until_it_is(caplog):
    said, acknowledging = [], threading.Event()

    def cancel(payload):
        return acknowledge(payload) if acknowledging.is_set() else None

    with robot_and_navigator(send_goal=accept, cancel=cancel) as (robot, navigator):
        navigator.on_stop = lambda what, acknowledged: said.append(acknowledged)
        assert navigator.submit(GOAL)
        navigator.cancel()
        (goal_id,) = robot.goal_ids()
        wait_for(lambda: robot.cancels().count(goal_id) >= 2)
        assert navigator.unstopped() == [goal_id.hex()]
        with caplog.at_level(logging.WARNING, "hredm.bus"):
            navigator.close(wait=0.3)  # the session ends: the robot has still not acknowledged
        assert said == [False]
        assert f"goal {goal_id.hex()}: the robot has not acknowledged its cancel yet; still trying" in caplog.text
        asked = robot.cancels().count(goal_id)
        wait_for(lambda: robot.cancels().count(goal_id) > asked)  # never forgotten: asked again after closing
        acknowledging.set()
        wait_for(lambda: navigator.unstopped() == [])
        assert said[-1] is True
        wait_for(lambda: navigator._finished)  # only then do its subscribers go


def test_feedback_for_another_goal_is_not_this_goals():
    with robot_and_navigator(timeout=5.0, send_goal=accept) as (robot, navigator):
        assert navigator.submit(GOAL)
        stranger = messages.feedback_message(
            messages.new_goal_id(), NavFeedback(Pose(9.0, 9.0), 1.0, 2.0, 0, 3.0), messages.Stamp.now()
        )
        for _ in range(5):
            robot.feedback.put(stranger)
        time.sleep(0.3)
        assert navigator.feedback() is None and navigator.pose is None
        (goal_id,) = robot.goal_ids()
        mine = messages.feedback_message(goal_id, NavFeedback(Pose(2.0, 1.0), 1.0, 4.0, 0, 2.5), messages.Stamp.now())
        robot.feedback.put(mine)
        wait_for(lambda: navigator.feedback() is not None)
        assert navigator.feedback().distance_remaining == pytest.approx(2.5)
        assert navigator.feedback().time_remaining == pytest.approx(4.0)


def test_garbled_answers_and_reports_are_clear_and_change_nothing(caplog):
    with robot_and_navigator(send_goal=lambda _: b"\x00\x01garbage", cancel=acknowledge) as (robot, navigator):
        assert not navigator.submit(GOAL)
        assert navigator.lost and "a malformed answer (not a valid nav2_msgs" in navigator.last_error
        (goal_id,) = robot.goal_ids()
        wait_for(lambda: goal_id in robot.cancels())  # the robot may have taken it all the same: cancelled
        with caplog.at_level(logging.WARNING, "hredm.bus"):
            robot.feedback.put(b"\x00\x01\x00\x00\x07")  # truncated
            robot.status.put(b"")
            wait_for(lambda: "ignored a malformed status" in caplog.text and "malformed feedback" in caplog.text)


def test_a_rejected_goal_leaves_nothing_to_cancel():
    def reject(_):
        return messages.send_goal_response(False, messages.ZERO)

    with robot_and_navigator(send_goal=reject, cancel=acknowledge) as (robot, navigator):
        assert not navigator.submit(GOAL)
        assert navigator.last_error == "the robot rejected the goal" and not navigator.lost
        time.sleep(0.3)
        assert robot.cancels() == [] and navigator.unstopped() == []


# -- what the hostile review found ------------------------------------------------------------------------------


class LateRobot:
    """An action server that registers a goal ``delay`` seconds after it arrives (a bridge, DDS and bt_navigator on
    the way) and answers cancels at once from what it knows then, as separate services do."""

    def __init__(self, session, delay):
        self.driving, self.answers, self.lock = set(), [], threading.Lock()
        self.delay = delay
        self.entities = [
            session.declare_queryable(SEND_GOAL, self._goal),
            session.declare_queryable(CANCEL_GOAL, self._cancel),
            session.declare_queryable(GET_RESULT, lambda query: None),
        ]

    def _goal(self, query):
        payload = query.payload.to_bytes()

        def later():
            time.sleep(self.delay)
            with self.lock:
                self.driving.add(messages.read_send_goal_request(payload)[0])
            query.reply(query.key_expr, messages.send_goal_response(True, messages.Stamp.now()))

        threading.Thread(target=later, daemon=True).start()

    def _cancel(self, query):
        goal_id, _ = messages.read_cancel_request(query.payload.to_bytes())
        with self.lock:
            code = CancelCode.NONE if goal_id in self.driving else CancelCode.UNKNOWN_GOAL_ID
            self.driving.discard(goal_id)
            self.answers.append(code)
        query.reply(query.key_expr, messages.cancel_response(code, []))

    def close(self):
        for entity in self.entities:
            entity.undeclare()


def late_robot(delay, timeout):
    return robot_and_navigator(timeout, make_robot=lambda session: LateRobot(session, delay))


def test_a_cancel_that_overtakes_a_late_goal_is_no_proof_the_robot_has_none():
    with late_robot(delay=1.6, timeout=1.0) as (robot, navigator):
        assert not navigator.submit(GOAL)  # no answer within 1 s: the goal may still arrive
        wait_for(lambda: CancelCode.UNKNOWN_GOAL_ID in robot.answers)  # overtaken: "unknown goal"
        wait_for(lambda: CancelCode.NONE in robot.answers)  # asked again: cancelled once it arrived
        time.sleep(0.3)
        assert robot.driving == set() and navigator.unstopped() == []


def test_closing_while_a_goal_is_sent_cancels_it_once_it_is_answered():
    with late_robot(delay=0.8, timeout=3.0) as (robot, navigator):
        returned = {}
        sender = threading.Thread(target=lambda: returned.setdefault("accepted", navigator.submit(GOAL)))
        sender.start()
        time.sleep(0.2)
        navigator.close(wait=3.0)  # the session ends while the robot has not answered the goal yet
        sender.join(5)
        assert returned["accepted"] is False and "closed" in navigator.last_error
        wait_for(lambda: robot.driving == set() and CancelCode.NONE in robot.answers)
        assert CancelCode.UNKNOWN_GOAL_ID not in robot.answers  # never cancelled before it was answered


def test_a_goal_the_robot_got_just_before_its_link_dropped_is_cancelled_when_it_is_back():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    received, cancelled, held = [], [], []

    def robot(stop):
        def on_goal(query):
            received.append(messages.read_send_goal_request(query.payload.to_bytes())[0])
            held.append(query)  # it drives, and its link drops before it answers

        def on_cancel(query):
            cancelled.append(messages.read_cancel_request(query.payload.to_bytes())[0])
            query.reply(query.key_expr, acknowledge(query.payload.to_bytes()))

        with open_session(BusConfig(listen=(endpoint,))) as session:
            entities = [
                session.declare_queryable(SEND_GOAL, on_goal),
                session.declare_queryable(CANCEL_GOAL, on_cancel),
            ]
            stop.wait()
            held.clear()
            for entity in entities:
                entity.undeclare()

    first, second = threading.Event(), threading.Event()
    thread = threading.Thread(target=robot, args=(first,))
    thread.start()
    time.sleep(0.5)
    with open_session(BusConfig(connect=(endpoint,))) as bus:
        navigator = BusNavigator(bus, BusConfig(), answer_timeout=2.0, cancel_every=0.05)
        threading.Timer(0.3, first.set).start()
        assert not navigator.submit(GOAL)
        thread.join(5)
        assert len(received) == 1 and navigator.unstopped() == [received[0].hex()]  # not forgotten
        back = threading.Thread(target=robot, args=(second,))
        back.start()
        try:
            wait_for(lambda: received[0] in cancelled, timeout=15)  # the link is back: the goal is cancelled
            wait_for(lambda: navigator.unstopped() == [])
        finally:
            second.set()
            back.join(5)
            navigator.close(wait=0.5)


def test_the_lease_is_asked_again_before_every_resend_of_a_goal():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(BusConfig(connect=(endpoint,))) as bus:  # nothing listens there: the goal is re-sent
        navigator = BusNavigator(bus, BusConfig(), answer_timeout=2.0)
        asked, began = [], time.monotonic()

        def guard():
            asked.append(time.monotonic() - began)
            return "the lease ran out" if time.monotonic() - began > 0.5 else None

        navigator.guard = guard
        assert not navigator.submit(GOAL)
        assert len(asked) > 2 and "the lease ran out" in navigator.last_error
        assert time.monotonic() - began < 1.5  # re-sending stopped when the lease did, not at the 2-s timeout
        navigator.close(wait=0.1)


def test_a_closed_navigator_leaves_no_result_thread_behind():
    with robot_and_navigator(send_goal=accept, cancel=acknowledge) as (_, navigator):
        assert navigator.submit(GOAL)
        navigator.close(wait=1.0)
        wait_for(lambda: not [t for t in threading.enumerate() if t.name == "bus-result"], timeout=3)


# -- what the second review found -------------------------------------------------------------------------------


def simulated_robot_connecting_to(endpoint):
    """The simulated robot (a Nav2 action server) in a thread, connecting to ``endpoint`` (it comes up late)."""
    from hredm.execution.house import load_house

    return served_robot(load_house(), BusConfig(connect=(endpoint,)), speedup=1.0)


def test_a_cancel_of_an_earlier_sessions_goal_still_on_its_way_does_not_cancel_the_next_goal():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(BusConfig(listen=(endpoint,))) as bus:
        navigator = BusNavigator(bus, BusConfig(), answer_timeout=5.0)
        left = messages.new_goal_id()
        navigator.cancel_goals([left])  # a session's start, before the robot is up: only the goal hredm left
        time.sleep(1.0)
        with simulated_robot_connecting_to(endpoint) as server:
            assert navigator.submit(Pose(1.3, 3.2))
            time.sleep(0.5)
            assert not navigator.is_complete() and server.active is not None  # not cancelled by its own start
            wait_for(lambda: navigator.unstopped() == [])  # the old goal: "unknown" to this robot, and done with
            navigator.cancel()
            wait_for(lambda: server.active is None)
        navigator.close(wait=0.5)


def test_a_closed_navigators_cancels_do_not_reach_the_next_sessions_goal():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(BusConfig(listen=(endpoint,))) as bus:
        earlier = BusNavigator(bus, BusConfig(), answer_timeout=1.0)
        earlier.cancel_goals([messages.new_goal_id()])
        earlier.close(wait=0.2)  # ended while the robot was away: its cancel is retried after
        with simulated_robot_connecting_to(endpoint) as server:
            later = BusNavigator(bus, BusConfig(), answer_timeout=5.0)
            assert later.submit(Pose(1.3, 3.2))
            wait_for(lambda: earlier.unstopped() == [])
            time.sleep(0.5)
            assert server.active is not None and not later.is_complete()
            later.close(wait=2.0)
            wait_for(lambda: server.active is None)


def test_an_accepted_goal_the_robot_does_not_know_yet_is_cancelled_once_it_does():
    accepted_at, answers = [], []

    def accept_now(payload):
        accepted_at.append(time.monotonic())
        return accept(payload)

    def cancel(payload):  # rclcpp answers the goal before it registers it: "unknown" for a moment
        goal_id, _ = messages.read_cancel_request(payload)
        code = CancelCode.UNKNOWN_GOAL_ID if time.monotonic() - accepted_at[0] < 0.5 else CancelCode.NONE
        answers.append(code)
        return messages.cancel_response(code, [(goal_id, messages.ZERO)] if code is CancelCode.NONE else [])

    with robot_and_navigator(send_goal=accept_now, cancel=cancel) as (_, navigator):
        assert navigator.submit(GOAL)
        navigator.cancel()
        wait_for(lambda: CancelCode.NONE in answers)
        assert answers[0] is CancelCode.UNKNOWN_GOAL_ID and navigator.unstopped() == []


def test_a_failing_stop_listener_does_not_stop_the_canceller(caplog):
    def listener(what, acknowledged):
        raise KeyError("a listener's bug")

    with robot_and_navigator(send_goal=accept, cancel=acknowledge) as (robot, navigator):
        navigator.on_stop = listener
        for _ in range(2):
            assert navigator.submit(GOAL)
            navigator.cancel()
            wait_for(lambda: navigator.unstopped() == [])
        assert len(set(robot.cancels())) == 2 and "an on_stop listener failed" in caplog.text


def test_reports_do_not_hasten_the_retries_of_a_refused_cancel():
    def refuse(payload):
        return messages.cancel_response(CancelCode.REJECTED, [])

    with robot_and_navigator(timeout=5.0, send_goal=accept, cancel=refuse) as (robot, navigator):
        assert navigator.submit(GOAL)
        (goal_id,) = robot.goal_ids()
        report = messages.feedback_message(goal_id, NavFeedback(GOAL, 1.0, 2.0, 0, 3.0), messages.Stamp.now())
        navigator.cancel()

        def cancels_in_a_second(report_every=None):
            began, started = len(robot.cancels()), time.monotonic()
            while time.monotonic() - started < 1.0:
                if report_every is not None:
                    robot.feedback.put(report)
                time.sleep(report_every or 0.01)
            return len(robot.cancels()) - began

        quiet, flooded = cancels_in_a_second(), cancels_in_a_second(report_every=0.01)  # feedback at 100 Hz
        assert flooded <= quiet * 1.5 + 2  # about cancel_every's pace either way (20 a second here), not 100
