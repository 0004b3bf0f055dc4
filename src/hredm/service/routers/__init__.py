"""The service's routes, one module per resource. :data:`api` gathers them under ``/api`` behind the token, so a
route added to any of them is protected by default."""

from __future__ import annotations

from fastapi import APIRouter, Depends

from hredm.service.deps import require_token
from hredm.service.routers import (
    catalogs,
    house,
    interactions,
    models,
    robots,
    sessions,
    studies,
    users,
    voice_checks,
)
from hredm.service.schemas import error_responses

api = APIRouter(
    prefix="/api", dependencies=[Depends(require_token)], responses=error_responses(400, 401, 413, 422, 429, 503)
)
for module in (users, voice_checks, catalogs, models, interactions, house, sessions, robots, studies):
    api.include_router(module.router)

__all__ = ["api"]
