import contextlib
import threading
import time

import numpy as np
import pytest

from hredm.errors import BusError, ConfigError
from hredm.execution import messages
from hredm.execution.bus.action_server import RobotServer
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.bus.session import BusConfig, open_session
from hredm.execution.bus.speaker import BusSpeaker
from hredm.execution.house import Pose, load_house
from hredm.execution.messages import ZERO
from hredm.execution.skills import Executor, check_catalog
from hredm.execution.speech import LogSpeaker
from hredm.execution.tasks import TaskResult
from tests.execution.helpers import free_port


@pytest.fixture(scope="module")
def house():
    return load_house()


@contextlib.contextmanager
def robot_on_bus(house, prefix="", speedup=40.0, **link):
    """A simulated robot served in a thread on a fresh loopback port; yields (endpoint, server)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = BusConfig(listen=(endpoint,), prefix=prefix, **link)
    stop, ready, holder = threading.Event(), threading.Event(), {}

    def serve():
        with open_session(config) as session:
            holder["server"] = RobotServer(session, config, house, LogSpeaker(), speedup=speedup)
            ready.set()
            holder["server"].serve(stop)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    assert ready.wait(10)
    try:
        yield endpoint, holder["server"]
    finally:
        stop.set()
        thread.join(10)


@contextlib.contextmanager
def navigator(endpoint, prefix="", timeout=3.0, **link):
    config = BusConfig(connect=(endpoint,), prefix=prefix, **link)
    with open_session(config) as session:
        yield BusNavigator(session, config, answer_timeout=timeout)


def drive(nav):
    while not nav.is_complete():
        nav.wait(0.05)
    return nav.result()


def test_the_action_messages_round_trip_through_cdr():
    goal_id, stamp = messages.new_goal_id(), messages.Stamp(12, 345)
    back_id, pose, frame = messages.read_send_goal_request(
        messages.send_goal_request(goal_id, Pose(1.5, -2.0, 0.7), stamp)
    )
    assert (back_id, frame) == (goal_id, "map")
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.5, -2.0, 0.7))
    assert messages.read_send_goal_response(messages.send_goal_response(True, stamp)) == (True, stamp)
    assert messages.read_get_result_request(messages.get_result_request(goal_id)) == goal_id
    result = messages.Result(messages.GoalStatus.ABORTED, 308, "goal blocked")
    assert messages.read_get_result_response(messages.get_result_response(result)) == result
    assert messages.read_cancel_request(messages.cancel_request(messages.EVERY_GOAL)) == (messages.EVERY_GOAL, ZERO)
    code, ids = messages.read_cancel_response(messages.cancel_response(messages.CancelCode.NONE, [(goal_id, stamp)]))
    assert code is messages.CancelCode.NONE and ids == [goal_id]
    feedback = messages.NavFeedback(Pose(1, 2, 3), 4.5, 6.25, 1, 7.5)
    assert messages.read_feedback_message(messages.feedback_message(goal_id, feedback, stamp))[1] == pytest.approx(
        feedback
    )
    running = [(goal_id, messages.GoalStatus.EXECUTING)]
    assert (
        messages.read_status_array(messages.status_array([(goal_id, stamp, messages.GoalStatus.EXECUTING)])) == running
    )
    assert messages.read_string(messages.string("Would you like some water?")) == "Would you like some water?"
    assert messages.read_expression(messages.expression("happy", 0.5, stamp, "camera")) == ("happy", 0.5, "camera")
    assert messages.read_ids_list(messages.ids_list(["face1", "face2"], stamp, "camera")) == ["face1", "face2"]


def test_humbles_result_is_empty_and_jazzys_carries_nav2s_error():
    done = messages.Result(messages.GoalStatus.SUCCEEDED)
    humble = messages.get_result_response(done, "humble")
    # CDR header, int8 status, then std_msgs/Empty as ROS serialises it: one uint8.
    assert humble == b"\x00\x01\x00\x00\x04\x00"
    assert messages.read_get_result_response(humble) == done  # no error code in Humble's layout
    jazzy = messages.read_get_result_response(messages.get_result_response(done, "jazzy"))
    assert jazzy.error_code == 0 and jazzy.error_msg == ""


def test_the_goal_is_the_interface_files_navigate_to_pose():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    # A store built here from the shipped .action text alone (no hredm helpers) reads hredm's goal.
    store = get_typestore(Stores.ROS2_HUMBLE)
    text = (messages.INTERFACES / "nav2_msgs/jazzy/action/NavigateToPose.action").read_text().split("---")[0]
    store.register(get_types_from_msg(text, "nav2_msgs/action/NavigateToPose_Goal"))
    store.register(
        get_types_from_msg(
            "unique_identifier_msgs/UUID goal_id\nnav2_msgs/action/NavigateToPose_Goal goal\n", "x/msg/SendGoal"
        )
    )
    goal_id = messages.new_goal_id()
    message = store.deserialize_cdr(
        messages.send_goal_request(goal_id, Pose(2.0, 3.0), messages.Stamp(1, 2)), "x/msg/SendGoal"
    )
    assert bytes(message.goal_id.uuid) == goal_id and message.goal.behavior_tree == ""
    assert (message.goal.pose.pose.position.x, message.goal.pose.header.frame_id) == (2.0, "map")


def test_malformed_bytes_are_a_clear_error():
    with pytest.raises(ValueError, match="not a valid nav2_msgs/action/NavigateToPose_SendGoal_Request message"):
        messages.read_send_goal_request(b"\x00\x01garbage")
    good = messages.send_goal_request(messages.new_goal_id(), Pose(1, 1), messages.Stamp(1, 1))
    with pytest.raises(ValueError, match="not a valid"):
        messages.read_send_goal_request(good[:40])  # truncated
    with pytest.raises(ValueError, match="goal status 9 is not"):
        messages.read_get_result_response(b"\x00\x01\x00\x00\x09\x00")


def test_a_robots_audio_is_audio_commons_audio_data():
    pcm = np.arange(-4, 4, dtype="<i2").tobytes()
    data = messages.audio_data(pcm)
    assert data == b"\x00\x01\x00\x00" + len(pcm).to_bytes(4, "little") + pcm  # CDR: a header, a length, the bytes
    assert messages.read_audio_data(data) == pcm
    with pytest.raises(ValueError, match="not a valid audio_common_msgs/msg/AudioData message"):
        messages.read_audio_data(data[:4] + (1000).to_bytes(4, "little") + pcm)  # claims more bytes than it has


RMW_ZENOH = {"ros_transport": "rmw_zenoh", "domain_id": 7}


@pytest.mark.parametrize("link", [{}, RMW_ZENOH], ids=["bridge", "rmw_zenoh"])
def test_a_goal_over_the_bus_is_reached_with_feedback(house, link):
    with robot_on_bus(house, "robot1", **link) as (endpoint, server), navigator(endpoint, "robot1", **link) as nav:
        goal = house.place("kitchen").pose
        assert nav.submit(goal)
        distances = []
        while not nav.is_complete():
            nav.wait(0.05)
            if nav.feedback():
                distances.append(nav.feedback().distance_remaining)
        assert nav.result() is TaskResult.SUCCEEDED
        assert server.robot.pose.distance(goal) <= 0.1
        # The last feedback may arrive a moment after the status (another key).
        deadline = time.monotonic() + 2
        while nav.feedback().pose.distance(goal) > 0.1 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert nav.feedback().pose.distance(goal) <= 0.1
        assert distances[0] > 3 and distances[-1] < distances[0] / 2  # reports every 0.1 s of a fast robot


@pytest.mark.parametrize("link", [{}, RMW_ZENOH], ids=["bridge", "rmw_zenoh"])
def test_a_cancel_over_the_bus_stops_the_robot(house, link):
    with robot_on_bus(house, speedup=5, **link) as (endpoint, server), navigator(endpoint, **link) as nav:
        assert nav.submit(house.place("bathroom").pose)
        time.sleep(0.5)
        nav.cancel()
        assert drive(nav) is TaskResult.CANCELED
        stopped = server.robot.pose
        time.sleep(0.3)
        assert server.robot.pose == stopped and stopped.distance(house.place("bathroom").pose) > 2


def test_an_unreachable_goal_is_aborted_with_nav2s_error_code(house):
    with robot_on_bus(house) as (endpoint, _), navigator(endpoint) as nav:
        assert nav.submit(Pose(4.05, 0.5))  # accepted, as Nav2 accepts a goal it then fails to plan
        assert drive(nav) is TaskResult.FAILED
        assert nav.last_error.startswith("the robot aborted the goal: goal blocked")
        assert nav.last_error.endswith("(error 308)") and not nav.lost


def test_a_goal_in_another_frame_is_rejected(house):
    with robot_on_bus(house) as (endpoint, server):
        config = BusConfig(connect=(endpoint,))
        with open_session(config) as session:
            nav = BusNavigator(session, config, answer_timeout=3, frame_id="odom")
            assert not nav.submit(house.place("kitchen").pose)
            assert nav.last_error == "the robot rejected the goal" and not nav.lost
            assert nav.result() is TaskResult.FAILED and server.active is None
            nav.close()


def test_a_robot_that_never_answers_times_out():
    with navigator(f"tcp/127.0.0.1:{free_port()}", timeout=0.5) as nav:
        started = time.monotonic()
        assert not nav.submit(Pose(1.0, 1.0))
        assert time.monotonic() - started < 3
        assert nav.last_error == (
            "the robot did not answer the goal: nothing on the bus answered 'navigate_to_pose/_action/send_goal' "
            "within 0.5 s"
        )
        # Nothing on the bus ever served send_goal while it was sent: the goal cannot be anywhere, nothing to cancel
        # (a link that dropped after the goal arrived is another case: test_action_faults.py).
        assert nav.lost and nav.unstopped() == []


def test_transports_and_domains_keep_robots_apart(house):
    with robot_on_bus(house, **RMW_ZENOH) as (endpoint, _):
        with navigator(endpoint, timeout=0.5) as bridged:  # the bridge's keys: nothing answers
            assert not bridged.submit(house.place("kitchen").pose)
        with navigator(endpoint, timeout=0.5, ros_transport="rmw_zenoh", domain_id=8) as other_domain:
            assert not other_domain.submit(house.place("kitchen").pose)
            assert "nothing on the bus answered '8/navigate_to_pose/_action/send_goal/" in other_domain.last_error
    with pytest.raises(ConfigError, match="ROS domain id 233"):
        BusConfig(ros_transport="rmw_zenoh", domain_id=233)
    with pytest.raises(ConfigError, match="ROS transport 'dds'"):
        BusConfig(ros_transport="dds")


def test_prefixes_keep_robots_apart(house):
    with robot_on_bus(house, prefix="robot1") as (endpoint, _):
        with navigator(endpoint, prefix="robot2", timeout=0.5) as other:
            assert not other.submit(house.place("kitchen").pose)
        with navigator(endpoint, prefix="robot1") as mine:
            assert mine.submit(house.place("kitchen").pose)
            assert drive(mine) is TaskResult.SUCCEEDED


@pytest.mark.parametrize("link", [{}, RMW_ZENOH], ids=["bridge", "rmw_zenoh"])
def test_speech_and_expressions_reach_the_robot(house, link):
    with robot_on_bus(house, **link) as (endpoint, server), navigator(endpoint, **link) as nav:
        speaker = BusSpeaker(nav)
        deadline = time.monotonic() + 5
        while not server.speaker.spoken and time.monotonic() < deadline:
            speaker.speak("Would you like some water?")
            nav.show_expression("face7", "sad", 0.75)
            time.sleep(0.2)
        while "face7" not in server.expressions and time.monotonic() < deadline:
            time.sleep(0.05)
        assert server.speaker.spoken[0] == "Would you like some water?"
        assert server.expressions["face7"] == ("sad", pytest.approx(0.75), "camera")  # ROS4HRI, a real frame id
        deadline = time.monotonic() + 5
        while not server.tracked and time.monotonic() < deadline:
            nav.show_faces(["face7", "face9"])
            time.sleep(0.1)
        assert server.tracked == ["face7", "face9"]  # humans/faces/tracked
        with pytest.raises(ConfigError, match="face id '7': expected a ROS 2 name token"):
            nav.show_expression("7", "sad", 0.5)


def test_a_behavior_executes_across_the_bus(house):
    from hredm.catalogs import load_catalog

    catalog = load_catalog("simulation")
    skills = check_catalog(catalog, house)["eating"]
    with robot_on_bus(house) as (endpoint, server), navigator(endpoint) as nav:
        speaker = BusSpeaker(nav)
        outcome = Executor.for_bus(nav, speaker, house).execute(catalog.behavior("eating"), skills)
        assert outcome.succeeded, outcome.reason
        assert server.robot.pose.distance(house.place("dining_table").pose) <= 0.1
        assert outcome.path_length > 4


def test_bad_bus_settings_are_clear_errors():
    with (
        pytest.raises(ConfigError, match="endpoint 'localhost': expected <protocol>/<address>"),
        open_session(BusConfig(listen=("localhost",))),
    ):
        pass
    with (
        pytest.raises(ConfigError, match="bus mode 'broker': expected peer, client or router"),
        open_session(BusConfig(mode="broker")),
    ):
        pass
    endpoint = (f"tcp/127.0.0.1:{free_port()}",)
    with (
        open_session(BusConfig(listen=endpoint)),
        pytest.raises(BusError, match="cannot open the bus"),
        open_session(BusConfig(listen=endpoint)),
    ):
        pass
