"""``/api/interactions``: the logged proposals and what came of them."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from hredm.service.deps import ServicesDep
from hredm.service.schemas import InteractionOut, error_responses

router = APIRouter(tags=["interactions"])


@router.get("/interactions", responses=error_responses(404))
def list_interactions(
    services: ServicesDep,
    user_id: Annotated[str | None, Query(max_length=40)] = None,
    since: Annotated[str | None, Query(max_length=40, description="ISO time, inclusive")] = None,
    until: Annotated[str | None, Query(max_length=40, description="ISO time, exclusive")] = None,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
) -> list[InteractionOut]:
    if user_id is not None:
        services.memory.user(user_id)
    return [InteractionOut(**i.to_dict()) for i in services.memory.interactions(user_id, since, until, limit)]
