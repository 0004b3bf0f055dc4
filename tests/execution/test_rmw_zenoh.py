"""rmw_zenoh's wire format, checked against published reference values and against an implementation hredm did not
write: zenoh-ros2-sdk (ROBOTIS' pure-Python rmw_zenoh peer), run in this process as "the robot" on loopback.

The sdk never fetches anything here: every message definition it needs is given to it (a messages folder of
``.msg`` files and explicit definitions), and its git fetcher is replaced by one that raises and is checked.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

sdk = pytest.importorskip("zenoh_ros2_sdk")

from zenoh_ros2_sdk import _cache as sdk_cache  # noqa: E402
from zenoh_ros2_sdk import discovery as sdk_discovery  # noqa: E402
from zenoh_ros2_sdk import message_registry as sdk_registry  # noqa: E402
from zenoh_ros2_sdk import session as sdk_session  # noqa: E402
from zenoh_ros2_sdk.attachment import Attachment as SdkAttachment  # noqa: E402
from zenoh_ros2_sdk.entity import EndpointEntity, EntityKind, NodeEntity  # noqa: E402
from zenoh_ros2_sdk.keyexpr import endpoint_liveliness_keyexpr, node_liveliness_keyexpr  # noqa: E402
from zenoh_ros2_sdk.utils import compute_service_type_hash, get_type_hash  # noqa: E402

from hredm.errors import ConfigError  # noqa: E402
from hredm.execution import messages, rmw_zenoh  # noqa: E402
from hredm.execution.bus.session import BusConfig, open_session  # noqa: E402
from hredm.execution.house import Pose  # noqa: E402
from hredm.execution.rmw_zenoh import Attachment, RmwZenohTransport  # noqa: E402
from tests.execution.helpers import free_port  # noqa: E402

DOMAIN = 7
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
CANCEL_GOAL, SEND_GOAL = "action_msgs/srv/CancelGoal", "nav2_msgs/action/NavigateToPose_SendGoal"
# Common ROS 2 definitions the robot (the sdk) is given, as in ros2/common_interfaces and rcl_interfaces (Jazzy).
COMMON = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/String": "string data\n",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/msg/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "nav2_msgs/action/NavigateToPose_Goal": "geometry_msgs/PoseStamped pose\nstring behavior_tree\n",
}


# -- the sdk must not reach the network --------------------------------------------------------------------------


@pytest.fixture(scope="module", autouse=True)
def no_fetching():
    """Replace the sdk's git fetcher by one that raises; any attempt fails the module (the sdk swallows errors)."""
    attempts: list[tuple[Any, ...]] = []

    def refuse(*args: Any, **kwargs: Any) -> None:
        attempts.append(args)
        raise RuntimeError(f"zenoh-ros2-sdk tried to fetch message definitions {args}: every one must be given")

    with pytest.MonkeyPatch.context() as patch:
        for module in (sdk_cache, sdk_registry):
            patch.setattr(module, "clone_to_cache", refuse)
            patch.setattr(module, "get_message_file_path", refuse)
        yield attempts
    assert not attempts, f"zenoh-ros2-sdk tried to fetch definitions: {attempts}"


# -- reference values --------------------------------------------------------------------------------------------


def test_message_hashes_match_published_ones():
    # docs/design.md of ros2/rmw_zenoh (String); a Jazzy wire-test suite of another client (GoalStatusArray).
    assert rmw_zenoh.message_type_hash("std_msgs/msg/String") == STRING_HASH
    assert rmw_zenoh.message_type_hash("action_msgs/msg/GoalStatusArray") == (
        "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e"
    )


def test_service_hashes_match_published_ones(monkeypatch):
    assert rmw_zenoh.service_type_hash(CANCEL_GOAL) == (
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"
    )
    # AddTwoInts (rmw_zenoh's design.md) and the Fibonacci action's parts (the Jazzy keys another client checks),
    # from their definitions as rosidl derives an action's messages.
    from rosbags.typesys import get_types_from_msg

    fib = "example_interfaces/action/Fibonacci"
    texts = {
        "example_interfaces/srv/AddTwoInts_Request": "int64 a\nint64 b\n",
        "example_interfaces/srv/AddTwoInts_Response": "int64 sum\n",
        f"{fib}_Goal": "int32 order\n",
        f"{fib}_Result": "int32[] sequence\n",
        f"{fib}_Feedback": "int32[] sequence\n",
        f"{fib}_SendGoal_Request": f"unique_identifier_msgs/UUID goal_id\n{fib}_Goal goal\n",
        f"{fib}_SendGoal_Response": "bool accepted\nbuiltin_interfaces/Time stamp\n",
        f"{fib}_GetResult_Request": "unique_identifier_msgs/UUID goal_id\n",
        f"{fib}_GetResult_Response": f"int8 status\n{fib}_Result result\n",
        f"{fib}_FeedbackMessage": f"unique_identifier_msgs/UUID goal_id\n{fib}_Feedback feedback\n",
    }
    extra = {name: next(iter(get_types_from_msg(text, name).values())) for name, text in texts.items()}
    known = dict(rmw_zenoh._definitions()) | extra
    monkeypatch.setattr(rmw_zenoh, "_definitions", lambda: known)
    service, message = rmw_zenoh.service_type_hash.__wrapped__, rmw_zenoh.message_type_hash.__wrapped__
    assert service("example_interfaces/srv/AddTwoInts").endswith(
        "e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
    )
    assert service(f"{fib}_SendGoal").endswith("d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557")
    assert service(f"{fib}_GetResult").endswith("1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57")
    assert message(f"{fib}_FeedbackMessage").endswith(
        "c1de71afd52e49a89c53d8262366884185bc0a02f78ce051c4e46b0a7fe59bb2"
    )


def test_hashes_agree_with_the_sdks_own():
    assert get_type_hash("std_msgs/msg/String", "string data\n") == rmw_zenoh.message_type_hash("std_msgs/msg/String")
    request, response = _parts(messages.INTERFACES / "action_msgs/srv/CancelGoal.srv")
    dependencies = {
        "action_msgs/msg/GoalInfo": (messages.INTERFACES / "action_msgs/msg/GoalInfo.msg").read_text(),
        "unique_identifier_msgs/msg/UUID": (messages.INTERFACES / "unique_identifier_msgs/msg/UUID.msg").read_text(),
        "builtin_interfaces/msg/Time": COMMON["builtin_interfaces/msg/Time"],
    }
    theirs = compute_service_type_hash(CANCEL_GOAL, request, response, dependencies)
    assert theirs == rmw_zenoh.service_type_hash(CANCEL_GOAL)


def test_an_unknown_or_malformed_type_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown"):
        rmw_zenoh.message_type_hash("std_msgs/msg/Nothing")
    with pytest.raises(ConfigError, match=r"<package>/<msg\|srv\|action>/<Name>"):
        rmw_zenoh.dds_type_name("std_msgs/String")
    with pytest.raises(ConfigError, match="unknown"):
        rmw_zenoh.service_type_hash("std_msgs/srv/Nothing")


# -- keys and tokens ---------------------------------------------------------------------------------------------


def test_keys_follow_rmw_zenoh():
    transport = RmwZenohTransport(0, "robot1")
    assert transport.topic_key("hredm/speech", "std_msgs/msg/String") == (
        f"0/robot1/hredm/speech/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    send_goal = transport.service_key("navigate_to_pose/_action/send_goal", SEND_GOAL)
    assert send_goal == (
        "0/robot1/navigate_to_pose/_action/send_goal/nav2_msgs::action::dds_::NavigateToPose_SendGoal_/"
        + rmw_zenoh.service_type_hash(SEND_GOAL)
    )
    feedback = transport.topic_key("navigate_to_pose/_action/feedback", messages.FEEDBACK_MESSAGE)
    assert "/nav2_msgs::action::dds_::NavigateToPose_FeedbackMessage_/RIHS01_" in feedback
    cancel = RmwZenohTransport(3, "").service_key("navigate_to_pose/_action/cancel_goal", CANCEL_GOAL)
    assert cancel.startswith("3/navigate_to_pose/_action/cancel_goal/action_msgs::srv::dds_::CancelGoal_/RIHS01_")


def test_tokens_are_those_the_sdk_builds():
    transport = RmwZenohTransport(DOMAIN, "robot1")
    keys = transport.token_keys(
        "aac3178e146ba6f1fc6e6a4085e77f21",
        publishers=[("hredm/speech", "std_msgs/msg/String")],
        clients=[("navigate_to_pose/_action/cancel_goal", CANCEL_GOAL)],
    )
    node = NodeEntity(DOMAIN, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "hredm", "/robot1", enclave="%")
    speech = EndpointEntity(
        node, 1, EntityKind.PUBLISHER, "/robot1/hredm/speech", "std_msgs::msg::dds_::String_", STRING_HASH,
        "::,10:,:,:,,",
    )  # fmt: skip
    cancel = EndpointEntity(
        node, 2, EntityKind.CLIENT, "/robot1/navigate_to_pose/_action/cancel_goal",
        "action_msgs::srv::dds_::CancelGoal_", rmw_zenoh.service_type_hash(CANCEL_GOAL), "::,10:,:,:,,",
    )  # fmt: skip
    assert keys == [
        node_liveliness_keyexpr(node),
        endpoint_liveliness_keyexpr(speech),
        endpoint_liveliness_keyexpr(cancel),
    ]
    assert keys[0] == f"@ros2_lv/{DOMAIN}/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%robot1/hredm"
    parsed = sdk_discovery._parse_liveliness_keyexpr(keys[1])
    assert parsed is not None
    assert (parsed["namespace"], parsed["node_name"], parsed["qualified_name"]) == (
        "/robot1",
        "hredm",
        "/robot1/hredm/speech",
    )


def test_qos_part_leaves_rmw_zenoh_defaults_empty():
    assert rmw_zenoh.QoS(depth=7).keyexpr() == "::,7:,:,:,,"  # the talker's, in rmw_zenoh's design.md
    assert rmw_zenoh.STATUS_QOS.keyexpr() == ":1:,1:,:,:,,"
    assert rmw_zenoh.QoS(reliable=False, depth=rmw_zenoh.DEFAULT_DEPTH).keyexpr() == "2::,:,:,:,,"


@pytest.mark.parametrize("domain_id", [-1, 233, True, "0", 1.0])
def test_a_bad_domain_id_is_refused(domain_id):
    with pytest.raises(ConfigError, match="from 0 to 232"):
        RmwZenohTransport(domain_id, "robot1")


@pytest.mark.parametrize("namespace", ["1robot", "robot1/", "a//b", "ro bot", "robot*", "a/#"])
def test_a_bad_namespace_is_refused(namespace):
    with pytest.raises(ConfigError, match="namespace"):
        RmwZenohTransport(0, namespace)


@pytest.mark.parametrize("node_name", ["1hredm", "hr/edm", "", "hredm$"])
def test_a_bad_node_name_is_refused(node_name):
    with pytest.raises(ConfigError, match="node name"):
        RmwZenohTransport(0, "robot1", node_name)


@pytest.mark.parametrize("name", ["/odom", "odom/", "a//b", "", "odom/**", "2d/map"])
def test_a_bad_name_is_refused(name):
    with pytest.raises(ConfigError, match="relative to the namespace"):
        RmwZenohTransport(0, "robot1").topic_key(name, "std_msgs/msg/String")


# -- attachments -------------------------------------------------------------------------------------------------


def test_an_rmw_zenoh_attachment_decodes():
    # A Jazzy talker's (rmw_zenoh_cpp 0.2.13) third sample, as captured in a published interop test.
    captured = bytes.fromhex("0300000000000000dca5f02d39ace8181031b1bb10e2fda68e3b7018e216540748")
    attachment = Attachment.decode(captured)
    assert attachment.sequence_number == 3
    assert attachment.source_gid == bytes.fromhex("31b1bb10e2fda68e3b7018e216540748")
    assert attachment.encode() == captured


def test_attachments_count_and_agree_with_the_sdk():
    transport = RmwZenohTransport(0, "robot1")
    first, second = (SdkAttachment.from_bytes(transport.attachment()) for _ in range(2))
    assert (first.sequence_id, second.sequence_id) == (1, 2)
    assert first.gid == second.gid == transport.gid and len(transport.gid) == 16
    assert abs(first.timestamp_ns - time.time_ns()) < 10**9
    theirs = SdkAttachment(sequence_id=9, timestamp_ns=123, gid=bytes(range(16))).to_bytes()
    assert Attachment.decode(theirs) == Attachment(9, 123, bytes(range(16)))


@pytest.mark.parametrize(
    ("data", "why"),
    [
        (b"", "33 bytes"),
        (bytes(32), "33 bytes"),
        (bytes(16) + b"\x10" + bytes(17), "33 bytes"),
        (bytes(16) + b"\x08" + bytes(16), "GID length is 16, got 8"),
    ],
)
def test_a_malformed_attachment_is_a_clear_error(data, why):
    with pytest.raises(ValueError, match=why):
        Attachment.decode(data)


def test_an_attachment_that_cannot_be_written_is_a_clear_error():
    with pytest.raises(ValueError, match="16 bytes, got 4"):
        Attachment(1, 0, b"abcd").encode()
    with pytest.raises(ValueError, match="int64"):
        Attachment(2**63, 0, bytes(16)).encode()


# -- with the sdk as the robot, on loopback ----------------------------------------------------------------------


@dataclass
class Robot:
    hredm: Any  # hredm's Zenoh session (listening on 127.0.0.1)
    sdk: Any  # the sdk's ZenohSession, connected to it
    port: int


def _parts(path: Path) -> tuple[str, str]:
    request, response = path.read_text().split("---\n")
    return request, response


def _messages_folder(root: Path) -> Path:
    """The robot's message definitions, laid out as the sdk's registry reads them (<pkg>/<msg>/<Name>.msg)."""
    files = {name: text for name, text in COMMON.items()}
    for name in ("action_msgs/msg/GoalInfo", "unique_identifier_msgs/msg/UUID"):
        files[name] = (messages.INTERFACES / f"{name}.msg").read_text()
    for name, text in files.items():
        (root / f"{name}.msg").parent.mkdir(parents=True, exist_ok=True)
        (root / f"{name}.msg").write_text(text)
    return root


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    port = free_port()
    folder = _messages_folder(tmp_path_factory.mktemp("robot_messages"))
    with pytest.MonkeyPatch.context() as patch, open_session(BusConfig(listen=(f"tcp/127.0.0.1:{port}",))) as session:
        # The sdk's session: a peer that connects to hredm's, listens nowhere, scouts nothing.
        override = "listen/endpoints=[];scouting/multicast/enabled=false;scouting/gossip/enabled=false"
        patch.setenv("ZENOH_CONFIG_OVERRIDE", override)
        patch.setattr(sdk_session.ZenohSession, "_instance", None)
        patch.setattr(sdk_registry, "_registry", sdk_registry.MessageRegistry(str(folder)))
        robot_session = sdk_session.ZenohSession.get_instance("127.0.0.1", port)
        try:
            yield Robot(session, robot_session, port)
        finally:
            robot_session.close()


def _until(condition: Any, attempt: Any = None, timeout: float = 3.0) -> bool:
    """Try ``attempt`` until ``condition()`` holds (declarations take a moment to reach the other peer)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if attempt is not None:
            attempt()
        if condition():
            return True
        time.sleep(0.05)
    return False


def test_the_robot_hears_what_hredm_publishes(robot):
    transport = RmwZenohTransport(DOMAIN, "robot1")
    heard: list[str] = []
    attachments: list[bytes] = []
    key = transport.topic_key("hredm/speech", "std_msgs/msg/String")
    subscriber = sdk.ROS2Subscriber(
        "/robot1/hredm/speech", "std_msgs/msg/String", lambda msg: heard.append(msg.data),
        msg_definition=COMMON["std_msgs/msg/String"], domain_id=DOMAIN, router_port=robot.port,
    )  # fmt: skip
    raw = robot.sdk.session.declare_subscriber(key, lambda sample: attachments.append(sample.attachment.to_bytes()))
    try:
        assert subscriber.keyexpr == key  # the sdk computed the same type hash from the .msg text
        publish = lambda: robot.hredm.put(key, messages.string("hello"), attachment=transport.attachment())  # noqa: E731
        assert _until(lambda: heard and attachments, publish)
        assert heard[0] == "hello"
        received = SdkAttachment.from_bytes(attachments[0])
        assert received.gid == transport.gid and received.sequence_id >= 1
    finally:
        raw.undeclare()
        subscriber.close()


def _call(robot: Robot, transport: RmwZenohTransport, key: str, request: bytes) -> tuple[bytes, Attachment, int]:
    """One service call as rmw_zenoh makes it (a query with an attachment), retried until the server is known."""
    import zenoh

    answer: list[tuple[bytes, Attachment, int]] = []

    def ask() -> None:
        attachment = transport.attachment()
        number = Attachment.decode(attachment).sequence_number
        replies = robot.hredm.get(
            key, payload=request, attachment=attachment, target=zenoh.QueryTarget.ALL_COMPLETE, timeout=2.0
        )
        for reply in replies:
            if reply.ok is None and reply.err.payload.to_bytes() == b"Timeout":
                continue  # a loaded machine (CI beside a training run): ask again, until _until's deadline
            assert reply.ok is not None, f"the robot answered an error: {reply.err.payload.to_bytes()!r}"
            answer.append((reply.ok.payload.to_bytes(), Attachment.decode(reply.ok.attachment.to_bytes()), number))

    assert _until(lambda: answer, ask, timeout=10.0), f"no answer on {key}"
    return answer[0]


def test_the_robot_answers_a_cancel(robot):
    transport = RmwZenohTransport(DOMAIN, "robot1")
    asked: list[Any] = []

    def cancel(request: Any) -> Any:
        asked.append(bytes(request.goal_info.goal_id.uuid))
        return server.response_msg_class(return_code=2, goals_canceling=[])

    sdk_registry.get_registry().load_message_type("action_msgs/msg/GoalInfo")  # from the folder, with its own
    request_text, response_text = _parts(messages.INTERFACES / "action_msgs/srv/CancelGoal.srv")
    server = sdk.ROS2ServiceServer(
        "/robot1/navigate_to_pose/_action/cancel_goal", CANCEL_GOAL, cancel,
        request_definition=request_text.replace("GoalInfo", "action_msgs/GoalInfo"),
        response_definition=response_text.replace("GoalInfo[]", "action_msgs/GoalInfo[]"),
        domain_id=DOMAIN, router_port=robot.port,
    )  # fmt: skip
    try:
        key = transport.service_key("navigate_to_pose/_action/cancel_goal", CANCEL_GOAL)
        assert server.keyexpr == key  # the sdk hashed the service itself, from the .srv and its .msg files
        goal_id = messages.new_goal_id()
        payload, attachment, number = _call(robot, transport, key, messages.cancel_request(goal_id))
        assert messages.read_cancel_response(payload) == (messages.CancelCode.UNKNOWN_GOAL_ID, [])
        assert asked == [goal_id]
        assert (attachment.sequence_number, attachment.source_gid) == (number, transport.gid)  # echoed, as rmw_zenoh
    finally:
        server.close()


def test_the_robot_answers_a_goal(robot):
    transport = RmwZenohTransport(DOMAIN, "robot1")
    goals: list[tuple[float, float, str]] = []

    def accept(request: Any) -> Any:
        pose = request.goal.pose
        goals.append((pose.pose.position.x, pose.pose.position.y, pose.header.frame_id))
        stamp = robot.sdk.store.types["builtin_interfaces/msg/Time"](sec=12, nanosec=34)
        return server.response_msg_class(accepted=True, stamp=stamp)

    registry = sdk_registry.get_registry()
    registry.load_message_type("nav2_msgs/action/NavigateToPose_Goal")
    registry.load_message_type("unique_identifier_msgs/msg/UUID")
    # The sdk hashes services of <pkg>/srv/ only: an action's SendGoal hash is given to it (checked above against
    # the Fibonacci action's published hashes); its key, attachment and CDR are the sdk's own.
    server = sdk.ROS2ServiceServer(
        "/robot1/navigate_to_pose/_action/send_goal", SEND_GOAL, accept,
        request_definition="unique_identifier_msgs/UUID goal_id\nnav2_msgs/action/NavigateToPose_Goal goal\n",
        response_definition="bool accepted\nbuiltin_interfaces/Time stamp\n",
        domain_id=DOMAIN, router_port=robot.port, type_hash=rmw_zenoh.service_type_hash(SEND_GOAL),
    )  # fmt: skip
    try:
        key = transport.service_key("navigate_to_pose/_action/send_goal", SEND_GOAL)
        assert server.keyexpr == key
        request = messages.send_goal_request(messages.new_goal_id(), Pose(1.5, -2.0, 0.3), messages.ZERO)
        payload, attachment, number = _call(robot, transport, key, request)
        assert messages.read_send_goal_response(payload) == (True, messages.Stamp(12, 34))
        assert goals == [(1.5, -2.0, "map")]
        assert attachment.sequence_number == number
    finally:
        server.close()


def test_the_robot_sees_hredm_as_a_node(robot):
    transport = RmwZenohTransport(DOMAIN, "robot1")
    tokens = transport.declare_node(
        robot.hredm,
        publishers=[("hredm/speech", "std_msgs/msg/String")],
        subscribers=[("navigate_to_pose/_action/status", messages.STATUS_ARRAY, rmw_zenoh.STATUS_QOS)],
        clients=[("navigate_to_pose/_action/cancel_goal", CANCEL_GOAL)],
    )
    where = {"domain_id": DOMAIN, "router_port": robot.port, "timeout": 0.3}
    found: dict[str, Any] = {}

    def look() -> None:
        found["topic"] = sdk.get_topic_info("/robot1/hredm/speech", verbose=True, **where)
        found["service"] = sdk.get_service_info("/robot1/navigate_to_pose/_action/cancel_goal", verbose=True, **where)

    try:
        assert _until(lambda: found["topic"] is not None and found["service"] is not None, look)
        (publisher,) = found["topic"].publishers
        assert (publisher.node_name, publisher.node_namespace) == ("hredm", "/robot1")
        assert (publisher.topic_type, publisher.type_hash) == ("std_msgs/msg/String", STRING_HASH)
        assert found["service"].client_count == 1 and found["service"].service_types == [CANCEL_GOAL]
        status = sdk.get_topic_info("/robot1/navigate_to_pose/_action/status", verbose=True, **where)
        assert status is not None and status.subscribers[0].qos == ":1:,1:,:,:,,"
    finally:
        for token in tokens:
            token.undeclare()
    assert _until(lambda: sdk.get_topic_info("/robot1/hredm/speech", **where) is None)


def test_a_malformed_name_declares_nothing(robot):
    declared = threading.Event()
    original = rmw_zenoh.declare_tokens

    def spy(session: Any, keys: Any) -> list[Any]:
        declared.set()
        return original(session, keys)

    transport = RmwZenohTransport(DOMAIN, "robot1")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(rmw_zenoh, "declare_tokens", spy)
        with pytest.raises(ConfigError, match="relative to the namespace"):
            transport.declare_node(robot.hredm, publishers=[("hredm/speech", "std_msgs/msg/String"), ("/bad", "x")])
    assert not declared.is_set()
