"""``/api/robots``: the named robots behind the Zenoh router (``--robot-router``), live or driven, and their
settings (kept in the memory, for every replica)."""

from __future__ import annotations

from collections.abc import Collection

from fastapi import APIRouter

from hredm.service.deps import ServicesDep
from hredm.service.schemas import RobotCamera, RobotName, RobotOut, error_responses

router = APIRouter(tags=["robots"])


@router.get("/robots")
def list_robots(services: ServicesDep) -> list[RobotOut]:
    """Every robot online now, every robot an open session drives (fleet-wide, from the memory) and every robot
    with settings of its own: online or not, the session driving it, and its camera's topic. Empty when the
    service drives no named robots."""
    if services.sessions.fleet is None:
        return []
    online, driven, saved = _state(services)
    return [_robot(services, name, online, driven, saved) for name in sorted(set(online) | set(driven) | set(saved))]


@router.put("/robots/{name}/camera", responses=error_responses(409, 422, 503))
def set_camera(name: RobotName, body: RobotCamera, services: ServicesDep) -> RobotOut:
    """Set the topic of the robot's camera that its later camera sessions take (``topic: null``: the service's
    default again, and the robot's settings forgotten). A robot not online yet may be set up before it comes; at
    most 1,000 robots have settings. A session running on it keeps the topic it started with. 409 where the service
    drives no named robots or takes no robot's camera (``--robot-camera``)."""
    services.sessions.set_camera_topic(name, body.topic)
    return _robot(services, name, *_state(services))  # read after the write: what every replica sees now


def _state(services: ServicesDep) -> tuple[Collection[str], dict[str, int], dict[str, str]]:
    """The robots online, those driven (by session), and the camera topics set (a fleet's service only)."""
    fleet = services.sessions.fleet
    assert fleet is not None  # the routes answer before this where the service drives no named robots
    return fleet.directory.online(), services.memory.robot_sessions(), services.memory.robot_camera_topics()


def _robot(
    services: ServicesDep, name: str, online: Collection[str], driven: dict[str, int], saved: dict[str, str]
) -> RobotOut:
    return RobotOut(
        name=name,
        online=name in online,
        session_id=driven.get(name),
        camera_topic=services.sessions.camera_topic(name, saved),
        camera_topic_set=name in saved,
    )
