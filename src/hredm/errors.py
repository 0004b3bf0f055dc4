"""The exceptions hredm raises: one tree, each class with the HTTP status the service answers it with.

Map of the tree::

    HredmError                 base: every error a user can cause                                   400
    ├── ConfigError            an argument or setting out of range, an unknown name                 422
    ├── DataFileError          a data file (catalog, Q-table, map...) missing, corrupt, inconsistent 422
    ├── OutputExistsError      an output folder that already holds files                           409
    ├── NotFoundError          a user, session or model that does not exist                         404
    ├── ConflictError          the request contradicts the current state (nothing is being asked)   409
    ├── CapacityError          a limit of the service is reached (sessions, users)                   503
    ├── StorageError           the database cannot be read or written (locked, read-only, full)     503
    ├── SourceError            a frame source cannot be opened or stopped delivering frames         422
    ├── BusError               the robot bus cannot be opened, or the robot does not answer          503
    └── PlanningError          the robot finds no path                                               422

The CLI prints ``error: <message>`` for any of them and exits non-zero; the service maps them by ``isinstance``
(a subclass answers with its parent's status unless it sets its own) and sends :meth:`HredmError.public_message`,
which never carries an absolute server path.
"""

from __future__ import annotations

from pathlib import Path


class HredmError(Exception):
    """Base class of every error hredm reports to its user."""

    status = 400

    def public_message(self) -> str:
        """The message for a remote client (no absolute paths of the server)."""
        return str(self)


class ConfigError(HredmError):
    """An argument, preset or setting is unknown or out of range."""

    status = 422


class DataFileError(HredmError):
    """A data file is missing, unreadable, malformed or inconsistent.

    Args:
        path: The offending file.
        problem: What is wrong, naming the field and what was expected.
    """

    status = 422

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")  # as given: a URL keeps its two slashes

    def public_message(self) -> str:
        return f"{self.path.name}: {self.problem}" if self.path.is_absolute() else str(self)


class OutputExistsError(HredmError):
    """An output folder exists and is not empty (pass ``force`` to replace it)."""

    status = 409


class NotFoundError(HredmError):
    """A user, session or model that does not exist."""

    status = 404


class ConflictError(HredmError):
    """The request contradicts the current state (no proposal to answer, a session that has ended)."""

    status = 409


class CapacityError(HredmError):
    """A limit of the service is reached (live sessions, users); try again later."""

    status = 503


class StorageError(HredmError):
    """The memory cannot be read or written: the database is locked by another process, read-only or full.

    Nothing was half-written: the transaction that met the error was rolled back.
    """

    status = 503


class SourceError(HredmError):
    """A frame source cannot be opened or stopped delivering frames."""

    status = 422


class BusError(HredmError):
    """The bus cannot be opened, or the robot does not answer."""

    status = 503


class PlanningError(HredmError):
    """No path: ``reason`` is ``"start blocked"``, ``"goal blocked"``, ``"outside the map"`` or ``"unreachable"``."""

    status = 422

    def __init__(self, reason: str, detail: str) -> None:
        self.reason = reason
        super().__init__(f"{reason}: {detail}")
