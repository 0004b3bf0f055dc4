"""Load and validate behavior catalog files (YAML)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from hredm.errors import ConfigError, DataFileError

_ID_PATTERN = re.compile(r"^[a-z][a-z0-9_]*$")
_SUFFIXES = (".yaml", ".yml", ".json")


@dataclass(frozen=True)
class Behavior:
    """One action the robot can propose.

    Attributes:
        id: Stable identifier used in Q-tables, logs and the API (``"drinking_water"``).
        name: Display name (``"Drinking water"``).
        proposal: The sentence the robot speaks to propose it (``"Would you like some water?"``).
        execution: How the execution layer carries it out (a list of skills); ``None`` until one is given.
    """

    id: str
    name: str
    proposal: str
    execution: Any = None


@dataclass(frozen=True)
class Catalog:
    """An ordered set of behaviors: the action space, index ``i`` is action ``a_{i+1}`` of Table 5."""

    name: str
    behaviors: tuple[Behavior, ...]
    description: str = ""
    source: str = ""
    path: Path | None = field(default=None, compare=False)

    @property
    def ids(self) -> tuple[str, ...]:
        """The behavior ids in action order."""
        return tuple(b.id for b in self.behaviors)

    def __len__(self) -> int:
        return len(self.behaviors)

    def index(self, behavior_id: str) -> int:
        """The action index of a behavior id.

        Raises:
            ConfigError: If the catalog has no behavior with that id.
        """
        try:
            return self.ids.index(behavior_id)
        except ValueError:
            raise ConfigError(
                f"catalog {self.name!r} has no behavior {behavior_id!r}; expected one of {', '.join(self.ids)}"
            ) from None

    def behavior(self, behavior_id: str) -> Behavior:
        """The behavior with that id (see :meth:`index`)."""
        return self.behaviors[self.index(behavior_id)]


def available_catalogs() -> list[str]:
    """Names of the catalogs shipped with the package."""
    root = resources.files("hredm.catalogs")
    return sorted(p.name.rsplit(".", 1)[0] for p in root.iterdir() if p.name.endswith(".yaml"))


def load_catalog(name_or_path: str | Path) -> Catalog:
    """Load a shipped catalog by name (``"simulation"``) or a catalog file by path.

    Raises:
        ConfigError: If the name is neither a shipped catalog nor an existing file.
        DataFileError: If the file is malformed; the message names the file and the field.
    """
    text = str(name_or_path)
    if text in available_catalogs():
        resource = resources.files("hredm.catalogs") / f"{text}.yaml"
        with resources.as_file(resource) as path:
            return _parse(path, path.read_text(encoding="utf-8"))
    path = Path(text)
    if path.suffix.lower() in _SUFFIXES or path.exists():
        if not path.is_file():
            raise DataFileError(path, "catalog file not found")
        try:
            raw = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise DataFileError(path, f"cannot read catalog: {exc}") from exc
        return _parse(path, raw)
    raise ConfigError(f"unknown catalog {text!r}; expected one of {', '.join(available_catalogs())} or a .yaml file")


def _parse(path: Path, raw: str) -> Catalog:
    try:
        data = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise DataFileError(path, f"not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise DataFileError(path, "expected a mapping with 'name' and 'behaviors'")
    name = _string(path, data, "name")
    if not _ID_PATTERN.match(name):
        raise DataFileError(path, f"field 'name': expected lower_snake_case, got {name!r}")
    items = data.get("behaviors")
    if not isinstance(items, list) or len(items) < 2:
        raise DataFileError(path, "field 'behaviors': expected a list of at least 2 behaviors")
    behaviors = tuple(_behavior(path, i, item) for i, item in enumerate(items))
    seen: set[str] = set()
    for i, behavior in enumerate(behaviors):
        if behavior.id in seen:
            raise DataFileError(path, f"field 'behaviors[{i}].id': duplicate id {behavior.id!r}")
        seen.add(behavior.id)
    return Catalog(
        name=name,
        behaviors=behaviors,
        description=str(data.get("description") or ""),
        source=str(data.get("source") or ""),
        path=path,
    )


def _behavior(path: Path, index: int, item: object) -> Behavior:
    where = f"behaviors[{index}]"
    if not isinstance(item, dict):
        raise DataFileError(path, f"field '{where}': expected a mapping with id, name and proposal")
    behavior_id = _string(path, item, "id", where)
    if not _ID_PATTERN.match(behavior_id):
        raise DataFileError(path, f"field '{where}.id': expected lower_snake_case, got {behavior_id!r}")
    return Behavior(
        id=behavior_id,
        name=_string(path, item, "name", where),
        proposal=_string(path, item, "proposal", where),
        execution=item.get("execution"),
    )


def _string(path: Path, data: dict[str, Any], key: str, where: str = "") -> str:
    value = data.get(key)
    field_name = f"{where}.{key}" if where else key
    if not isinstance(value, str) or not value.strip():
        raise DataFileError(path, f"field '{field_name}': expected a non-empty string, got {value!r}")
    return value.strip()
