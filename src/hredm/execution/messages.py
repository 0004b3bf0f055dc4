"""ROS 2 messages on the robot bus, serialised as CDR with ``rosbags`` (no ROS installation needed).

Standard types come from rosbags' ROS 2 type store. Nav2's ``NavigateToPose`` action and the action messages it
travels in are built from the ROS 2 interface files shipped in ``interfaces/`` (verbatim copies of nav2_msgs,
action_msgs and unique_identifier_msgs; see its README), the way rosidl turns an action into messages:

* ``NavigateToPose_SendGoal``: request {``UUID goal_id``, ``NavigateToPose_Goal goal``}, response {``bool
  accepted``, ``builtin_interfaces/Time stamp``};
* ``NavigateToPose_GetResult``: request {``UUID goal_id``}, response {``int8 status``, ``NavigateToPose_Result
  result``};
* ``NavigateToPose_FeedbackMessage`` {``UUID goal_id``, ``NavigateToPose_Feedback feedback``};
* cancel is ``action_msgs/srv/CancelGoal``, status ``action_msgs/msg/GoalStatusArray``.

The result has two layouts: Humble's is empty (``std_msgs/Empty result``), Jazzy's (and Kilted's) carries Nav2's
``error_code`` and ``error_msg``. :func:`read_get_result_response` reads either; a server writes the layout it was
built with. Two ROS4HRI types are registered from their ``.msg`` text: ``hri_msgs/msg/Expression`` and
``hri_msgs/msg/IdsList``; and audio_common's ``audio_common_msgs/msg/AudioData`` (``uint8[] data``), a robot's
microphone. A robot's camera, ``sensor_msgs/msg/CompressedImage`` and ``sensor_msgs/msg/Image`` (with
``std_msgs/msg/Header`` and ``builtin_interfaces/msg/Time``), is registered from its shipped files too and read by
:mod:`hredm.execution.images`.
"""

from __future__ import annotations

import enum
import math
import re
import time
import uuid
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from hredm.execution.house import Pose

INTERFACES = Path(__file__).parent / "interfaces"
LAYOUTS = ("jazzy", "humble")
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
STRING = "std_msgs/msg/String"
EXPRESSION = "hri_msgs/msg/Expression"
IDS_LIST = "hri_msgs/msg/IdsList"
ACTION = "nav2_msgs/action/NavigateToPose"
SEND_GOAL_REQUEST, SEND_GOAL_RESPONSE = f"{ACTION}_SendGoal_Request", f"{ACTION}_SendGoal_Response"
GET_RESULT_REQUEST, GET_RESULT_RESPONSE = f"{ACTION}_GetResult_Request", f"{ACTION}_GetResult_Response"
FEEDBACK_MESSAGE = f"{ACTION}_FeedbackMessage"
CANCEL_REQUEST, CANCEL_RESPONSE = "action_msgs/srv/CancelGoal_Request", "action_msgs/srv/CancelGoal_Response"
STATUS_ARRAY = "action_msgs/msg/GoalStatusArray"
AUDIO_DATA = "audio_common_msgs/msg/AudioData"
COMPRESSED_IMAGE, IMAGE = "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image"  # a robot's camera (images.py)

_ROS4HRI = {
    EXPRESSION: "std_msgs/Header header\nstring expression\nfloat32 valence\nfloat32 arousal\nfloat32 confidence\n",
    IDS_LIST: "std_msgs/Header header\nstring[] ids\n",
}
_AUDIO = {AUDIO_DATA: "uint8[] data\n"}  # audio_common's (ROS 1 and ROS 2 alike): the bytes; their format is agreed


class GoalStatus(enum.IntEnum):
    """``action_msgs/msg/GoalStatus``'s states."""

    UNKNOWN = 0
    ACCEPTED = 1
    EXECUTING = 2
    CANCELING = 3
    SUCCEEDED = 4
    CANCELED = 5
    ABORTED = 6

    @property
    def terminal(self) -> bool:
        return self in (GoalStatus.SUCCEEDED, GoalStatus.CANCELED, GoalStatus.ABORTED)


class CancelCode(enum.IntEnum):
    """``action_msgs/srv/CancelGoal``'s return codes."""

    NONE = 0
    REJECTED = 1
    UNKNOWN_GOAL_ID = 2
    GOAL_TERMINATED = 3


GoalId = bytes
"""A goal's 16-byte UUID (``unique_identifier_msgs/msg/UUID``)."""
EVERY_GOAL: GoalId = bytes(16)
"""With a zero stamp in a cancel request: cancel every goal the server has (``action_msgs``' rule)."""


def new_goal_id() -> GoalId:
    return uuid.uuid4().bytes


_RELATIVE = re.compile(r"^(\s*)([A-Z]\w*(?:\[\d*\])?\s)", re.MULTILINE)  # a field of a type in the same package


def _parts(path: Path) -> list[str]:
    """The sections of an ``.action`` or ``.srv`` file, split at its ``---`` lines."""
    sections: list[list[str]] = [[]]
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip() == "---":
            sections.append([])
        else:
            sections[-1].append(line)
    return ["\n".join(section) + "\n" for section in sections]


@cache
def typestore(layout: str = "jazzy") -> Any:
    """The rosbags type store with the action, ROS4HRI and NavigateToPose types (``layout``: jazzy or humble).

    Raises:
        ValueError: If ``layout`` is not one of :data:`LAYOUTS`.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if layout not in LAYOUTS:
        raise ValueError(f"unknown NavigateToPose layout {layout!r}; expected one of {', '.join(LAYOUTS)}")
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    # The camera's types (and what they hold) from their shipped files too: the same as rosbags' own definitions.
    for folder in (
        "builtin_interfaces/msg",
        "std_msgs/msg",
        "sensor_msgs/msg",
        "unique_identifier_msgs/msg",
        "action_msgs/msg",
    ):
        for file in sorted((INTERFACES / folder).glob("*.msg")):
            types |= get_types_from_msg(file.read_text(encoding="utf-8"), f"{folder}/{file.stem}")
    cancel_parts = _parts(INTERFACES / "action_msgs/srv/CancelGoal.srv")
    for name, text in zip((CANCEL_REQUEST, CANCEL_RESPONSE), cancel_parts, strict=True):
        # rosbags files a service's parts under <package>/srv/msg/: name and resolve them as rosidl does.
        (parsed,) = get_types_from_msg(_RELATIVE.sub(r"\1action_msgs/msg/\2", text), name).values()
        types[name] = parsed
    goal, result, feedback = _parts(INTERFACES / f"nav2_msgs/{layout}/action/NavigateToPose.action")
    derived = {
        f"{ACTION}_Goal": goal,
        f"{ACTION}_Result": result,
        f"{ACTION}_Feedback": feedback,
        SEND_GOAL_REQUEST: f"unique_identifier_msgs/UUID goal_id\n{ACTION}_Goal goal\n",
        SEND_GOAL_RESPONSE: "bool accepted\nbuiltin_interfaces/Time stamp\n",
        GET_RESULT_REQUEST: "unique_identifier_msgs/UUID goal_id\n",
        GET_RESULT_RESPONSE: f"int8 status\n{ACTION}_Result result\n",
        FEEDBACK_MESSAGE: f"unique_identifier_msgs/UUID goal_id\n{ACTION}_Feedback feedback\n",
    }
    for name, text in (derived | _ROS4HRI | _AUDIO).items():
        types |= get_types_from_msg(text, name)
    store.register(types)
    return store


def encode(message: Any, layout: str = "jazzy") -> bytes:
    """CDR bytes of a rosbags message object."""
    return bytes(typestore(layout).serialize_cdr(message, message.__msgtype__))


def decode(data: bytes, typename: str, layout: str = "jazzy") -> Any:
    """The message object of CDR ``data``; ``ValueError`` when the bytes are not that type (or have bytes left)."""
    try:
        return typestore(layout).deserialize_cdr(data, typename)
    except Exception as exc:  # rosbags raises several kinds on malformed input
        raise ValueError(f"not a valid {typename} message: {str(exc)[:120]}") from exc


def _types(layout: str = "jazzy") -> Any:
    return typestore(layout).types


@dataclass(frozen=True, order=True)
class Stamp:
    """A ROS time stamp (``builtin_interfaces/msg/Time``)."""

    sec: int
    nanosec: int

    @classmethod
    def now(cls) -> Stamp:
        ns = time.time_ns()
        return cls(ns // 1_000_000_000, ns % 1_000_000_000)

    def message(self) -> Any:
        return _types()["builtin_interfaces/msg/Time"](sec=self.sec, nanosec=self.nanosec)

    @classmethod
    def of(cls, message: Any) -> Stamp:
        return cls(int(message.sec), int(message.nanosec))


ZERO = Stamp(0, 0)


def header(stamp: Stamp, frame_id: str = "map") -> Any:
    return _types()["std_msgs/msg/Header"](stamp=stamp.message(), frame_id=frame_id)


def _uuid(goal_id: GoalId) -> Any:
    if len(goal_id) != 16:
        raise ValueError(f"a goal id is 16 bytes, got {len(goal_id)}")
    return _types()["unique_identifier_msgs/msg/UUID"](uuid=np.frombuffer(goal_id, dtype=np.uint8).copy())


def _goal_id(message: Any) -> GoalId:
    return bytes(np.asarray(message.uuid, dtype=np.uint8))


def pose_message(pose: Pose) -> Any:
    types = _types()
    half = pose.yaw / 2
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=pose.x, y=pose.y, z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)),
    )


def read_pose(message: Any) -> Pose:
    q = message.orientation
    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
    pose = Pose(float(message.position.x), float(message.position.y), yaw)
    if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
        raise ValueError("a pose with a coordinate that is not a finite number")
    return pose


def _pose_stamped(pose: Pose, stamp: Stamp, frame_id: str) -> Any:
    return _types()[POSE_STAMPED](header=header(stamp, frame_id), pose=pose_message(pose))


def _duration(seconds: float) -> Any:
    whole = math.floor(max(0.0, seconds))
    return _types()["builtin_interfaces/msg/Duration"](sec=int(whole), nanosec=int((seconds - whole) * 1e9) % 10**9)


def _seconds(duration: Any) -> float:
    return float(duration.sec) + float(duration.nanosec) / 1e9


# -- NavigateToPose: send_goal ----------------------------------------------------------------------------------


def send_goal_request(goal_id: GoalId, pose: Pose, stamp: Stamp, frame_id: str = "map") -> bytes:
    """A ``NavigateToPose_SendGoal`` request: ``pose`` in ``frame_id``, the navigator's default tree (``""``)."""
    types = _types()
    goal = types[f"{ACTION}_Goal"](pose=_pose_stamped(pose, stamp, frame_id), behavior_tree="")
    return encode(types[SEND_GOAL_REQUEST](goal_id=_uuid(goal_id), goal=goal))


def read_send_goal_request(data: bytes) -> tuple[GoalId, Pose, str]:
    """The goal id, target pose and its frame of a send_goal request."""
    message = decode(data, SEND_GOAL_REQUEST)
    return _goal_id(message.goal_id), read_pose(message.goal.pose.pose), str(message.goal.pose.header.frame_id)


def send_goal_response(accepted: bool, stamp: Stamp) -> bytes:
    return encode(_types()[SEND_GOAL_RESPONSE](accepted=accepted, stamp=stamp.message()))


def read_send_goal_response(data: bytes) -> tuple[bool, Stamp]:
    message = decode(data, SEND_GOAL_RESPONSE)
    return bool(message.accepted), Stamp.of(message.stamp)


# -- get_result -------------------------------------------------------------------------------------------------


def get_result_request(goal_id: GoalId) -> bytes:
    return encode(_types()[GET_RESULT_REQUEST](goal_id=_uuid(goal_id)))


def read_get_result_request(data: bytes) -> GoalId:
    return _goal_id(decode(data, GET_RESULT_REQUEST).goal_id)


@dataclass(frozen=True)
class Result:
    """How a goal ended: its status, and Nav2's error code and message (``None`` in Humble's layout)."""

    status: GoalStatus
    error_code: int | None = None
    error_msg: str = ""


def get_result_response(result: Result, layout: str = "jazzy") -> bytes:
    types = _types(layout)
    if layout == "humble":
        body = types[f"{ACTION}_Result"](result=types["std_msgs/msg/Empty"]())
    else:
        body = types[f"{ACTION}_Result"](error_code=result.error_code or 0, error_msg=result.error_msg)
    return encode(types[GET_RESULT_RESPONSE](status=int(result.status), result=body), layout)


def read_get_result_response(data: bytes) -> Result:
    """A get_result response of either layout (Jazzy's tried first: Humble's bytes are too short for it)."""
    try:
        message = decode(data, GET_RESULT_RESPONSE, "jazzy")
        code, text = int(message.result.error_code), str(message.result.error_msg)
    except ValueError:
        message = decode(data, GET_RESULT_RESPONSE, "humble")
        code, text = None, ""
    return Result(_status(message.status), code, text)


def _status(value: Any) -> GoalStatus:
    try:
        return GoalStatus(int(value))
    except ValueError:
        raise ValueError(f"goal status {value} is not an action_msgs/GoalStatus state") from None


# -- feedback and status ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NavFeedback:
    """NavigateToPose's feedback: where the robot is, how far and how long it still has, how often it recovered."""

    pose: Pose
    navigation_time: float
    estimated_time_remaining: float
    recoveries: int
    distance_remaining: float


def feedback_message(goal_id: GoalId, feedback: NavFeedback, stamp: Stamp, frame_id: str = "map") -> bytes:
    types = _types()
    body = types[f"{ACTION}_Feedback"](
        current_pose=_pose_stamped(feedback.pose, stamp, frame_id),
        navigation_time=_duration(feedback.navigation_time),
        estimated_time_remaining=_duration(feedback.estimated_time_remaining),
        number_of_recoveries=int(feedback.recoveries),
        distance_remaining=float(feedback.distance_remaining),
    )
    return encode(types[FEEDBACK_MESSAGE](goal_id=_uuid(goal_id), feedback=body))


def read_feedback_message(data: bytes) -> tuple[GoalId, NavFeedback]:
    message = decode(data, FEEDBACK_MESSAGE)
    body = message.feedback
    feedback = NavFeedback(
        read_pose(body.current_pose.pose),
        _seconds(body.navigation_time),
        _seconds(body.estimated_time_remaining),
        int(body.number_of_recoveries),
        float(body.distance_remaining),
    )
    return _goal_id(message.goal_id), feedback


def _goal_info(goal_id: GoalId, stamp: Stamp) -> Any:
    return _types()["action_msgs/msg/GoalInfo"](goal_id=_uuid(goal_id), stamp=stamp.message())


def status_array(goals: list[tuple[GoalId, Stamp, GoalStatus]]) -> bytes:
    """An ``action_msgs/msg/GoalStatusArray`` of (goal id, accepted at, status)."""
    types = _types()
    statuses = [
        types["action_msgs/msg/GoalStatus"](goal_info=_goal_info(goal_id, stamp), status=int(status))
        for goal_id, stamp, status in goals
    ]
    return encode(types[STATUS_ARRAY](status_list=statuses))


def read_status_array(data: bytes) -> list[tuple[GoalId, GoalStatus]]:
    message = decode(data, STATUS_ARRAY)
    return [(_goal_id(s.goal_info.goal_id), _status(s.status)) for s in message.status_list]


# -- cancel_goal ------------------------------------------------------------------------------------------------


def cancel_request(goal_id: GoalId, stamp: Stamp = ZERO) -> bytes:
    """Cancel ``goal_id`` (:data:`EVERY_GOAL` with the zero stamp: every goal)."""
    return encode(_types()[CANCEL_REQUEST](goal_info=_goal_info(goal_id, stamp)))


def read_cancel_request(data: bytes) -> tuple[GoalId, Stamp]:
    message = decode(data, CANCEL_REQUEST)
    return _goal_id(message.goal_info.goal_id), Stamp.of(message.goal_info.stamp)


def cancel_response(code: CancelCode, goals: list[tuple[GoalId, Stamp]]) -> bytes:
    types = _types()
    canceling = [_goal_info(goal_id, stamp) for goal_id, stamp in goals]
    return encode(types[CANCEL_RESPONSE](return_code=int(code), goals_canceling=canceling))


def read_cancel_response(data: bytes) -> tuple[CancelCode, list[GoalId]]:
    message = decode(data, CANCEL_RESPONSE)
    try:
        code = CancelCode(int(message.return_code))
    except ValueError:
        raise ValueError(f"cancel return code {message.return_code} is not an action_msgs/CancelGoal code") from None
    return code, [_goal_id(info.goal_id) for info in message.goals_canceling]


# -- speech and ROS4HRI -----------------------------------------------------------------------------------------


def string(text: str) -> bytes:
    return encode(_types()[STRING](data=text))


def read_string(data: bytes) -> str:
    return str(decode(data, STRING).data)


def expression(name: str, confidence: float, stamp: Stamp, frame_id: str) -> bytes:
    """An ``hri_msgs/msg/Expression`` (valence and arousal unknown: 0)."""
    msg = _types()[EXPRESSION](
        header=header(stamp, frame_id), expression=name, valence=0.0, arousal=0.0, confidence=float(confidence)
    )
    return encode(msg)


def read_expression(data: bytes) -> tuple[str, float, str]:
    """The expression's name, confidence and frame id."""
    message = decode(data, EXPRESSION)
    return str(message.expression), float(message.confidence), str(message.header.frame_id)


def ids_list(ids: list[str], stamp: Stamp, frame_id: str) -> bytes:
    """An ``hri_msgs/msg/IdsList`` (``humans/faces/tracked``)."""
    return encode(_types()[IDS_LIST](header=header(stamp, frame_id), ids=list(ids)))


def read_ids_list(data: bytes) -> list[str]:
    return [str(i) for i in decode(data, IDS_LIST).ids]


def audio_data(pcm: bytes) -> bytes:
    """An ``audio_common_msgs/msg/AudioData`` carrying ``pcm``."""
    return encode(_types()[AUDIO_DATA](data=np.frombuffer(pcm, dtype=np.uint8)))


def read_audio_data(data: bytes) -> bytes:
    """The bytes an ``audio_common_msgs/msg/AudioData`` carries."""
    return np.asarray(decode(data, AUDIO_DATA).data, dtype=np.uint8).tobytes()
