"""``/api/robots``: the named robots behind the Zenoh router (``--robot-router``), live or driven."""

from __future__ import annotations

from fastapi import APIRouter

from hredm.service.deps import ServicesDep
from hredm.service.schemas import RobotOut

router = APIRouter(tags=["robots"])


@router.get("/robots")
def list_robots(services: ServicesDep) -> list[RobotOut]:
    """Every robot online now, and every robot an open session drives (fleet-wide, from the memory): online or
    not, and the session driving it. Empty when the service drives no named robots."""
    fleet = services.sessions.fleet
    if fleet is None:
        return []
    online = fleet.directory.online()
    driven = services.memory.robot_sessions()
    return [
        RobotOut(name=name, online=name in online, session_id=driven.get(name))
        for name in sorted(set(online) | set(driven))
    ]
