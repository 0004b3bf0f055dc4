"""ROS 2 messages on the robot bus, serialised as CDR with ``rosbags`` (no ROS installation needed).

Standard types come from rosbags' ROS 2 Humble type store; two more are registered from their ``.msg`` text:
``hri_msgs/msg/Expression`` (ROS4HRI, REP-155's facial expression) and ``hredm_msgs/msg/TaskStatus`` (the robot's
answer to a goal: accepted, running with feedback, or how it ended).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cache
from typing import Any

from hredm.execution.house import Pose

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
STRING = "std_msgs/msg/String"
HEADER = "std_msgs/msg/Header"
EXPRESSION = "hri_msgs/msg/Expression"
TASK_STATUS = "hredm_msgs/msg/TaskStatus"

_DEFINITIONS = {
    EXPRESSION: "std_msgs/Header header\nstring expression\nfloat32 valence\nfloat32 arousal\nfloat32 confidence\n",
    TASK_STATUS: (
        "std_msgs/Header header\n"  # stamp: the goal's stamp, which names the task
        "string status\n"  # accepted, running, succeeded, failed, canceled
        "string error\n"
        "float32 distance_remaining\n"
        "float32 elapsed\n"
        "geometry_msgs/Pose pose\n"
    ),
}


@cache
def typestore() -> Any:
    """The rosbags type store with hredm's extra message types."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in _DEFINITIONS.items():
        store.register(get_types_from_msg(text, name))
    return store


def encode(message: Any) -> bytes:
    """CDR bytes of a rosbags message object."""
    return bytes(typestore().serialize_cdr(message, message.__msgtype__))


def decode(data: bytes, typename: str) -> Any:
    """The message object of CDR ``data``; ``ValueError`` when the bytes are not that type."""
    try:
        return typestore().deserialize_cdr(data, typename)
    except Exception as exc:  # rosbags raises several kinds on malformed input
        raise ValueError(f"not a valid {typename} message: {exc}") from exc


@dataclass(frozen=True)
class Stamp:
    """A ROS time stamp; a goal's stamp identifies its task."""

    sec: int
    nanosec: int

    @classmethod
    def now(cls) -> Stamp:
        ns = time.time_ns()
        return cls(ns // 1_000_000_000, ns % 1_000_000_000)


def header(stamp: Stamp, frame_id: str = "map") -> Any:
    types = typestore().types
    return types[HEADER](
        stamp=types["builtin_interfaces/msg/Time"](sec=stamp.sec, nanosec=stamp.nanosec), frame_id=frame_id
    )


def stamp_of(message: Any) -> Stamp:
    return Stamp(int(message.header.stamp.sec), int(message.header.stamp.nanosec))


def _pose(pose: Pose) -> Any:
    types = typestore().types
    half = pose.yaw / 2
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=pose.x, y=pose.y, z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)),
    )


def _from_pose(message: Any) -> Pose:
    q = message.orientation
    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
    return Pose(float(message.position.x), float(message.position.y), yaw)


def pose_stamped(pose: Pose, stamp: Stamp, frame_id: str = "map") -> bytes:
    """A ``geometry_msgs/msg/PoseStamped`` goal, as Nav2 reads from ``goal_pose``."""
    return encode(typestore().types[POSE_STAMPED](header=header(stamp, frame_id), pose=_pose(pose)))


def read_pose_stamped(data: bytes) -> tuple[Pose, Stamp, str]:
    message = decode(data, POSE_STAMPED)
    return _from_pose(message.pose), stamp_of(message), str(message.header.frame_id)


def string(text: str) -> bytes:
    return encode(typestore().types[STRING](data=text))


def read_string(data: bytes) -> str:
    return str(decode(data, STRING).data)


def expression(name: str, confidence: float, stamp: Stamp, frame_id: str = "") -> bytes:
    """An ``hri_msgs/msg/Expression`` (valence and arousal unknown: 0)."""
    msg = typestore().types[EXPRESSION](
        header=header(stamp, frame_id), expression=name, valence=0.0, arousal=0.0, confidence=float(confidence)
    )
    return encode(msg)


def read_expression(data: bytes) -> tuple[str, float]:
    message = decode(data, EXPRESSION)
    return str(message.expression), float(message.confidence)


@dataclass(frozen=True)
class TaskStatus:
    """The robot's report on one goal."""

    stamp: Stamp
    status: str
    pose: Pose
    distance_remaining: float = 0.0
    elapsed: float = 0.0
    error: str = ""

    def encode(self) -> bytes:
        msg = typestore().types[TASK_STATUS](
            header=header(self.stamp),
            status=self.status,
            error=self.error,
            distance_remaining=float(self.distance_remaining),
            elapsed=float(self.elapsed),
            pose=_pose(self.pose),
        )
        return encode(msg)

    @classmethod
    def decode(cls, data: bytes) -> TaskStatus:
        m = decode(data, TASK_STATUS)
        return cls(
            stamp_of(m), str(m.status), _from_pose(m.pose), float(m.distance_remaining), float(m.elapsed), str(m.error)
        )


ANY_TASK = Stamp(0, 0)
"""A cancel with this stamp cancels whatever task the robot runs (a session taking a robot over, or finding it
back after it was offline, clears what an earlier goal left running)."""


def cancel(stamp: Stamp) -> bytes:
    """A cancel request: a ``std_msgs/msg/Header`` whose stamp names the goal (:data:`ANY_TASK`: any)."""
    return encode(header(stamp))


def read_cancel(data: bytes) -> Stamp:
    message = decode(data, HEADER)
    return Stamp(int(message.stamp.sec), int(message.stamp.nanosec))
