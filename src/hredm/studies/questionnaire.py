"""A study's questionnaire: a YAML file of items (a point scale with anchors, or free text), and the validation of
one participant's answers against it.

Format (``questionnaires/default.yaml`` is the shipped one)::

    name: my-study
    version: 1
    items:
      - {id: satisfaction, text: "…", scale: [1, 5], anchors: [very dissatisfied, very satisfied]}
      - {id: comment, text: "…", free_text: 2000, required: false}

An item has either ``scale`` (two integers, lowest and highest point) or ``free_text`` (its longest length);
``required`` (default true) and ``group`` (a subscale, such as Godspeed's likeability) are optional.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from hredm.errors import ConfigError, DataFileError

ITEM_ID = re.compile(r"[a-z][a-z0-9_]{0,39}")


@dataclass(frozen=True)
class Item:
    id: str
    text: str
    scale: tuple[int, int] | None = None
    anchors: tuple[str, str] | None = None
    free_text: int | None = None
    required: bool = True
    group: str | None = None


@dataclass(frozen=True)
class Questionnaire:
    name: str
    version: int
    items: tuple[Item, ...]

    def item(self, item_id: str) -> Item:
        for item in self.items:
            if item.id == item_id:
                return item
        raise ConfigError(f"unknown item {item_id[:40]!r}; the questionnaire has {', '.join(i.id for i in self.items)}")

    def validate(self, answers: dict[str, Any]) -> dict[str, int | str]:
        """One participant's answers, checked: every required item answered, scale answers whole numbers in their
        range, texts within their length, no item the questionnaire does not have.

        Raises:
            ConfigError: Naming the first item that is wrong and why (nothing is kept of a wrong answer sheet).
        """
        if not isinstance(answers, dict):
            raise ConfigError("answers must be an object of item id to answer")
        for key in answers:
            self.item(str(key))
        clean: dict[str, int | str] = {}
        for item in self.items:
            value = answers.get(item.id)
            if value is None or (isinstance(value, str) and not value.strip() and item.free_text is not None):
                if item.required:
                    raise ConfigError(f"item {item.id!r} is not answered")
                continue
            if item.scale is not None:
                low, high = item.scale
                if isinstance(value, float) and value.is_integer():  # JSON's 3.0 is the whole number 3
                    value = int(value)
                if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                    shown = repr(value)[:40]
                    raise ConfigError(f"item {item.id!r}: expected a whole number from {low} to {high}, got {shown}")
                clean[item.id] = value
            else:
                assert item.free_text is not None
                if not isinstance(value, str):
                    raise ConfigError(f"item {item.id!r}: expected a text, got {type(value).__name__}")
                if len(value) > item.free_text:
                    raise ConfigError(f"item {item.id!r}: expected a text of at most {item.free_text} characters")
                if any((ord(c) < 32 and c not in "\n\t") or ord(c) == 127 for c in value):
                    raise ConfigError(f"item {item.id!r}: the text must not contain control characters")
                clean[item.id] = value.strip()
        return clean

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "version": self.version,
            "items": [{k: v for k, v in vars(i).items() if v is not None} for i in self.items],
        }


DEFAULT_QUESTIONNAIRE = "hredm-default"
"""The shipped questionnaire's name."""


def load_questionnaires(paths: list[Path]) -> dict[str, Questionnaire]:
    """The shipped questionnaire and those of ``paths``, by name.

    Raises:
        DataFileError: If a file is not a questionnaire, or two have one name.
    """
    found = {DEFAULT_QUESTIONNAIRE: default_questionnaire()}
    for path in paths:
        questionnaire = load_questionnaire(path)
        if questionnaire.name in found:
            raise DataFileError(path, f"a questionnaire named {questionnaire.name!r} is known already; rename it")
        found[questionnaire.name] = questionnaire
    return found


def default_questionnaire() -> Questionnaire:
    """The shipped one: the paper's satisfaction item, Godspeed's likeability and perceived intelligence, a
    comment."""
    with resources.as_file(resources.files("hredm.studies") / "questionnaires" / "default.yaml") as path:
        return load_questionnaire(path)


def load_questionnaire(path: str | Path) -> Questionnaire:
    """Read and check a questionnaire file.

    Raises:
        DataFileError: If the file is missing, not YAML, or an item is malformed (naming the item and field).
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(path, "questionnaire file not found")
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise DataFileError(path, f"not a YAML file: {exc}") from exc
    return parse_questionnaire(raw, path)


MAX_ITEMS = 100  # as many as an answer sheet of the API may hold
MAX_TEXT = 500


def _text(value: Any, longest: int, empty: bool = False) -> bool:
    """A text of at most ``longest`` characters (not blank unless ``empty``), with no control or format character
    (bidi overrides and zero-width ones would let an item read otherwise than it is stored)."""
    return (
        isinstance(value, str)
        and (empty or bool(value.strip()))
        and len(value) <= longest
        and not any(ord(c) < 32 or ord(c) == 127 or unicodedata.category(c) == "Cf" for c in value)
    )


def parse_questionnaire(raw: Any, source: str | Path = "<questionnaire>") -> Questionnaire:
    """A questionnaire from its parsed YAML (or JSON) document.

    Raises:
        DataFileError: As :func:`load_questionnaire`.
    """
    if not isinstance(raw, dict) or not isinstance(raw.get("items"), list) or not raw["items"]:
        raise DataFileError(source, "expected a mapping with a non-empty list 'items'")
    unknown = set(raw) - {"name", "version", "items"}
    if unknown:
        raise DataFileError(source, f"unknown field(s) {', '.join(sorted(map(str, unknown)))[:80]}")
    if len(raw["items"]) > MAX_ITEMS:
        raise DataFileError(source, f"at most {MAX_ITEMS} items, got {len(raw['items'])}")
    name, version = raw.get("name"), raw.get("version", 1)
    if not _text(name, 80):
        raise DataFileError(source, "'name' must be a text of 1 to 80 characters without control characters")
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= 1_000_000:
        raise DataFileError(source, "'version' must be a whole number from 1 to 1000000")
    items, seen = [], set()
    for n, entry in enumerate(raw["items"]):
        where = f"item {n + 1}"
        if not isinstance(entry, dict):
            raise DataFileError(source, f"{where}: expected a mapping")
        unknown = set(entry) - {"id", "text", "scale", "anchors", "free_text", "required", "group"}
        if unknown:
            raise DataFileError(source, f"{where}: unknown field(s) {', '.join(sorted(map(str, unknown)))}")
        item_id, text = entry.get("id"), entry.get("text")
        if not isinstance(item_id, str) or not ITEM_ID.fullmatch(item_id):
            raise DataFileError(source, f"{where}: 'id' must be lower-case letters, digits or _, got {item_id!r}")
        where = f"item {item_id!r}"
        if item_id in seen:
            raise DataFileError(source, f"{where}: the id is used twice")
        seen.add(item_id)
        if not _text(text, MAX_TEXT):
            raise DataFileError(
                source, f"{where}: 'text' must be a text of 1 to {MAX_TEXT} characters without control characters"
            )
        scale, free = entry.get("scale"), entry.get("free_text")
        if (scale is None) == (free is None):
            raise DataFileError(source, f"{where}: give exactly one of 'scale' and 'free_text'")
        if scale is not None and not (
            isinstance(scale, list)
            and len(scale) == 2
            and all(type(v) is int and -100 <= v <= 100 for v in scale)
            and scale[0] < scale[1]
        ):
            raise DataFileError(
                source,
                f"{where}: 'scale' must be [lowest, highest], two whole numbers from -100 to 100, got "
                f"{str(scale)[:40]}",
            )
        if free is not None and (type(free) is not int or not 1 <= free <= 10_000):
            raise DataFileError(source, f"{where}: 'free_text' must be a length from 1 to 10000, got {free!r}")
        anchors = entry.get("anchors")
        if anchors is not None and not (
            isinstance(anchors, list) and len(anchors) == 2 and all(_text(a, 80, empty=True) for a in anchors)
        ):
            raise DataFileError(source, f"{where}: 'anchors' must be two texts of at most 80 characters")
        required = entry.get("required", True)
        if not isinstance(required, bool):
            raise DataFileError(source, f"{where}: 'required' must be true or false")
        group = entry.get("group")
        if group is not None and (not isinstance(group, str) or not ITEM_ID.fullmatch(group)):
            raise DataFileError(source, f"{where}: 'group' must be lower-case letters, digits or _")
        items.append(
            Item(
                item_id,
                str(text).strip(),  # a text: _text checked it
                tuple(scale) if scale else None,
                tuple(anchors) if anchors else None,
                free,
                required,
                group,
            )
        )
    return Questionnaire(str(name).strip(), version, tuple(items))
