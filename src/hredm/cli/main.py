"""The ``hredm`` command: a thin shell over the library, one module per command group."""

from __future__ import annotations

import typer

from hredm import __version__
from hredm.cli import bus, demo, emotion, fleet, policy, robot, serve, sim, study, voice, watch

app = typer.Typer(
    name="hredm",
    help="A service robot that empathises: see a user's emotion, propose a behavior, ask, act, learn.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(policy.app, name="policy")
app.add_typer(emotion.app, name="emotion")
app.add_typer(sim.app, name="sim")
app.add_typer(robot.app, name="robot")
app.add_typer(bus.app, name="bus")
app.command("demo")(demo.demo)
app.command("watch")(watch.watch)
app.command("serve")(serve.serve)
app.add_typer(study.app, name="study")
app.add_typer(voice.app, name="voice")
app.command("fleet")(fleet.fleet)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"hredm {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """hredm: Human-Robot Empathy Decision-Making (IEEE Access 2024), reproduced and extended."""


def run() -> None:
    """Console-script entry point."""
    app(prog_name="hredm")
