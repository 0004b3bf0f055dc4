"""The exceptions hredm raises.

Map of the tree::

    HredmError                 base: every error a user can cause
    ├── ConfigError            an argument or setting out of range, an unknown name
    ├── DataFileError          a data file (catalog, Q-table, map...) that is missing, corrupt or inconsistent
    └── OutputExistsError      an output folder that already holds files

The CLI prints ``error: <message>`` for any of them and exits non-zero.
"""

from __future__ import annotations

from pathlib import Path


class HredmError(Exception):
    """Base class of every error hredm reports to its user."""


class ConfigError(HredmError):
    """An argument, preset or setting is unknown or out of range."""


class DataFileError(HredmError):
    """A data file is missing, unreadable, malformed or inconsistent.

    Args:
        path: The offending file.
        problem: What is wrong, naming the field and what was expected.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class OutputExistsError(HredmError):
    """An output folder exists and is not empty (pass ``force`` to replace it)."""
