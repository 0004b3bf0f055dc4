"""``/api/robots``: the named robots behind the Zenoh router (``--robot-router``), live or driven, and their
settings (kept in the memory, for every replica)."""

from __future__ import annotations

from fastapi import APIRouter

from hredm.service.deps import ServicesDep
from hredm.service.schemas import RobotCamera, RobotName, RobotOut, error_responses

router = APIRouter(tags=["robots"])


@router.get("/robots")
def list_robots(services: ServicesDep) -> list[RobotOut]:
    """Every robot online now, every robot an open session drives (fleet-wide, from the memory) and every robot
    with settings of its own: online or not, the session driving it, and its camera's topic. Empty when the
    service drives no named robots."""
    sessions = services.sessions
    if sessions.fleet is None:
        return []
    online = sessions.fleet.directory.online()
    driven = services.memory.robot_sessions()
    saved = services.memory.robot_camera_topics()
    return [
        RobotOut(
            name=name,
            online=name in online,
            session_id=driven.get(name),
            camera_topic=sessions.camera_topic(name, saved),
            camera_topic_set=name in saved,
        )
        for name in sorted(set(online) | set(driven) | set(saved))
    ]


@router.put("/robots/{name}/camera", responses=error_responses(409, 422, 503))
def set_camera(name: RobotName, body: RobotCamera, services: ServicesDep) -> RobotOut:
    """Set the topic of the robot's camera that its later camera sessions take (``topic: null``: the service's
    default again, and the robot's settings forgotten). A robot not online yet may be set up before it comes; at
    most 1,000 robots have settings. A session running on it keeps the topic it started with. 409 where the service
    drives no named robots or takes no robot's camera (``--robot-camera``)."""
    sessions = services.sessions
    sessions.set_camera_topic(name, body.topic)
    assert sessions.fleet is not None  # set_camera_topic refused otherwise
    saved = services.memory.robot_camera_topics()  # read after the write: what every replica sees now
    return RobotOut(
        name=name,
        online=name in sessions.fleet.directory.online(),
        session_id=services.memory.robot_sessions().get(name),
        camera_topic=sessions.camera_topic(name, saved),
        camera_topic_set=name in saved,
    )
