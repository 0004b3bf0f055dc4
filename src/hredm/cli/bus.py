"""``hredm bus``: the Zenoh router that robots and service replicas connect to as clients."""

from __future__ import annotations

import signal
import threading

import typer

from hredm.cli._errors import reports_errors
from hredm.execution.bus.directory import RobotDirectory
from hredm.execution.bus.session import DEFAULT_ENDPOINT, BusConfig, open_session

app = typer.Typer(help="The robots' Zenoh network.", no_args_is_help=True)


@app.command("router")
@reports_errors
def router(
    listen: list[str] = typer.Option([DEFAULT_ENDPOINT], "--listen", help="Endpoint(s) to listen on."),
    connect: list[str] = typer.Option([], "--connect", help="Other routers to join (a router network)."),
    tls_certificate: str | None = typer.Option(None, "--tls-certificate", help="Certificate (PEM) for tls/ endpoints."),
    tls_key: str | None = typer.Option(None, "--tls-key", help="Its private key (PEM)."),
    users_file: str | None = typer.Option(
        None, "--users-file", help="Accepted credentials, one user:password per line: others are refused."
    ),
) -> None:
    """Run a Zenoh router until stopped (Ctrl-C or SIGTERM), printing robots as they come and go.

    Example: hredm bus router --listen tcp/127.0.0.1:7447
    Beyond loopback: --listen tls/HOST:7447 --tls-certificate cert.pem --tls-key key.pem --users-file users.txt
    """
    config = BusConfig(
        listen=tuple(listen),
        connect=tuple(connect),
        mode="router",
        tls_certificate=tls_certificate,
        tls_key=tls_key,
        users_file=users_file,
    )
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with open_session(config) as session:
        directory = RobotDirectory(
            session, lambda name, online: typer.echo(f"robot {name} {'online' if online else 'offline'}", err=True)
        )
        typer.echo(f"router listening on {', '.join(listen)}; stop with Ctrl-C", err=True)
        stop.wait()
        directory.close()
    typer.echo("router stopped", err=True)
