"""Turn library errors into the CLI's one-line ``error: …`` and a non-zero exit."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import ParamSpec, TypeVar

import typer

from hredm.errors import HredmError

P = ParamSpec("P")
R = TypeVar("R")

EXIT_ERROR = 1


def reports_errors(command: Callable[P, R]) -> Callable[P, R]:
    """Wrap a command so that an :class:`HredmError` prints ``error: message`` to stderr and exits 1."""

    @functools.wraps(command)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return command(*args, **kwargs)
        except HredmError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(EXIT_ERROR) from None

    return wrapper
