"""``/api/sessions``: live sessions over REST, and each session's WebSocket.

The WebSocket is opened with a single-use ticket from ``POST /api/sessions/{id}/ticket`` (the API token never
travels in a URL) and only from the console's own origin or a configured one. Over it, the browser sends camera
frames (binary JPEG), microphone audio (binary: the 4 bytes ``PCM1``, then 16 kHz mono 16-bit little-endian PCM,
at most one second a message; ``PCM0`` instead for the first message after the microphone started; ``PCM2`` for
audio heard while the browser itself speaks (heard as silence); a JPEG never starts so; a stream is continuous,
silence sent as silence) and commands (JSON text, the same strict models as REST);
it receives every event of the session. Frames are perceived latest-first: a frame that arrives while the
previous one is still being perceived replaces any frame waiting, and the one replaced is dropped (counted in the
``faces`` events' ``dropped``), so a fast camera never builds a backlog. Audio is decoded on the session's voice
thread (``voice/hearing.py``), never on the socket's.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import ValidationError

from hredm.emotions import Emotion
from hredm.errors import ConflictError, HredmError, NotFoundError
from hredm.service.deps import Services, ServicesDep
from hredm.service.schemas import (
    COMMAND_TYPES,
    COMMANDS,
    ConsentCommand,
    ControlCommand,
    EmotionCommand,
    ExtendCommand,
    GestureCheckCommand,
    GestureCheckOut,
    NewSession,
    SessionOut,
    SwitchCommand,
    TicketOut,
    error_responses,
)
from hredm.service.security import origin_allowed
from hredm.service.sessions import Session

log = logging.getLogger(__name__)
AUDIO_TAG = b"PCM1"
"""The first bytes of a binary WebSocket message that carries audio rather than a camera frame: audio that goes on
from the last chunk. A stream is continuous (silence included), so that its audio is dated by when it was said, not
by when it arrived (``voice.Utterances.date``)."""
NEW_AUDIO_TAG = b"PCM0"
"""The same for the first chunk after the microphone started (again), or after audio that could not be sent: a
fresh stream."""
MASKED_AUDIO_TAG = b"PCM2"
"""The same for audio heard while the browser itself speaks (speech synthesis): it goes on from the last chunk,
is heard as silence, and as audio lost where it held sound (a "not" may have been said under it)."""
router = APIRouter(tags=["sessions"], responses=error_responses(404))
socket_router = APIRouter(tags=["sessions"])  # outside the token check: the socket authenticates by ticket


@router.post("/sessions", status_code=201, responses=error_responses(409))
def start_session(body: NewSession, services: ServicesDep) -> SessionOut:
    session = services.sessions.start(
        body.user_id, body.mode, services.catalog(body.catalog), body.robot, body.camera, body.camera_topic
    )
    return SessionOut(**session.state())


@router.get("/sessions")
def list_sessions(services: ServicesDep, user_id: str | None = None) -> list[SessionOut]:
    """The live sessions this service process runs (of one user, with ``user_id``): a console that reloads, or a
    second screen, finds the session it follows here."""
    return [SessionOut(**s.state()) for s in services.sessions.live() if user_id is None or s.user_id == user_id]


@router.get("/sessions/{session_id}")
def get_session(session_id: int, services: ServicesDep) -> SessionOut:
    return SessionOut(**services.sessions.get(session_id).state())


@router.post("/sessions/{session_id}/emotion")
def enter_emotion(session_id: int, body: EmotionCommand, services: ServicesDep) -> SessionOut:
    session = services.sessions.get(session_id)
    session.set_emotion(Emotion.parse(body.emotion))
    return SessionOut(**session.state())


@router.post("/sessions/{session_id}/consent", responses=error_responses(409))
def give_consent(session_id: int, body: ConsentCommand, services: ServicesDep) -> SessionOut:
    """The user's yes (only the JSON literal ``true``) or no to the proposal named. 409 when it answers nothing:
    nothing asked, another proposal, not one of the user's channels, answered already, the time is over, or the
    session is paused."""
    session = services.sessions.get(session_id)
    if not session.answer(body.accept, "click", body.proposal):
        raise ConflictError(session.channel.refusal("click", body.proposal) or "the proposal was answered already")
    return SessionOut(**session.state())


@router.post("/sessions/{session_id}/switch", responses=error_responses(409))
def press_switch(session_id: int, body: SwitchCommand, services: ServicesDep) -> SessionOut:
    """A switch press: the user's yes key is yes, their no key no, within the answer window of the proposal named."""
    session = services.sessions.get(session_id)
    _press(session, body)
    return SessionOut(**session.state())


@router.post("/sessions/{session_id}/extend", responses=error_responses(409))
def extend_answer_time(session_id: int, body: ExtendCommand, services: ServicesDep) -> SessionOut:
    """More time to answer the proposal named."""
    session = services.sessions.get(session_id)
    session.extend(body.seconds, body.proposal)
    return SessionOut(**session.state())


@router.post("/sessions/{session_id}/gesture-check", status_code=202, responses=error_responses(409))
def gesture_check(session_id: int, body: GestureCheckCommand, services: ServicesDep) -> GestureCheckOut:
    """Check how hredm reads the user's nods (a camera session, no proposal open): the session pauses, the user keeps
    still, nods five times and shakes five times as ``gesture_check`` events say; the result is kept with the user
    (``gesture_check`` of ``GET /api/users/{id}``) and the session stays paused."""
    session = services.sessions.get(session_id)
    seconds = {"still": body.still_seconds, "nod": body.nod_seconds, "shake": body.shake_seconds}
    return GestureCheckOut(**session.start_gesture_check(seconds))


def _press(session: Session, body: SwitchCommand) -> None:
    """Raises ConflictError when the press answered nothing, saying why."""
    if session.press(body.key, body.proposal):
        return
    if session.channel.settings.switch_answer(body.key) is None:
        raise ConflictError(f"{body.key} is not one of this user's switch keys")
    raise ConflictError(session.channel.refusal("switch", body.proposal) or "the proposal was answered already")


@router.post("/sessions/{session_id}/control")
def control(session_id: int, body: ControlCommand, services: ServicesDep) -> SessionOut:
    if body.action == "stop":
        return SessionOut(**services.sessions.stop(session_id).state())
    session = services.sessions.get(session_id)
    note = session.control(body.action)
    return SessionOut(**session.state(), note=note)


@router.post("/sessions/{session_id}/ticket", status_code=201)
def ticket(session_id: int, services: ServicesDep) -> TicketOut:
    services.sessions.get(session_id)
    return TicketOut(ticket=services.tickets.issue(session_id), expires_in=services.tickets.ttl)


@socket_router.websocket("/api/sessions/{session_id}/ws")
async def session_socket(websocket: WebSocket, session_id: int, ticket: str | None = None) -> None:
    services: Services | None = getattr(websocket.app.state, "services", None)
    if services is None:
        await websocket.close(code=1013, reason="the service is starting or stopping")
        return
    if not origin_allowed(websocket.headers, services.settings.allowed_origins):
        await websocket.close(code=1008, reason="origin not allowed")
        return
    if not services.tickets.redeem(ticket, session_id):
        client = websocket.client.host if websocket.client else "unknown"
        too_many = await websocket.app.state.failed_auth.fail(client)  # slowed, as a wrong token is
        reason = "too many failed authentications" if too_many else "missing, used or expired ticket"
        await websocket.close(code=1008, reason=reason)
        return
    try:
        session = services.sessions.get(session_id)
    except NotFoundError:
        await websocket.close(code=1008, reason=f"no live session {session_id}")
        return
    await websocket.accept()
    queue = session.events.subscribe()
    await websocket.send_json({"type": "hello", **session.state(), "history": list(session.history)})
    frames = _LatestFrame(session)
    tasks = [
        asyncio.create_task(_forward(queue, websocket)),
        asyncio.create_task(_perceive(frames, websocket, session, services.settings.max_frame_pixels)),
    ]
    try:
        await _receive(websocket, services, session, frames)
    except WebSocketDisconnect:
        pass
    finally:
        for task in tasks:
            task.cancel()
        session.events.unsubscribe(queue)


class _LatestFrame:
    """The one frame waiting to be perceived: a newer one replaces it (the replaced one counts as dropped)."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.frame: bytes | None = None
        self.ready = asyncio.Event()

    def put(self, frame: bytes) -> None:
        if self.frame is not None:
            self.session.frames_dropped += 1
        self.frame = frame
        self.ready.set()

    async def take(self) -> bytes:
        await self.ready.wait()
        self.ready.clear()
        frame, self.frame = self.frame, None
        assert frame is not None  # set together with ready
        return frame


async def _forward(queue: asyncio.Queue[dict[str, Any]], websocket: WebSocket) -> None:
    with contextlib.suppress(Exception):
        while True:
            await websocket.send_json(await queue.get())


async def _perceive(frames: _LatestFrame, websocket: WebSocket, session: Session, max_pixels: int) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while True:
            frame = await frames.take()
            try:
                await asyncio.to_thread(session.process_frame, frame, max_pixels)
            except HredmError as exc:
                await websocket.send_json({"type": "error", "detail": exc.public_message()})
            except Exception:  # a bug must not silently stop this socket's perception
                log.exception("session %s: a frame could not be perceived", session.id)
                await websocket.send_json({"type": "error", "detail": "internal error while perceiving a frame"})


async def _receive(websocket: WebSocket, services: Services, session: Session, frames: _LatestFrame) -> None:
    limit = services.settings.max_frame_bytes
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            raise WebSocketDisconnect(message.get("code", 1000))
        data, text = message.get("bytes"), message.get("text")
        try:
            if data is not None and data[:4] in (AUDIO_TAG, NEW_AUDIO_TAG, MASKED_AUDIO_TAG):
                session.hear(data[4:], new_stream=data[:4] == NEW_AUDIO_TAG, masked=data[:4] == MASKED_AUDIO_TAG)
            elif data is not None:
                if len(data) > limit:
                    await websocket.send_json({"type": "error", "detail": f"frame over {limit} bytes"})
                    await websocket.close(code=1009, reason="frame too large")
                    return
                if session.pipeline is None:
                    await websocket.send_json(
                        {"type": "error", "detail": "this session is in simulation mode: it takes emotions, not frames"}
                    )
                    continue
                frames.put(data)
            elif text is not None:
                await _command(websocket, services, session, text)
        except HredmError as exc:
            await websocket.send_json({"type": "error", "detail": exc.public_message()})


async def _command(websocket: WebSocket, services: Services, session: Session, text: str) -> None:
    """One JSON command, validated by the same strict models as REST (the input is never echoed back)."""
    try:
        raw = json.loads(text)
    except (ValueError, RecursionError):  # not JSON, or nested too deep to parse
        raw = None
    if not isinstance(raw, dict) or "type" not in raw:
        await websocket.send_json({"type": "error", "detail": "expected a JSON object with a 'type'"})
        return
    if raw["type"] not in COMMAND_TYPES:
        kind = raw["type"] if isinstance(raw["type"], str) else type(raw["type"]).__name__
        await websocket.send_json({"type": "error", "detail": f"unknown command {kind[:40]!r}"})
        return
    try:
        command = COMMANDS.validate_python(raw)
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(str(p)[:40] for p in e['loc'][1:])}: {e['msg']}" for e in exc.errors()[:5])
        await websocket.send_json({"type": "error", "detail": f"invalid {raw['type']} command ({problems})"})
        return
    if isinstance(command, EmotionCommand):
        session.set_emotion(Emotion.parse(command.emotion))
    elif isinstance(command, ConsentCommand):
        if not session.answer(command.accept, "click", command.proposal):
            detail = session.channel.refusal("click", command.proposal) or "the proposal was answered already"
            await websocket.send_json({"type": "error", "status": 409, "detail": detail})
    elif isinstance(command, SwitchCommand):
        try:
            _press(session, command)
        except ConflictError as exc:  # as REST's 409
            await websocket.send_json({"type": "error", "status": 409, "detail": exc.public_message()})
    elif isinstance(command, ExtendCommand):
        session.extend(command.seconds, command.proposal)
    elif command.action == "stop":
        await asyncio.to_thread(services.sessions.stop, session.id)
    else:
        session.control(command.action)
