"""The FastAPI app: REST for users, catalogs, models, interactions, the house and sessions (``routers/``); a
WebSocket per session; the console.

Every route under ``/api`` needs ``Authorization: Bearer <token>`` (a router-level dependency, so a new route is
protected by default); a session's WebSocket takes a single-use ticket instead. ``/health``, ``/openapi.json`` and
the console's static files hold no data and stay public. The resources (memory, house, robot bus, sessions) are
opened in the lifespan and closed after it. Library errors map to HTTP statuses by ``isinstance`` on one tree
(``hredm.errors``); bodies are limited by the bytes received, and validation errors never echo the input.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
import socket
from collections.abc import AsyncIterator
from dataclasses import replace
from importlib import resources
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import compile_path

from hredm import __version__
from hredm.decision.personal import PopulationPrior
from hredm.errors import HredmError
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.bus.session import BusConfig, open_session
from hredm.execution.house import load_house
from hredm.interaction.engine import LoopConfig
from hredm.memory.store import SCHEMA_VERSION, Memory
from hredm.perception.faces import AlignedFraming, parse_zooms
from hredm.perception.pipeline import PerceptionConfig
from hredm.recognition.recognizer import EmotionRecognizer
from hredm.service.deps import Services
from hredm.service.routers import api
from hredm.service.routers.sessions import socket_router
from hredm.service.schemas import Health
from hredm.service.security import BodyLimit, FailedAuth, SecurityHeaders, Tickets
from hredm.service.sessions import RobotFleet, SessionManager
from hredm.service.settings import Settings, resolve_token
from hredm.service.voice_checks import PendingTakes
from hredm.studies.questionnaire import load_questionnaires

STATIC = resources.files("hredm.service") / "static"
log = logging.getLogger(__name__)


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app, with its token resolved; its resources open when it starts (nothing happens at import time)."""
    settings = settings or Settings()
    # A bad emotion model is a start-up error, before a token is made or anything listens; the one given is loaded
    # once and shared by every camera session (the shipped one is loaded on the first camera session).
    emotion_model = EmotionRecognizer(settings.emotion_model) if settings.emotion_model is not None else None
    token_digest, new_token = resolve_token(settings)
    if settings.prior is not None:  # a bad prior is a start-up error, before anything listens
        PopulationPrior.load(settings.prior)
    questionnaires = load_questionnaires(settings.questionnaires)  # so is a bad questionnaire

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        with contextlib.ExitStack() as stack:
            memory = Memory(
                settings.db,
                busy_timeout=settings.db_busy_timeout,
                owner=f"{socket.gethostname()}:{os.getpid()}:{secrets.token_hex(4)}",
                session_lease=settings.session_lease,
            )
            stack.callback(memory.close)
            # A process that is gone cannot be serving its sessions. An SQLite file is one service's: every open
            # session is such a leftover. A server is shared by replicas: only sessions whose lease ran out are.
            left_open = memory.end_open_sessions(expired_only=memory.backend.shared)
            if left_open:
                log.warning("ended %d session(s) left open by an earlier run", left_open)
            house = load_house()
            navigator = None
            secure = BusConfig(
                ros_transport=settings.robot_transport,
                domain_id=settings.robot_domain_id,
                tls_root_ca=str(settings.bus_tls_root_ca) if settings.bus_tls_root_ca else None,
                user=settings.bus_user,
                password=settings.bus_password.get_secret_value() if settings.bus_password else None,
            )
            if settings.robot_connect:
                bus_config = replace(secure, connect=(settings.robot_connect,), prefix=settings.robot_prefix)
                bus = stack.enter_context(open_session(bus_config))

                def navigator() -> BusNavigator:
                    return BusNavigator(bus, bus_config, settings.robot_timeout, house.frame_id)

            fleet = None
            if settings.robot_router:
                router_bus = stack.enter_context(
                    open_session(replace(secure, connect=(settings.robot_router,), mode="client"))
                )
                fleet = RobotFleet(router_bus, settings.robot_timeout, house.frame_id, secure)
                stack.callback(fleet.close)

            prior = PopulationPrior.load(settings.prior) if settings.prior is not None else None
            config = LoopConfig(consent_timeout=settings.consent_timeout, observe_timeout=1.0, after_timeout=120.0)
            framing = AlignedFraming(zooms=parse_zooms(settings.zooms))
            rate = settings.recognitions_per_second
            perception = PerceptionConfig(
                detector=settings.detector,
                detect_width=settings.detect_width,
                framing=framing,
                recognise_interval=1 / rate if rate > 0 else 0.0,
            )
            sessions = SessionManager(
                memory,
                house,
                config,
                settings.speedup,
                settings.max_sessions,
                prior,
                navigator=navigator,
                recognizer=(lambda: emotion_model) if emotion_model is not None else None,
                perception=perception,
                fleet=fleet,
                robot_microphone=settings.robot_microphone,
                robot_camera=settings.robot_camera,
                camera_topics=settings.camera_topics(),
                max_frame_pixels=settings.max_frame_pixels,
            )
            stack.callback(sessions.stop_all)  # first out: every last interaction is written before the file closes
            voice_takes = PendingTakes(memory)  # voice checks' takes: in this process's memory, never stored
            stack.callback(voice_takes.close)
            app.state.services = Services(
                settings, memory, house, sessions, Tickets(settings.ticket_ttl), prior, voice_takes, questionnaires
            )
            try:
                yield
            finally:
                app.state.services = None

    app = FastAPI(
        title="hredm",
        version=__version__,
        lifespan=lifespan,
        description="HREDM as a service: users, their decision models, interactions, live sessions.",
    )
    app.state.settings, app.state.new_token, app.state.services = settings, new_token, None
    app.state.token_digest, app.state.failed_auth = (
        token_digest,
        FailedAuth(settings.auth_failure_limit, step=settings.auth_failure_delay),
    )
    # Outermost first: the security headers on every answer (a 413 too), then the body limit.
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    app.add_middleware(SecurityHeaders)

    @app.exception_handler(HredmError)
    async def library_error(_: Request, exc: HredmError) -> JSONResponse:
        return JSONResponse({"detail": exc.public_message()}, status_code=exc.status)

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code == 405:  # Allow: every method the document gives the path, not only the first route's
            # As OpenAPI resolves a path: the matching templates with the fewest parameters (a concrete path such
            # as /api/studies/conditions before /api/studies/{study_id}).
            matching = [
                (template.count("{"), operations)
                for template, operations in app.openapi()["paths"].items()
                if compile_path(template)[0].fullmatch(request.url.path)
            ]
            fewest = min((count for count, _ in matching), default=0)
            methods = {method.upper() for count, operations in matching if count == fewest for method in operations}
            exc = StarletteHTTPException(405, exc.detail, headers={"Allow": ", ".join(sorted(methods))})
        return await http_exception_handler(request, exc)

    @app.exception_handler(RequestValidationError)
    async def invalid_request(_: Request, exc: RequestValidationError) -> JSONResponse:
        # Where and what, never the input itself (which may be a large or hostile body).
        errors = [
            {"loc": [str(p)[:40] for p in e.get("loc", ())], "msg": e.get("msg", ""), "type": e.get("type", "")}
            for e in exc.errors()[:10]
        ]
        return JSONResponse({"detail": errors}, status_code=422)

    @app.get("/health", tags=["public"])
    def health() -> Health:
        return Health(status="ok", version=__version__, schema_version=SCHEMA_VERSION)

    @app.get("/", include_in_schema=False)
    def console() -> FileResponse:
        with resources.as_file(STATIC / "index.html") as path:
            return FileResponse(path)

    with resources.as_file(STATIC) as static_dir:
        app.mount("/static", StaticFiles(directory=Path(static_dir)), name="static")
    app.include_router(api)
    app.include_router(socket_router)
    _concrete_paths_first(app)
    return app


METHODS = {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"}


def _concrete_paths_first(app: FastAPI) -> None:
    """Resolve paths as OpenAPI does: a concrete path (``/api/studies/conditions``) before a template that also
    matches it (``/api/studies/{study_id}``). Starlette tries routes in order, so a method the concrete path does
    not declare would reach the template's route (a DELETE of the study "conditions": a 404); here such a method
    meets a route of the concrete path first that answers 405 (with its own ``Allow``, see ``http_error``)."""
    paths = app.openapi()["paths"]
    templates = [compile_path(t)[0] for t in paths if "{" in t]
    first = []
    for path, operations in paths.items():
        if "{" in path or not any(t.fullmatch(path) for t in templates):
            continue
        other = METHODS - {m.upper() for m in operations} - ({"HEAD"} if "get" in operations else set())

        async def not_allowed() -> None:
            raise StarletteHTTPException(405)

        app.add_api_route(path, not_allowed, methods=sorted(other), include_in_schema=False)
        first.append(app.router.routes.pop())
    app.router.routes[:0] = first
