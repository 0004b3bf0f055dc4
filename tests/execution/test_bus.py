import contextlib
import threading
import time

import pytest

from hredm.errors import ConfigError
from hredm.execution import messages
from hredm.execution.bus import BusConfig, BusError, BusNavigator, BusSpeaker, RobotServer, open_session
from hredm.execution.house import Pose, load_house
from hredm.execution.skills import Executor, check_catalog
from hredm.execution.speech import LogSpeaker
from hredm.execution.tasks import TaskResult
from tests.execution.helpers import free_port


@pytest.fixture(scope="module")
def house():
    return load_house()


@contextlib.contextmanager
def robot_on_bus(house, prefix="", speedup=40.0):
    """A simulated robot served in a thread on a fresh loopback port; yields (endpoint, server)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = BusConfig(listen=(endpoint,), prefix=prefix)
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
def navigator(endpoint, prefix="", timeout=3.0):
    config = BusConfig(connect=(endpoint,), prefix=prefix)
    with open_session(config) as session:
        yield BusNavigator(session, config, answer_timeout=timeout)


def drive(nav):
    while not nav.is_complete():
        nav.wait(0.05)
    return nav.result()


def test_messages_round_trip_through_cdr():
    stamp = messages.Stamp(12, 345)
    pose, back_stamp, frame = messages.read_pose_stamped(messages.pose_stamped(Pose(1.5, -2.0, 0.7), stamp))
    assert (back_stamp, frame) == (stamp, "map")
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.5, -2.0, 0.7))
    assert messages.read_string(messages.string("Would you like some water?")) == "Would you like some water?"
    name, confidence = messages.read_expression(messages.expression("happy", 0.8, stamp, "face1"))
    assert name == "happy" and confidence == pytest.approx(0.8)
    status = messages.TaskStatus(stamp, "running", Pose(1, 2, 3), 4.5, 6.0, "")
    back = messages.TaskStatus.decode(status.encode())
    assert back.status == "running" and back.distance_remaining == pytest.approx(4.5)
    assert back.pose.yaw == pytest.approx(3.0)
    assert messages.read_cancel(messages.cancel(stamp)) == stamp


def test_the_goal_is_standard_ros2_cdr():
    from rosbags.typesys import Stores, get_typestore

    plain = get_typestore(Stores.ROS2_HUMBLE)  # a store without hredm's additions reads it as Nav2 would
    message = plain.deserialize_cdr(messages.pose_stamped(Pose(2.0, 3.0), messages.Stamp(1, 2)), messages.POSE_STAMPED)
    assert (message.pose.position.x, message.pose.position.y, message.header.frame_id) == (2.0, 3.0, "map")


def test_malformed_bytes_are_a_clear_error():
    with pytest.raises(ValueError, match="not a valid geometry_msgs/msg/PoseStamped message"):
        messages.read_pose_stamped(b"\x00\x01garbage")


def test_a_goal_over_the_bus_is_reached_with_feedback(house):
    with robot_on_bus(house) as (endpoint, server), navigator(endpoint) as nav:
        goal = house.place("kitchen").pose
        assert nav.submit(goal)
        distances = []
        while not nav.is_complete():
            nav.wait(0.05)
            if nav.feedback():
                distances.append(nav.feedback().distance_remaining)
        assert nav.result() is TaskResult.SUCCEEDED
        assert server.robot.pose.distance(goal) <= 0.1
        assert nav.feedback().pose.distance(goal) <= 0.1
        assert distances[0] > 3 and distances[-1] < 0.5


def test_a_cancel_over_the_bus_stops_the_robot(house):
    with robot_on_bus(house, speedup=5) as (endpoint, server), navigator(endpoint) as nav:
        assert nav.submit(house.place("bathroom").pose)
        time.sleep(0.5)
        nav.cancel()
        assert drive(nav) is TaskResult.CANCELED
        stopped = server.robot.pose
        time.sleep(0.3)
        assert server.robot.pose == stopped and stopped.distance(house.place("bathroom").pose) > 2


def test_an_unreachable_goal_is_refused_with_the_reason(house):
    with robot_on_bus(house) as (endpoint, _), navigator(endpoint) as nav:
        assert not nav.submit(Pose(4.05, 0.5))
        assert nav.last_error.startswith("goal blocked")
        assert nav.result() is TaskResult.FAILED


def test_a_robot_that_never_answers_times_out():
    with navigator(f"tcp/127.0.0.1:{free_port()}", timeout=0.5) as nav:
        started = time.monotonic()
        assert not nav.submit(Pose(1.0, 1.0))
        assert time.monotonic() - started < 3
        assert nav.last_error == "no robot answered on 'goal_pose' within 0.5 s"


def test_prefixes_keep_robots_apart(house):
    with robot_on_bus(house, prefix="robot1") as (endpoint, _):
        with navigator(endpoint, prefix="robot2", timeout=0.5) as other:
            assert not other.submit(house.place("kitchen").pose)
        with navigator(endpoint, prefix="robot1") as mine:
            assert mine.submit(house.place("kitchen").pose)
            assert drive(mine) is TaskResult.SUCCEEDED


def test_speech_and_expressions_reach_the_robot(house):
    with robot_on_bus(house) as (endpoint, server), navigator(endpoint) as nav:
        speaker = BusSpeaker(nav)
        deadline = time.monotonic() + 5
        while not server.speaker.spoken and time.monotonic() < deadline:
            speaker.speak("Would you like some water?")
            nav.show_expression("face7", "sad", 0.75)
            time.sleep(0.2)
        assert server.speaker.spoken[0] == "Would you like some water?"
        assert server.expressions["face7"][0] == "sad"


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
