"""``/api/users``: the people served, their consent and privacy settings."""

from __future__ import annotations

from fastapi import APIRouter, Response

from hredm.service.deps import ServicesDep
from hredm.service.schemas import NewUser, UserChange, UserId, UserOut, error_responses

router = APIRouter(tags=["users"])


@router.get("/users")
def list_users(services: ServicesDep) -> list[UserOut]:
    """The people served, without the participants of studies (``/api/studies`` lists those, by pseudonym)."""
    participants = services.sessions.studies.participant_ids()
    return [UserOut.of(u) for u in services.memory.users() if u.id not in participants]


@router.post("/users", status_code=201, responses=error_responses(409))
def create_user(body: NewUser, services: ServicesDep) -> UserOut:
    user = services.memory.create_user(
        body.display_name,
        consent=body.consent,
        store_frames=body.store_frames,
        learner=body.learner,
        answering=body.answering.settings() if body.answering is not None else None,
        max_users=services.settings.max_users,
    )
    return UserOut.of(user)


@router.get("/users/{user_id}", responses=error_responses(404))
def get_user(user_id: UserId, services: ServicesDep) -> UserOut:
    return UserOut.of(services.memory.user(user_id))


@router.patch("/users/{user_id}", responses=error_responses(404, 409))
def change_user(user_id: UserId, body: UserChange, services: ServicesDep) -> UserOut:
    # Withdrawing consent ends the user's live session at once: no further proposal is made to them.
    answering = None
    if body.answering is not None:  # only what the request names changes
        answering = body.answering.merged(services.memory.user(user_id).answering)
    user = services.sessions.change_user(
        user_id, consent=body.consent, store_frames=body.store_frames, learner=body.learner, answering=answering
    )
    return UserOut.of(user)


@router.delete("/users/{user_id}", status_code=204, response_class=Response, responses=error_responses(404))
def delete_user(user_id: UserId, services: ServicesDep) -> Response:
    services.sessions.delete_user(user_id)  # their session ends, its last interaction written, then their data goes
    services.voice_takes.discard(user_id)  # and the takes of a voice check under way
    return Response(status_code=204)
