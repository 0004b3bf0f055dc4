"""The robot bus's keys: ROS 2 names of the robot's action and topics, and the Zenoh keys they become.

Each key is under the robot's namespace (``prefix``), as zenoh-bridge-ros2dds maps a ROS 2 action server to Zenoh:

==============================================  ==============================================  ===============
key                                             message (request / reply)                        Zenoh
==============================================  ==============================================  ===============
``navigate_to_pose/_action/send_goal``          ``NavigateToPose_SendGoal`` request / response   query
``navigate_to_pose/_action/get_result``         ``NavigateToPose_GetResult`` request / response  query (long)
``navigate_to_pose/_action/cancel_goal``        ``action_msgs/srv/CancelGoal``                   query
``navigate_to_pose/_action/feedback``           ``NavigateToPose_FeedbackMessage``               robot → hredm
``navigate_to_pose/_action/status``             ``action_msgs/msg/GoalStatusArray``              robot → hredm
``odom``                                        ``nav_msgs/msg/Odometry``                        robot → hredm
``audio``                                       ``audio_common_msgs/msg/AudioData``              robot → hredm
``camera/image_raw/compressed`` (configurable)  ``sensor_msgs/msg/CompressedImage`` / Image      robot → hredm
``hredm/speech``                                ``std_msgs/msg/String``                          hredm → robot
``humans/faces/tracked``                        ``hri_msgs/msg/IdsList`` (ROS4HRI)               hredm → robot
``humans/faces/<id>/expression``                ``hri_msgs/msg/Expression`` (ROS4HRI)            hredm → robot
==============================================  ==============================================  ===============

:class:`RosLink` turns these names into keys for either transport (the bridge's, or rmw_zenoh's). A named robot
holds the liveliness token ``hredm/robots/<name>/alive`` (:func:`alive_key`) while it runs; zenoh-bridge-ros2dds
announces the action server it serves with a token of its own (:func:`action_server_token`).
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any

from hredm.errors import ConfigError
from hredm.execution import messages

if TYPE_CHECKING:
    from hredm.execution.bus.session import BusConfig

ACTION = "navigate_to_pose/_action"
SEND_GOAL, GET_RESULT, CANCEL_GOAL = f"{ACTION}/send_goal", f"{ACTION}/get_result", f"{ACTION}/cancel_goal"
FEEDBACK, STATUS = f"{ACTION}/feedback", f"{ACTION}/status"
ODOM, SPEECH, FACES_TRACKED = "odom", "hredm/speech", "humans/faces/tracked"
AUDIO = "audio"
"""The robot's microphone, as audio_common's ``audio_capture`` publishes it (``format:=wave``, 16 kHz, one
channel, ``S16LE``): what a user says to the robot, for the voice consent channel
(:meth:`~hredm.execution.bus.navigator.BusNavigator.listen`)."""
EXPRESSION = "humans/faces/{face}/expression"
# Each ROS 2 name's interface type: rmw_zenoh puts it (and its hash) in the key.
TYPES = {
    SEND_GOAL: "nav2_msgs/action/NavigateToPose_SendGoal",
    GET_RESULT: "nav2_msgs/action/NavigateToPose_GetResult",
    CANCEL_GOAL: "action_msgs/srv/CancelGoal",
    FEEDBACK: messages.FEEDBACK_MESSAGE,
    STATUS: messages.STATUS_ARRAY,
    ODOM: "nav_msgs/msg/Odometry",
    AUDIO: messages.AUDIO_DATA,
    SPEECH: messages.STRING,
    FACES_TRACKED: messages.IDS_LIST,
    EXPRESSION: messages.EXPRESSION,
}
ROS_TRANSPORTS = ("bridge", "rmw_zenoh")
ROBOTS, ALIVE = "hredm/robots", "alive"
# ROS 2 name tokens: a letter, then letters, digits and underscores, never two underscores in a row (ROS 2's
# rule); written without look-arounds, so that the API's JSON schema says exactly the same.
TOKEN = r"[A-Za-z](?:_?[A-Za-z0-9])*_?"
ROBOT_NAME = re.compile(rf"(?=.{{1,40}}$){TOKEN}")
PREFIX = re.compile(rf"{TOKEN}(?:/{TOKEN})*")


def robot_prefix(name: str) -> str:
    """The ROS namespace, and so the key prefix, of the robot ``name`` on a router network (the name itself).

    Raises:
        ConfigError: If the name is not a ROS 2 name token of at most 40 characters.
    """
    if not ROBOT_NAME.fullmatch(name):
        raise ConfigError(
            f"robot name {name!r}: expected a ROS 2 name of 1-40 characters: a letter, then letters, digits or _ "
            "(no __)"
        )
    return name


def alive_key(name: str) -> str:
    """The liveliness token a named robot holds while it runs."""
    return f"{ROBOTS}/{robot_prefix(name)}/{ALIVE}"


ACTION_TYPE = "nav2_msgs/action/NavigateToPose"
BRIDGE_SLASH = "§"  # zenoh-bridge-ros2dds writes a name's slashes so in its liveliness tokens (one key chunk)


def action_server_token(config: BusConfig, zid: str = "*") -> str:
    """The liveliness token zenoh-bridge-ros2dds (1.x) declares while it serves the robot's ``navigate_to_pose``
    action server (its ``liveliness_mgt.rs``): ``@/<zid>/@ros2_lv/AS/<action key>/<type>``, the action's Zenoh key
    (``robot1/navigate_to_pose``) and its type with every ``/`` written ``§``. ``zid="*"``: any bridge's (to watch)."""
    key = config.key(ACTION.removesuffix("/_action")).replace("/", BRIDGE_SLASH)
    kind = "*" if zid == "*" else ACTION_TYPE.replace("/", BRIDGE_SLASH)
    return f"@/{zid}/@ros2_lv/AS/{key}/{kind}"


def face_id(track_id: int | str) -> str:
    """A tracked face's ROS4HRI id: a valid ROS name token, stable for the track (``face3``)."""
    return f"face{track_id}"


class RosLink:
    """How the ROS 2 names of a robot's namespace become Zenoh keys, and what goes with each message.

    ``bridge`` (zenoh-bridge-ros2dds, the default): the namespace, then the name (``robot1/odom``), plain CDR.
    ``rmw_zenoh`` (a robot on ROS 2's Zenoh middleware, no bridge; see :mod:`hredm.execution.rmw_zenoh`): keys of
    ``<domain>/<namespace>/<name>/<DDS type>/<type hash>``, an attachment (sequence number, time, GID) on every
    put, query and reply, and liveliness tokens so that hredm is seen as a ROS 2 node with its endpoints.
    """

    def __init__(self, config: BusConfig, node_name: str = "hredm") -> None:
        from hredm.execution.rmw_zenoh import RmwZenohTransport

        self.config = config
        self.rmw = (
            RmwZenohTransport(config.domain_id, config.prefix.strip("/"), node_name)
            if config.ros_transport == "rmw_zenoh"
            else None
        )

    def key(self, name: str) -> str:
        """The key of a topic or service of :data:`TYPES` (``name`` relative to the namespace)."""
        if self.rmw is None:
            return self.config.key(name)
        kind = TYPES[name if name in TYPES else EXPRESSION]
        service = "/srv/" in kind or kind.endswith(("_SendGoal", "_GetResult"))
        return self.rmw.service_key(name, kind) if service else self.rmw.topic_key(name, kind)

    def typed_key(self, name: str, type_name: str) -> str:
        """The key of a topic of any name and message type (a camera's, whose name is configured)."""
        return self.config.key(name) if self.rmw is None else self.rmw.topic_key(name, type_name)

    def expression_key(self, face: str) -> str:
        """The key of a face's ROS4HRI expression (``face``: a ROS name token, or ``*`` for every face)."""
        if face == "*":
            return self.expression_key("face0").replace("/face0/", "/*/")
        return self.key(EXPRESSION.format(face=face))

    def attachment(self) -> bytes | None:
        return self.rmw.attachment() if self.rmw is not None else None

    def declare_node(self, session: Any, **endpoints: list[str]) -> list[Any]:
        """rmw_zenoh: this node's liveliness tokens (``publishers=[name, …]`` and so on; names of :data:`TYPES`)."""
        if self.rmw is None:
            return []
        specs = {group: [(name, TYPES[name]) for name in names] for group, names in endpoints.items()}
        return self.rmw.declare_node(session, **specs)
