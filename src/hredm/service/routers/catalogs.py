"""``/api/catalogs``: the shipped behavior catalogs (Table 5)."""

from __future__ import annotations

from fastapi import APIRouter

from hredm.catalogs import available_catalogs
from hredm.service.deps import ServicesDep
from hredm.service.schemas import BehaviorOut, CatalogOut, error_responses

router = APIRouter(tags=["catalogs"])


@router.get("/catalogs")
def list_catalogs() -> list[str]:
    return available_catalogs()


@router.get("/catalogs/{name}", responses=error_responses(404))
def get_catalog(name: str, services: ServicesDep) -> CatalogOut:
    catalog = services.catalog(name)
    return CatalogOut(
        name=catalog.name,
        description=catalog.description,
        source=catalog.source,
        behaviors=[
            BehaviorOut(id=b.id, name=b.name, proposal=b.proposal, execution=list(b.execution))
            for b in catalog.behaviors
        ],
    )
