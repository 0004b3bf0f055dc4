"""ROS 2 over Zenoh without a bridge: the wire format of rmw_zenoh, so hredm can talk to a robot that runs it.

The format followed is **rmw_zenoh_cpp 0.2.x, the ROS 2 Jazzy release line** (ros2/rmw_zenoh, ``jazzy`` branch),
as read in its ``liveliness_utils.cpp``, ``attachment_helpers.cpp``, ``qos.cpp`` and ``docs/design.md``:

* **Data keys**: ``<domain>/<fully qualified name without its leading />/<DDS type>/<type hash>``, for topics and
  services alike (``0/robot1/hredm/speech/std_msgs::msg::dds_::String_/RIHS01_df66...``). A DDS type is
  ``<pkg>::<msg|srv|action>::dds_::<Name>_``: an action's parts keep ``action`` (``nav2_msgs::action::dds_::
  NavigateToPose_SendGoal_``, ``..._FeedbackMessage_``), its cancel and status are ``action_msgs``' own types. A
  service key names the service type and its hash, never those of its request or response.
* **Type hashes** (REP-2011, ``RIHS01_`` + SHA-256 of the type description as JSON, referenced types sorted). A
  service's description has the fields ``request_message``, ``response_message`` and ``event_message``; its
  ``_Event`` has ``service_msgs/ServiceEventInfo info`` and bounded sequences (``<=1``) of request and response.
  Definitions are Jazzy's (rosbags' Jazzy store, hredm's own interfaces for the rest); a ``.msg`` ``char`` is
  ``uint8``, as rosidl turns it into IDL.
* **Attachments**, on every put, query and reply: zenoh-ext serialisation of ``int64`` sequence number, ``int64``
  source timestamp (ns) and the 16-byte source GID, which is a sequence and so carries its length (LEB128):
  8 + 8 + 1 + 16 = 33 bytes, little-endian.
* **Liveliness tokens**, one per node and per endpoint: ``@ros2_lv/<domain>/<zid>/<nid>/<eid>/<NN|MP|MS|SS|SC>/
  <enclave>/<namespace>/<node>[/<name>/<DDS type>/<hash>/<qos>]`` with ``/`` written ``%`` inside each part (the
  root namespace and default enclave are ``%``); a node's token repeats its id (``.../<nid>/<nid>/NN/...``). The
  QoS part is ``rel:dur:hist,depth:deadline s,ns:lifespan s,ns:liveliness,lease s,ns``, a value left empty where it
  is rmw_zenoh's default (reliable, volatile, keep-last, depth 42, infinite durations, automatic liveliness).

Only Jazzy's format: Humble has no type hashes, and later releases add fields to the attachment.
"""

from __future__ import annotations

import enum
import hashlib
import itertools
import json
import re
import struct
import threading
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

from hredm.errors import ConfigError

ADMIN_SPACE = "@ros2_lv"
MAX_DOMAIN_ID = 232
GID_SIZE = 16
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE
DEFAULT_DEPTH = 42  # rmw_zenoh's default history depth (qos.cpp): a depth equal to it is left out of a token
EVENT_INFO = "service_msgs/msg/ServiceEventInfo"
_TOKEN = r"[A-Za-z_][A-Za-z0-9_]*"
NAME = re.compile(rf"{_TOKEN}(/{_TOKEN})*")  # a relative ROS 2 name: tokens between slashes
NODE_NAME = re.compile(_TOKEN)
TYPE_NAME = re.compile(r"([A-Za-z][A-Za-z0-9_]*)/(msg|srv|action)/([A-Za-z][A-Za-z0-9_]*)")
# type_description_interfaces/FieldType ids; arrays add 48, bounded sequences 96, unbounded sequences 144.
_FIELD_TYPES = {
    "int8": 2, "uint8": 3, "char": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7, "int64": 8, "uint64": 9,
    "float32": 10, "float64": 11, "float128": 12, "bool": 15, "byte": 16, "string": 17,
}  # fmt: skip
_NESTED, _BOUNDED_STRING, _ARRAY, _BOUNDED_SEQUENCE, _SEQUENCE = 1, 21, 48, 96, 144


class EntityKind(enum.StrEnum):
    """What a liveliness token announces."""

    NODE = "NN"
    PUBLISHER = "MP"
    SUBSCRIPTION = "MS"
    SERVICE = "SS"
    CLIENT = "SC"


@dataclass(frozen=True)
class QoS:
    """The QoS an endpoint announces in its token (ROS 2's defaults: reliable, volatile, keep the last 10)."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = 10
    keep_all: bool = False

    def keyexpr(self) -> str:
        """The token's QoS part (rmw_zenoh's ``qos_to_keyexpr``; infinite durations, automatic liveliness)."""
        reliability = "" if self.reliable else "2"  # rmw_qos_reliability_policy_e: 1 reliable, 2 best effort
        durability = "1" if self.transient_local else ""  # rmw_qos_durability_policy_e: 1 transient local
        history = "2" if self.keep_all else ""  # rmw_qos_history_policy_e: 1 keep last, 2 keep all
        depth = "" if self.depth == DEFAULT_DEPTH else str(self.depth)
        return f"{reliability}:{durability}:{history},{depth}:,:,:,,"


SERVICE_QOS = QoS()  # rmw_qos_profile_services_default
STATUS_QOS = QoS(transient_local=True, depth=1)  # rcl_action_qos_profile_status_default


# -- names and keys ---------------------------------------------------------------------------------------------


def _type_parts(type_name: str) -> tuple[str, str, str]:
    match = TYPE_NAME.fullmatch(type_name)
    if match is None:
        raise ConfigError(f"ROS type {type_name!r}: expected <package>/<msg|srv|action>/<Name>")
    package, kind, name = match.groups()
    return package, kind, name


def dds_type_name(type_name: str) -> str:
    """The DDS name of a message or service type (``std_msgs/msg/String`` → ``std_msgs::msg::dds_::String_``).

    Raises:
        ConfigError: If ``type_name`` is not ``<package>/<msg|srv|action>/<Name>``.
    """
    package, kind, name = _type_parts(type_name)
    return f"{package}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    """A name as one token part: ``/`` written ``%`` (the root ``/`` and the empty name are ``%``)."""
    return name.replace("/", "%") if name not in ("", "/") else "%"


def data_key(domain_id: int, fully_qualified_name: str, type_name: str, type_hash: str) -> str:
    """The Zenoh key a topic's samples or a service's queries travel on."""
    return f"{domain_id}/{fully_qualified_name.strip('/')}/{dds_type_name(type_name)}/{type_hash}"


def node_token_key(domain_id: int, zid: str, node_id: int, namespace: str, node_name: str, enclave: str = "/") -> str:
    """The liveliness token of a node (``@ros2_lv/0/<zid>/0/0/NN/%/%robot1/hredm``)."""
    node = f"{mangle(enclave)}/{mangle(namespace)}/{mangle(node_name)}"
    return f"{ADMIN_SPACE}/{domain_id}/{zid}/{node_id}/{node_id}/{EntityKind.NODE}/{node}"


@dataclass(frozen=True)
class Endpoint:
    """A publisher, subscription, service server or client of a node, as its token describes it.

    Attributes:
        kind: Which of the four it is.
        name: Its fully qualified topic or service name (``/robot1/hredm/speech``).
        type_name: Its ROS type (a message type, or for a service the service type).
        type_hash: The type's RIHS01 hash.
        qos: What it announces.
    """

    kind: EntityKind
    name: str
    type_name: str
    type_hash: str
    qos: QoS = QoS()


def endpoint_token_key(
    domain_id: int, zid: str, node_id: int, entity_id: int, namespace: str, node_name: str, endpoint: Endpoint,
    enclave: str = "/",
) -> str:  # fmt: skip
    """The liveliness token of one endpoint of the node ``node_id``.

    Raises:
        ConfigError: If the endpoint is a node, or its type name is malformed.
    """
    if endpoint.kind is EntityKind.NODE:
        raise ConfigError("an endpoint is a publisher, subscription, service or client, not a node")
    head = f"{ADMIN_SPACE}/{domain_id}/{zid}/{node_id}/{entity_id}/{endpoint.kind}"
    node = f"{mangle(enclave)}/{mangle(namespace)}/{mangle(node_name)}"
    topic = f"{mangle(endpoint.name)}/{dds_type_name(endpoint.type_name)}/{endpoint.type_hash}"
    return f"{head}/{node}/{topic}/{endpoint.qos.keyexpr()}"


def declare_tokens(session: Any, keys: Iterable[str]) -> list[Any]:
    """Declare a liveliness token for each key on a Zenoh session; undeclare them (or close it) to withdraw."""
    liveliness = session.liveliness()
    return [liveliness.declare_token(key) for key in keys]


# -- type hashes (REP-2011) -------------------------------------------------------------------------------------


@cache
def _definitions() -> Mapping[str, Any]:
    """Field definitions by type: rosbags' Jazzy messages, then hredm's own types (actions, services, ROS4HRI)."""
    from rosbags.typesys import Stores, get_typestore

    from hredm.execution import messages

    jazzy = get_typestore(Stores.ROS2_JAZZY).fielddefs
    return {**messages.typestore("jazzy").fielddefs, **jazzy}


def _field_type(type_id: int, nested: str = "", capacity: int = 0, string_capacity: int = 0) -> dict[str, Any]:
    return {"type_id": type_id, "capacity": capacity, "string_capacity": string_capacity, "nested_type_name": nested}


def _field(name: str, desc: Any) -> dict[str, Any]:
    """One field of a type description, from a rosbags field definition."""
    offset, capacity = 0, 0
    node, rest = desc
    if node.name == "ARRAY":
        (node, rest), capacity = rest
        offset = _ARRAY
    elif node.name == "SEQUENCE":
        (node, rest), capacity = rest
        offset = _BOUNDED_SEQUENCE if capacity else _SEQUENCE
    if node.name == "NAME":
        return {"name": name, "type": _field_type(offset + _NESTED, rest, capacity)}
    base, bound = rest
    if base == "string" and bound:
        return {"name": name, "type": _field_type(offset + _BOUNDED_STRING, capacity=capacity, string_capacity=bound)}
    return {"name": name, "type": _field_type(offset + _FIELD_TYPES[base], capacity=capacity)}


def _description(type_name: str, synthetic: Mapping[str, list[dict[str, Any]]]) -> dict[str, Any]:
    if type_name in synthetic:
        return {"type_name": type_name, "fields": synthetic[type_name]}
    try:
        fields = _definitions()[type_name][1]
    except KeyError:
        raise ConfigError(f"ROS type {type_name!r} is unknown (not in the Jazzy type store nor hredm's)") from None
    described = [_field(name, desc) for name, desc in fields]
    # rosidl gives an empty structure one member, as IDL needs one.
    empty = [{"name": "structure_needs_at_least_one_member", "type": _field_type(_FIELD_TYPES["uint8"])}]
    return {"type_name": type_name, "fields": described or empty}


def _rihs01(type_name: str, synthetic: Mapping[str, list[dict[str, Any]]] | None = None) -> str:
    synthetic = synthetic or {}
    found: dict[str, dict[str, Any]] = {}
    pending = [type_name]
    while pending:
        current = pending.pop()
        if current not in found:
            found[current] = _description(current, synthetic)
            pending.extend(f["type"]["nested_type_name"] for f in found[current]["fields"])
            pending = [p for p in pending if p]
    document = {
        "type_description": found[type_name],
        "referenced_type_descriptions": [found[name] for name in sorted(found) if name != type_name],
    }
    return "RIHS01_" + hashlib.sha256(json.dumps(document).encode()).hexdigest()  # json's ", " and ": " as rosidl


@cache
def message_type_hash(type_name: str) -> str:
    """The RIHS01 hash of a message type (``std_msgs/msg/String`` → ``RIHS01_df668c74...``).

    Raises:
        ConfigError: If the type is malformed or unknown.
    """
    _type_parts(type_name)
    return _rihs01(type_name)


@cache
def service_type_hash(type_name: str) -> str:
    """The RIHS01 hash of a service type: ``action_msgs/srv/CancelGoal``, or an action's
    ``nav2_msgs/action/NavigateToPose_SendGoal`` (its ``_Request`` and ``_Response`` must be known types).

    Raises:
        ConfigError: If the type is malformed or its request or response is unknown.
    """
    _type_parts(type_name)
    request, response, event = f"{type_name}_Request", f"{type_name}_Response", f"{type_name}_Event"
    synthetic = {
        type_name: [
            {"name": "request_message", "type": _field_type(_NESTED, request)},
            {"name": "response_message", "type": _field_type(_NESTED, response)},
            {"name": "event_message", "type": _field_type(_NESTED, event)},
        ],
        event: [
            {"name": "info", "type": _field_type(_NESTED, EVENT_INFO)},
            {"name": "request", "type": _field_type(_BOUNDED_SEQUENCE + _NESTED, request, 1)},
            {"name": "response", "type": _field_type(_BOUNDED_SEQUENCE + _NESTED, response, 1)},
        ],
    }
    return _rihs01(type_name, synthetic)


# -- attachments ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Attachment:
    """What rmw_zenoh attaches to a sample, query or reply: who sent it, when, and its number."""

    sequence_number: int
    source_timestamp: int  # ns since the Unix epoch
    source_gid: bytes

    def encode(self) -> bytes:
        """The 33 bytes rmw_zenoh (Jazzy) reads.

        Raises:
            ValueError: If the GID is not 16 bytes or a number does not fit an int64.
        """
        if len(self.source_gid) != GID_SIZE:
            raise ValueError(f"a source GID is {GID_SIZE} bytes, got {len(self.source_gid)}")
        try:
            numbers = struct.pack("<qq", self.sequence_number, self.source_timestamp)
        except struct.error as exc:
            raise ValueError(f"sequence number and timestamp must fit an int64: {exc}") from None
        return numbers + bytes([GID_SIZE]) + bytes(self.source_gid)

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """Read an attachment.

        Raises:
            ValueError: If ``data`` is not 33 bytes of that layout (its length byte 16).
        """
        data = bytes(data)
        if len(data) != ATTACHMENT_SIZE:
            raise ValueError(
                f"an rmw_zenoh attachment is {ATTACHMENT_SIZE} bytes (int64 sequence number, int64 timestamp, "
                f"length 16, 16-byte GID), got {len(data)}"
            )
        if data[16] != GID_SIZE:
            raise ValueError(f"an rmw_zenoh attachment's GID length is {GID_SIZE}, got {data[16]}")
        sequence_number, timestamp = struct.unpack_from("<qq", data)
        return cls(sequence_number, timestamp, data[17:])


# -- the transport ----------------------------------------------------------------------------------------------

EndpointSpec = tuple[str, str] | tuple[str, str, QoS]
"""``(name, type)`` or ``(name, type, qos)``: a name relative to the namespace and a message or service type."""


def _domain(domain_id: int) -> int:
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise ConfigError(f"ROS domain id {domain_id!r}: expected an integer from 0 to {MAX_DOMAIN_ID}")
    return domain_id


def _namespace(namespace: str) -> str:
    inner = namespace.strip("/")
    if inner and (not NAME.fullmatch(inner) or namespace.endswith("/")):
        raise ConfigError(
            f"namespace {namespace!r}: expected ROS 2 name tokens between slashes (each a letter or _, then "
            "letters, digits or _), or empty for the root"
        )
    return f"/{inner}" if inner else "/"


class RmwZenohTransport:
    """One hredm node on an rmw_zenoh network: its keys, its attachments and its liveliness tokens.

    Args:
        domain_id: The ROS domain (0-232), the first part of every key.
        namespace: The robot's ROS namespace (``robot1``, or ``""`` for the root); names are relative to it.
        node_name: The node hredm appears as.

    Raises:
        ConfigError: For a domain id out of range or a malformed namespace or node name.
    """

    def __init__(self, domain_id: int, namespace: str, node_name: str = "hredm") -> None:
        if not NODE_NAME.fullmatch(node_name):
            raise ConfigError(f"node name {node_name!r}: expected a letter or _, then letters, digits or _")
        self.domain_id, self.namespace, self.node_name = _domain(domain_id), _namespace(namespace), node_name
        self.gid = uuid.uuid4().bytes  # this node's source GID (rmw_zenoh hashes each entity's token into one)
        self._sequence = itertools.count(1)  # rmw_zenoh numbers from 1 (0 is an error)
        self._lock = threading.Lock()

    def qualified(self, name: str) -> str:
        """The fully qualified name of ``name`` (``navigate_to_pose`` → ``/robot1/navigate_to_pose``).

        Raises:
            ConfigError: If ``name`` is not a relative ROS 2 name.
        """
        if not NAME.fullmatch(name):
            raise ConfigError(
                f"name {name!r}: expected a name relative to the namespace: ROS 2 name tokens between slashes "
                "(each a letter or _, then letters, digits or _), no leading or trailing slash"
            )
        return f"{self.namespace.rstrip('/')}/{name}"

    def topic_key(self, name: str, msg_type: str) -> str:
        """The key of the topic ``name`` of type ``msg_type``."""
        return data_key(self.domain_id, self.qualified(name), msg_type, message_type_hash(msg_type))

    def service_key(self, name: str, srv_type: str) -> str:
        """The key of the service ``name`` of type ``srv_type`` (a query on it is a call)."""
        return data_key(self.domain_id, self.qualified(name), srv_type, service_type_hash(srv_type))

    def attachment(self) -> bytes:
        """A fresh attachment: the next sequence number, now, this node's GID."""
        with self._lock:
            number = next(self._sequence)
        return Attachment(number, time.time_ns(), self.gid).encode()

    def endpoint(self, kind: EntityKind, spec: EndpointSpec) -> Endpoint:
        """The endpoint of ``spec`` (its hash a service's for servers and clients, a message's otherwise)."""
        name, type_name, *rest = spec
        qualified = self.qualified(name)
        service = kind in (EntityKind.SERVICE, EntityKind.CLIENT)
        type_hash = service_type_hash(type_name) if service else message_type_hash(type_name)
        qos = rest[0] if rest else SERVICE_QOS if service else QoS()
        return Endpoint(kind, qualified, type_name, type_hash, qos)

    def token_keys(
        self, zid: str, publishers: Sequence[EndpointSpec] = (), subscribers: Sequence[EndpointSpec] = (),
        clients: Sequence[EndpointSpec] = (), servers: Sequence[EndpointSpec] = (),
    ) -> list[str]:  # fmt: skip
        """The node's token, then one per endpoint (ids from 1, the node's 0), for the Zenoh session ``zid``."""
        keys = [node_token_key(self.domain_id, zid, 0, self.namespace, self.node_name)]
        groups = (
            (EntityKind.PUBLISHER, publishers),
            (EntityKind.SUBSCRIPTION, subscribers),
            (EntityKind.CLIENT, clients),
            (EntityKind.SERVICE, servers),
        )
        specs = [(kind, spec) for kind, group in groups for spec in group]
        for entity_id, (kind, spec) in enumerate(specs, start=1):
            endpoint = self.endpoint(kind, spec)
            keys.append(endpoint_token_key(self.domain_id, zid, 0, entity_id, self.namespace, self.node_name, endpoint))
        return keys

    def declare_node(
        self, session: Any, publishers: Sequence[EndpointSpec] = (), subscribers: Sequence[EndpointSpec] = (),
        clients: Sequence[EndpointSpec] = (), servers: Sequence[EndpointSpec] = (),
    ) -> list[Any]:  # fmt: skip
        """Appear on ``session`` as a ROS 2 node with these endpoints; the liveliness tokens are returned
        (undeclare them to disappear).

        Raises:
            ConfigError: For a malformed name or an unknown type (nothing is declared then).
        """
        keys = self.token_keys(str(session.info.zid()), publishers, subscribers, clients, servers)
        return declare_tokens(session, keys)
