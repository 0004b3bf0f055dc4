"""``hredm fleet``: PostgreSQL, a Zenoh router, service replicas and simulated robots on this machine."""

from __future__ import annotations

import signal
import threading

import typer

from hredm.cli._errors import reports_errors


@reports_errors
def fleet(
    replicas: int = typer.Option(2, "--replicas", help="Service processes sharing the memory."),
    robots: int = typer.Option(3, "--robots", help="Simulated robots behind the router."),
    port: int = typer.Option(8765, "--port", help="Port of the first replica (the next ones follow)."),
    speedup: float = typer.Option(4.0, "--speedup", help="Simulated seconds per real second for the robots."),
    check: bool = typer.Option(False, "--check", help="Start everything, print where it is, and stop again."),
    camera: str | None = typer.Option(
        None,
        "--camera",
        help="Every robot publishes this video, image or folder as its own camera; sessions may take it "
        "(the console's 'camera on the robot').",
    ),
) -> None:
    """Run a fleet until Ctrl-C: a temporary PostgreSQL cluster, one Zenoh router, service replicas on
    127.0.0.1:PORT, PORT+1, … and robots robot1, robot2, …; prints the consoles' URLs and the shared token.

    Needs Debian's postgresql package (the cluster lives in a temporary folder and goes with the fleet).
    """
    from hredm.fleet import run_fleet

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # a closed terminal stops it cleanly too
        signal.signal(sig, lambda *_: stop.set())
    typer.echo("starting PostgreSQL, the router, the replicas and the robots…", err=True)
    if camera is not None:
        from hredm.perception.sources import open_source

        open_source(camera).close()  # a missing or unreadable source is an error now, not in every robot
    with run_fleet(replicas, robots, port, speedup, camera=camera) as running:
        typer.echo(f"memory: {running.database} (temporary)")
        if camera is not None:
            typer.echo(f"robots' camera: {camera} on camera/image_raw/compressed")
        typer.echo(f"router: {running.router}; robots: {', '.join(running.robots)}")
        for url in running.services:
            typer.echo(f"console: {url}/#token={running.token}")
        if not check:
            typer.echo("stop with Ctrl-C", err=True)
            stop.wait()
    typer.echo("fleet stopped", err=True)
