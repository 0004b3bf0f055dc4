"""The FastAPI app: REST for users, catalogs, models and interactions; a WebSocket per session; the console.

Every endpoint that reads or changes data needs ``Authorization: Bearer <token>`` (the WebSocket takes
``?token=``); ``/health``, ``/openapi.json`` and the console's static page hold no data and stay public.
Library errors map to HTTP statuses in one handler; bodies and frames are size-limited.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
from collections.abc import AsyncIterator, Awaitable, Callable
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import Depends, FastAPI, HTTPException, Query, Request, WebSocket, WebSocketDisconnect, status
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, Field

from hredm import __version__
from hredm.catalogs import Catalog, available_catalogs, load_catalog
from hredm.decision.personal import PopulationPrior
from hredm.emotions import EMOTIONS, Emotion
from hredm.errors import ConfigError, DataFileError, HredmError, OutputExistsError
from hredm.execution.bus import BusConfig, BusNavigator, open_session
from hredm.execution.house import House, load_house
from hredm.interaction.memory import SCHEMA_VERSION, Memory, NotFoundError
from hredm.service.sessions import Session
from hredm.service.settings import Settings, resolve_token, token_matches

STATIC = resources.files("hredm.service") / "static"


class NewUser(BaseModel):
    display_name: str = Field(min_length=1, max_length=80)
    consent: bool = True
    store_frames: bool = False
    learner: Literal["paper_q", "bayes"] = "paper_q"


class UserChange(BaseModel):
    consent: bool | None = None
    store_frames: bool | None = None
    learner: Literal["paper_q", "bayes"] | None = None


class NewSession(BaseModel):
    user_id: str = Field(min_length=1, max_length=40)
    mode: Literal["simulation", "camera"] = "simulation"
    catalog: str | None = Field(None, max_length=40)


class EmotionInput(BaseModel):
    emotion: str = Field(min_length=1, max_length=20)


class ConsentInput(BaseModel):
    accept: bool


class ControlInput(BaseModel):
    action: Literal["pause", "resume", "stop"]


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app, with its memory opened and its token resolved (nothing happens at import time)."""
    settings = settings or Settings()
    token_digest, new_token = resolve_token(settings)
    memory = Memory(settings.db)
    house = load_house()
    prior = PopulationPrior.load(settings.prior) if settings.prior is not None else None
    resources_to_close = contextlib.ExitStack()
    bus: tuple[Any, BusConfig] | None = None
    if settings.robot_connect:
        bus_config = BusConfig(connect=(settings.robot_connect,), prefix=settings.robot_prefix)
        bus = (resources_to_close.enter_context(open_session(bus_config)), bus_config)
    sessions: dict[int, Session] = {}
    recognizer: list[Any] = []  # loaded on the first camera session

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        yield
        for session in list(sessions.values()):
            session.stop(wait=10.0)
        memory.close()
        resources_to_close.close()

    app = FastAPI(
        title="hredm",
        version=__version__,
        lifespan=lifespan,
        description="HREDM as a service: users, their decision models, interactions, live sessions.",
    )
    app.state.settings, app.state.memory, app.state.new_token, app.state.sessions = (
        settings,
        memory,
        new_token,
        sessions,
    )

    @app.middleware("http")
    async def limit_body(request: Request, call_next: Callable[[Request], Awaitable[Response]]) -> Response:
        length = request.headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > settings.max_body_bytes):
            return JSONResponse({"detail": f"request body over {settings.max_body_bytes} bytes"}, status_code=413)
        return await call_next(request)

    @app.exception_handler(HredmError)
    async def library_error(_: Request, exc: HredmError) -> JSONResponse:
        code = {NotFoundError: 404, OutputExistsError: 409, DataFileError: 422, ConfigError: 422}.get(type(exc), 400)
        return JSONResponse({"detail": str(exc)}, status_code=code)

    def authorised(request: Request) -> None:
        scheme, _, offered = request.headers.get("authorization", "").partition(" ")
        if scheme.lower() != "bearer" or not token_matches(token_digest, offered.strip()):
            raise HTTPException(
                status.HTTP_401_UNAUTHORIZED, "missing or wrong bearer token", headers={"WWW-Authenticate": "Bearer"}
            )

    auth = [Depends(authorised)]

    def session_of(session_id: int) -> Session:
        if session_id not in sessions:
            raise NotFoundError(f"no live session {session_id}")
        return sessions[session_id]

    # -- public --------------------------------------------------------------------------------------------

    @app.get("/health")
    def health() -> dict[str, Any]:
        return {"status": "ok", "version": __version__, "schema_version": SCHEMA_VERSION}

    @app.get("/", include_in_schema=False)
    def console() -> FileResponse:
        with resources.as_file(STATIC / "index.html") as path:
            return FileResponse(path)

    with resources.as_file(STATIC) as static_dir:
        app.mount("/static", StaticFiles(directory=Path(static_dir)), name="static")

    # -- users -----------------------------------------------------------------------------------------------

    @app.get("/api/users", dependencies=auth)
    def list_users() -> list[dict[str, Any]]:
        return [vars(u) for u in memory.users()]

    @app.post("/api/users", dependencies=auth, status_code=201)
    def create_user(body: NewUser) -> dict[str, Any]:
        return vars(
            memory.create_user(
                body.display_name, consent=body.consent, store_frames=body.store_frames, learner=body.learner
            )
        )

    @app.get("/api/users/{user_id}", dependencies=auth)
    def get_user(user_id: str) -> dict[str, Any]:
        return vars(memory.user(user_id))

    @app.patch("/api/users/{user_id}", dependencies=auth)
    def change_user(user_id: str, body: UserChange) -> dict[str, Any]:
        return vars(
            memory.update_user(user_id, consent=body.consent, store_frames=body.store_frames, learner=body.learner)
        )

    @app.delete("/api/users/{user_id}", dependencies=auth, status_code=204)
    def delete_user(user_id: str) -> Response:
        for session in [s for s in sessions.values() if s.user_id == user_id]:
            session.stop(wait=10.0)  # its last interaction is written before the user's data goes
            sessions.pop(session.id, None)
        memory.delete_user(user_id)
        return Response(status_code=204)

    # -- catalogs, models, interactions ---------------------------------------------------------------------

    @app.get("/api/catalogs", dependencies=auth)
    def list_catalogs() -> list[str]:
        return available_catalogs()

    def shipped_catalog(name: str) -> Catalog:
        """A shipped catalog by name (the API takes no file paths); 404 otherwise."""
        if name not in available_catalogs():
            raise NotFoundError(f"no catalog {name!r}; expected one of {', '.join(available_catalogs())}")
        return load_catalog(name)

    @app.get("/api/catalogs/{name}", dependencies=auth)
    def get_catalog(name: str) -> dict[str, Any]:
        catalog = shipped_catalog(name)
        return {
            "name": catalog.name,
            "description": catalog.description,
            "source": catalog.source,
            "behaviors": [
                {"id": b.id, "name": b.name, "proposal": b.proposal, "execution": b.execution}
                for b in catalog.behaviors
            ],
        }

    def model_view(user_id: str, catalog: Catalog) -> dict[str, Any]:
        user = memory.user(user_id)
        stored = memory.model(user_id, catalog)
        values = stored[0].values.round(4).tolist() if stored else [[0.0] * len(catalog)] * len(EMOTIONS)
        kept = memory.stored_model(user_id, catalog)
        return {
            "user_id": user_id,
            "catalog": catalog.name,
            "learner": kept.kind if kept else user.learner,
            "version": stored[1] if stored else 0,
            "emotions": [e.label for e in EMOTIONS],
            "behaviors": list(catalog.ids),
            "values": values,
        }

    @app.get("/api/users/{user_id}/model", dependencies=auth)
    def get_model(user_id: str, catalog: str = settings.catalog) -> dict[str, Any]:
        return model_view(user_id, shipped_catalog(catalog))

    @app.post("/api/users/{user_id}/model/reset", dependencies=auth)
    def reset_model(user_id: str, catalog: str = settings.catalog) -> dict[str, Any]:
        behaviors = shipped_catalog(catalog)
        memory.reset_model(user_id, behaviors)  # 404 for an unknown user
        return model_view(user_id, behaviors)

    @app.get("/api/users/{user_id}/model/export", dependencies=auth)
    def export_model(user_id: str, catalog: str = settings.catalog) -> Response:
        behaviors = shipped_catalog(catalog)
        memory.user(user_id)
        stored = memory.model(user_id, behaviors)
        if stored is None:
            raise NotFoundError(f"user {user_id} has no model for catalog {catalog!r} yet")
        return Response(
            stored[0].to_json(),
            media_type="application/json",
            headers={"Content-Disposition": f'attachment; filename="{user_id}-{catalog}-qtable.json"'},
        )

    @app.get("/api/interactions", dependencies=auth)
    def list_interactions(
        user_id: str | None = None,
        since: str | None = Query(None, max_length=40, description="ISO time, inclusive"),
        until: str | None = Query(None, max_length=40, description="ISO time, exclusive"),
        limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
    ) -> list[dict[str, Any]]:
        if user_id is not None:
            memory.user(user_id)
        return [i.to_dict() for i in memory.interactions(user_id, since, until, limit)]

    # -- the house -----------------------------------------------------------------------------------------

    @app.get("/api/house", dependencies=auth)
    def get_house() -> dict[str, Any]:
        width, height = house.map.size_m
        return {
            "width": width,
            "height": height,
            "origin": house.map.origin,
            "places": {n: p.pose.as_dict() for n, p in house.places.items()},
        }

    @app.get("/api/house.png", dependencies=auth)
    def house_png() -> Response:
        return Response(_house_png(house), media_type="image/png")

    # -- sessions ------------------------------------------------------------------------------------------

    @app.post("/api/sessions", dependencies=auth, status_code=201)
    def start_session(body: NewSession) -> dict[str, Any]:
        catalog = shipped_catalog(body.catalog or settings.catalog)
        memory.user(body.user_id)
        for old in [s for s in sessions.values() if s.user_id == body.user_id]:
            old.stop(wait=10.0)
            sessions.pop(old.id, None)
        if body.mode == "camera" and not recognizer:
            from hredm.recognition.recognizer import EmotionRecognizer

            recognizer.append(EmotionRecognizer())
        if prior is not None:
            prior.check_catalog(catalog, settings.prior or "<prior>")
        session = Session(
            memory,
            body.user_id,
            catalog,
            house,
            body.mode,
            settings.speedup,
            settings.consent_timeout,
            recognizer[0] if recognizer else None,
            prior,
            BusNavigator(bus[0], bus[1], settings.robot_timeout, house.frame_id) if bus else None,
        )
        sessions[session.id] = session
        return session.state()

    @app.get("/api/sessions/{session_id}", dependencies=auth)
    def get_session(session_id: int) -> dict[str, Any]:
        return session_of(session_id).state()

    @app.post("/api/sessions/{session_id}/emotion", dependencies=auth)
    def enter_emotion(session_id: int, body: EmotionInput) -> dict[str, Any]:
        session = session_of(session_id)
        session.set_emotion(Emotion.parse(body.emotion))
        return session.state()

    @app.post("/api/sessions/{session_id}/consent", dependencies=auth)
    def give_consent(session_id: int, body: ConsentInput) -> dict[str, Any]:
        session = session_of(session_id)
        if not session.answer(body.accept, "click"):
            raise HTTPException(409, "nothing is being proposed right now")
        return session.state()

    @app.post("/api/sessions/{session_id}/control", dependencies=auth)
    def control(session_id: int, body: ControlInput) -> dict[str, Any]:
        session = session_of(session_id)
        session.control(body.action)
        if body.action == "stop":
            sessions.pop(session_id, None)
        return session.state()

    @app.websocket("/api/sessions/{session_id}/ws")
    async def session_socket(websocket: WebSocket, session_id: int, token: str | None = None) -> None:
        if not token_matches(token_digest, token):
            await websocket.close(code=1008, reason="missing or wrong token")
            return
        if session_id not in sessions:
            await websocket.close(code=1008, reason=f"no live session {session_id}")
            return
        session = sessions[session_id]
        await websocket.accept()
        queue = session.subscribe()
        await websocket.send_json({"type": "hello", **session.state(), "history": list(session.history)})
        sender = asyncio.create_task(_forward(queue, websocket))
        try:
            await _receive(websocket, session, settings.max_frame_bytes)
        except WebSocketDisconnect:
            pass
        finally:
            sender.cancel()
            session.unsubscribe(queue)

    return app


async def _forward(queue: asyncio.Queue[dict[str, Any]], websocket: WebSocket) -> None:
    with contextlib.suppress(Exception):
        while True:
            await websocket.send_json(await queue.get())


async def _receive(websocket: WebSocket, session: Session, max_frame_bytes: int) -> None:
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            raise WebSocketDisconnect(message.get("code", 1000))
        data, text = message.get("bytes"), message.get("text")
        try:
            if data is not None:
                if len(data) > max_frame_bytes:
                    await websocket.send_json({"type": "error", "detail": f"frame over {max_frame_bytes} bytes"})
                    await websocket.close(code=1009, reason="frame too large")
                    return
                await asyncio.to_thread(session.process_frame, data)
            elif text is not None:
                await _command(websocket, session, text)
        except HredmError as exc:
            await websocket.send_json({"type": "error", "detail": str(exc)})


async def _command(websocket: WebSocket, session: Session, text: str) -> None:
    import json

    try:
        command = json.loads(text)
        kind = command["type"]
    except (ValueError, KeyError, TypeError):
        await websocket.send_json({"type": "error", "detail": "expected a JSON object with a 'type'"})
        return
    if kind == "emotion":
        session.set_emotion(Emotion.parse(str(command.get("emotion", ""))))
    elif kind == "consent":
        if not session.answer(bool(command.get("accept")), "click"):
            await websocket.send_json({"type": "error", "detail": "nothing is being proposed right now"})
    elif kind == "control" and command.get("action") in ("pause", "resume", "stop"):
        session.control(command["action"])
    else:
        await websocket.send_json({"type": "error", "detail": f"unknown command {kind!r}"})


def _house_png(house: House) -> bytes:
    import numpy as np
    from PIL import Image

    shade = np.where(house.map.occupied, 40, np.where(house.map.free, 255, 180)).astype(np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(shade).save(buffer, format="PNG")
    return buffer.getvalue()
