"""``/api/users/{id}/model``: a user's decision model per catalog: see it, reset it, export it."""

from __future__ import annotations

from fastapi import APIRouter, Query, Response

from hredm.catalogs import Catalog
from hredm.emotions import EMOTIONS
from hredm.errors import ConflictError, NotFoundError
from hredm.service.deps import Services, ServicesDep
from hredm.service.schemas import ModelOut, UserId, error_responses

router = APIRouter(tags=["models"], responses=error_responses(404))
CatalogName = Query(None, min_length=1, max_length=40, description="A shipped catalog (default: the service's)")


def not_blinded(services: Services, user_id: str) -> None:
    """Raises:
    ConflictError: For a participant of a study: their model's values would tell the conditions apart.
    """
    if services.sessions.studies.is_participant(user_id):
        raise ConflictError(f"user {user_id} takes part in a blinded study: their models are not shown")


def model_view(services: Services, user_id: str, catalog: Catalog) -> ModelOut:
    user = services.memory.user(user_id)
    not_blinded(services, user_id)
    stored = services.memory.model(user_id, catalog)
    values = stored[0].values.round(4).tolist() if stored else [[0.0] * len(catalog)] * len(EMOTIONS)
    kept = services.memory.stored_model(user_id, catalog)
    return ModelOut(
        user_id=user_id,
        catalog=catalog.name,
        learner=kept.kind if kept else user.learner,
        version=stored[1] if stored else 0,
        emotions=[e.label for e in EMOTIONS],
        behaviors=list(catalog.ids),
        values=values,
    )


# A participant of a blinded study has no model view: 409 (see not_blinded).
@router.get("/users/{user_id}/model", responses=error_responses(409))
def get_model(user_id: UserId, services: ServicesDep, catalog: str | None = CatalogName) -> ModelOut:
    return model_view(services, user_id, services.catalog(catalog))


@router.post("/users/{user_id}/model/reset", responses=error_responses(409))
def reset_model(user_id: UserId, services: ServicesDep, catalog: str | None = CatalogName) -> ModelOut:
    behaviors = services.catalog(catalog)
    not_blinded(services, user_id)
    services.memory.reset_model(user_id, behaviors)  # 404 for an unknown user
    return model_view(services, user_id, behaviors)


@router.get(
    "/users/{user_id}/model/export",
    response_class=Response,
    responses={
        200: {"content": {"application/json": {}}, "description": "The model as a Q-table JSON file"},
        **error_responses(409),
    },
)
def export_model(user_id: UserId, services: ServicesDep, catalog: str | None = CatalogName) -> Response:
    behaviors = services.catalog(catalog)
    services.memory.user(user_id)
    not_blinded(services, user_id)
    stored = services.memory.model(user_id, behaviors)
    if stored is None:
        raise NotFoundError(f"user {user_id} has no model for catalog {behaviors.name!r} yet")
    return Response(
        stored[0].to_json(),
        media_type="application/json",
        headers={"Content-Disposition": f'attachment; filename="{user_id}-{behaviors.name}-qtable.json"'},
    )
