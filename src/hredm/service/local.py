"""The service in this process, on a loopback port: for the simulated volunteers of ``hredm study simulate``
(the studies package talks to it over HTTP like a console; it does not import the service)."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from hredm.errors import HredmError


@contextlib.contextmanager
def local_service(
    db: Path, token: str, speedup: float = 1000.0, prior: Path | None = None, questionnaires: list[Path] | None = None
) -> Iterator[str]:
    """The service on ``127.0.0.1`` at a free port, its memory in ``db`` (new ``bayes`` models start from
    ``prior``; studies may name the ``questionnaires``); yields its base URL."""
    import uvicorn
    from pydantic import SecretStr

    from hredm.memory.pgcluster import free_port
    from hredm.service.app import create_app
    from hredm.service.settings import Settings

    port = free_port()
    settings = Settings(
        db=db,
        api_token=SecretStr(token),
        host="127.0.0.1",
        port=port,
        speedup=speedup,
        max_sessions=4,
        prior=prior,
        questionnaires=questionnaires or [],
    )
    server = uvicorn.Server(
        uvicorn.Config(create_app(settings), host="127.0.0.1", port=port, log_level="warning", access_log=False)
    )
    thread = threading.Thread(target=server.run, name="study-service", daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise HredmError("the local service did not start")
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(30)
