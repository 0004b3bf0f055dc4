"""``/api/users/{id}/voice-check``: a caregiver's check of how hredm hears one user's voice (``voice/check.py``).

The takes are sent one WAV file a request, wait in the service's memory (``service/voice_checks.py``), and are
discarded when the check runs; the check keeps its verdict and adaptation with the user, their recordings only if
asked. It answers no proposal and touches no session: a session whose voice channel has started keeps the
threshold it started with, and one that starts after the check hears the user at the new one.
"""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Query, Request, Response
from fastapi.concurrency import run_in_threadpool

from hredm.service.deps import ServicesDep
from hredm.service.schemas import UserId, VoiceCheckCommand, VoiceCheckOut, VoiceTakesOut, error_responses
from hredm.service.voice_checks import TAKE_SECONDS, library_check, takes_out

router = APIRouter(tags=["voice check"])
WAV_TYPES = ("audio/wav", "audio/x-wav", "audio/wave", "audio/vnd.wave")
TAKE_BODY = {
    "requestBody": {
        "required": True,
        "description": f"One WAV file: 16 kHz mono 16-bit, at most {TAKE_SECONDS:g} s.",
        "content": {"audio/wav": {"schema": {"type": "string", "format": "binary"}}},
    }
}


@router.post(
    "/users/{user_id}/voice-check/takes",
    status_code=201,
    responses=error_responses(404, 409, 415),
    openapi_extra=TAKE_BODY,
)
async def add_take(
    user_id: UserId,
    request: Request,
    services: ServicesDep,
    label: Annotated[Literal["yes", "no", "other"], Query(description="What the user was asked to say.")],
) -> VoiceTakesOut:
    """One take of the user's voice check: the body is a WAV file of the user saying ``label`` (another word for
    ``other``). The takes wait in the service's memory, never in the database, until the check runs, the takes are
    discarded or the user is deleted, and 30 minutes after the last one."""
    media = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if media not in WAV_TYPES:
        raise HTTPException(415, f"a take is sent as audio/wav (got {media[:40] or 'no Content-Type'})")
    body = await request.body()
    takes = await run_in_threadpool(services.voice_takes.add, user_id, label, body)
    return VoiceTakesOut(**takes_out(user_id, takes))


@router.delete(
    "/users/{user_id}/voice-check/takes",
    status_code=204,
    response_class=Response,
    responses=error_responses(404),
)
def discard_takes(user_id: UserId, services: ServicesDep) -> Response:
    """Discard the user's pending takes (a check that is running keeps its own)."""
    services.memory.user(user_id)
    services.voice_takes.discard(user_id)
    return Response(status_code=204)


@router.post("/users/{user_id}/voice-check", responses=error_responses(404, 409))
def run_check(user_id: UserId, body: VoiceCheckCommand, services: ServicesDep) -> VoiceCheckOut:
    """Run the voice check on the user's pending takes (at least 5 yes and 5 no), keep its verdict and adaptation
    with the user (``voice_check`` of ``GET /api/users/{id}``; the recordings too with ``keep_recordings``), and
    discard the takes. Answers no proposal; a session that starts after it hears the user at the new threshold."""
    check = services.voice_takes.run(user_id, library_check(body.keep_recordings), body.keep_recordings)
    return VoiceCheckOut(**check.to_dict())
