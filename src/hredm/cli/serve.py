"""``hredm serve``: the service and its browser console."""

from __future__ import annotations

from pathlib import Path

import typer

from hredm.cli._errors import reports_errors
from hredm.errors import ConfigError


@reports_errors
def serve(
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind; loopback unless you mean otherwise."),
    port: int = typer.Option(8765, "--port", help="TCP port."),
    db: Path = typer.Option(Path("hredm.db"), "--db", help="The SQLite memory file (created if missing)."),
    catalog: str = typer.Option("simulation", "--behaviors", help="Behavior catalog of new sessions."),
    prior: Path | None = typer.Option(
        None, "--prior", help="Population prior (hredm policy prior) for new users of the personalised learner."
    ),
    robot: str | None = typer.Option(
        None, "--robot", help="Zenoh endpoint of a robot (hredm robot serve); default: the house inside the service."
    ),
    robot_prefix: str = typer.Option("", "--robot-prefix", help="The robot's key prefix on the bus."),
) -> None:
    """Run the HREDM service: REST API, a WebSocket per session, and the console at http://HOST:PORT/.

    The API token is HREDM_API_TOKEN, or one made on first start and printed once (its hash is kept beside the
    database).
    """
    import uvicorn

    from hredm.service.app import create_app
    from hredm.service.settings import Settings

    if not 1 <= port <= 65535:
        raise ConfigError(f"--port must be 1 to 65535, got {port}")
    settings = Settings(
        host=host, port=port, db=db, catalog=catalog, prior=prior, robot_connect=robot, robot_prefix=robot_prefix
    )
    app = create_app(settings)
    url = f"http://{host}:{port}/"
    if app.state.new_token:
        typer.echo(f"API token (shown once, keep it): {app.state.new_token}", err=True)
        typer.echo(f"console: {url}#token={app.state.new_token}", err=True)
    else:
        typer.echo(f"console: {url} (token: HREDM_API_TOKEN or the one printed on first start)", err=True)
    uvicorn.run(app, host=host, port=port, log_level="warning", ws_max_size=settings.max_frame_bytes + 1024)
