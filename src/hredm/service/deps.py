"""What the routes depend on: the service's resources (opened in the app's lifespan) and the token check."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status

from hredm.catalogs import Catalog, available_catalogs, load_catalog
from hredm.decision.personal import PopulationPrior
from hredm.errors import NotFoundError
from hredm.execution.house import House
from hredm.memory.store import Memory
from hredm.service.security import FailedAuth, Tickets
from hredm.service.sessions import SessionManager
from hredm.service.settings import Settings, token_matches
from hredm.service.voice_checks import PendingTakes
from hredm.studies.questionnaire import DEFAULT_QUESTIONNAIRE, Questionnaire


@dataclass
class Services:
    """The resources of a running service, opened by its lifespan and closed after it."""

    settings: Settings
    memory: Memory
    house: House
    sessions: SessionManager
    tickets: Tickets
    prior: PopulationPrior | None
    voice_takes: PendingTakes
    """The takes of voice checks under way (in this process's memory only, never in the database)."""
    questionnaires: dict[str, Questionnaire] = field(default_factory=dict)
    """By name: the shipped one and those of ``settings.questionnaires``."""

    def catalog(self, name: str | None = None) -> Catalog:
        """A shipped catalog by name (the API takes no file paths), the service's default without one.

        Raises:
            NotFoundError: If there is no shipped catalog of that name.
        """
        name = name or self.settings.catalog
        if name not in available_catalogs():
            raise NotFoundError(f"no catalog {name!r}; expected one of {', '.join(available_catalogs())}")
        return load_catalog(name)

    def questionnaire(self, name: str | None = None) -> Questionnaire:
        """A questionnaire the service knows by name (the API takes no documents or paths), the shipped one without
        one.

        Raises:
            NotFoundError: If there is none of that name.
        """
        name = name or DEFAULT_QUESTIONNAIRE
        if name not in self.questionnaires:
            raise NotFoundError(f"no questionnaire {name[:40]!r}; expected one of {', '.join(self.questionnaires)}")
        return self.questionnaires[name]


def get_services(request: Request) -> Services:
    services: Services | None = getattr(request.app.state, "services", None)
    if services is None:  # a request before the lifespan started (or after it ended)
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the service is starting or stopping")
    return services


ServicesDep = Annotated[Services, Depends(get_services)]


async def require_token(request: Request) -> None:
    """The bearer token, compared in constant time; failures are slowed, and answered 429 beyond the limit."""
    scheme, _, offered = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() == "bearer" and token_matches(request.app.state.token_digest, offered.strip()):
        return
    failed: FailedAuth = request.app.state.failed_auth
    if await failed.fail(request.client.host if request.client else "unknown"):
        raise HTTPException(
            status.HTTP_429_TOO_MANY_REQUESTS,
            "too many failed authentications; try again later",
            headers={"Retry-After": str(failed.retry_after())},
        )
    raise HTTPException(
        status.HTTP_401_UNAUTHORIZED, "missing or wrong bearer token", headers={"WWW-Authenticate": "Bearer"}
    )
