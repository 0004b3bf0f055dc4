"""Q-table files: one versioned JSON format that services load, and a CSV laid out as Fig. 9.

JSON format (``format: hredm.qtable``, ``version: 1``)::

    {
      "format": "hredm.qtable", "version": 1,
      "catalog": "simulation",
      "emotions": ["anger", "happiness", "neutral", "sadness", "surprise"],
      "behaviors": ["eating", ...],
      "values": [[...one row per emotion, one column per behavior...]],
      "hyperparameters": {...}, "seed": 0, "user_model": {...}, "created": "2026-12-13T18:00:00+00:00"
    }
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from hredm.catalogs import Catalog
from hredm.emotions import EMOTIONS, Emotion
from hredm.errors import DataFileError
from hredm.files import atomic_write_text

FORMAT = "hredm.qtable"
VERSION = 1


@dataclass
class QTable:
    """Q-values ``values[emotion, behavior]`` of one catalog, with how they were obtained."""

    catalog: str
    behaviors: tuple[str, ...]
    values: np.ndarray
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    user_model: dict[str, Any] | None = None
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))

    @classmethod
    def from_array(cls, catalog: Catalog, values: np.ndarray, **provenance: Any) -> QTable:
        """Wrap an agent's array for a catalog."""
        return cls(catalog=catalog.name, behaviors=catalog.ids, values=np.array(values, dtype=float), **provenance)

    def best_behavior(self, emotion: Emotion) -> str:
        """The greedy behavior id for ``emotion``."""
        return self.behaviors[int(np.argmax(self.values[Emotion(emotion)]))]

    def best_behaviors(self) -> dict[Emotion, str]:
        """The greedy behavior id per emotion."""
        return {e: self.best_behavior(e) for e in EMOTIONS}

    def value(self, emotion: Emotion, behavior_id: str) -> float:
        """``Q(emotion, behavior)``."""
        return float(self.values[Emotion(emotion), self.behaviors.index(behavior_id)])

    def check_catalog(self, catalog: Catalog, path: str | Path = "<q-table>") -> None:
        """Raise :class:`DataFileError` unless this table was made for ``catalog``'s behaviors."""
        if self.catalog != catalog.name or self.behaviors != catalog.ids:
            raise DataFileError(
                path,
                f"Q-table is for catalog {self.catalog!r} with behaviors {list(self.behaviors)}, "
                f"not catalog {catalog.name!r} with {list(catalog.ids)}",
            )

    def to_json(self) -> str:
        """The JSON document (see the module docstring)."""
        document = {
            "format": FORMAT,
            "version": VERSION,
            "catalog": self.catalog,
            "emotions": [e.label for e in EMOTIONS],
            "behaviors": list(self.behaviors),
            "values": self.values.tolist(),
            "hyperparameters": self.hyperparameters,
            "seed": self.seed,
            "user_model": self.user_model,
            "created": self.created,
        }
        return json.dumps(document, indent=2) + "\n"

    def to_csv(self) -> str:
        """CSV laid out as Fig. 9: one row per behavior, one column per emotion."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["behavior", *(e.label for e in EMOTIONS)])
        for column, behavior_id in enumerate(self.behaviors):
            writer.writerow([behavior_id, *(f"{v:.6f}" for v in self.values[:, column])])
        return out.getvalue()

    def save(self, path: str | Path) -> Path:
        """Write the JSON file atomically."""
        return atomic_write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path, catalog: Catalog | None = None) -> QTable:
        """Read and validate a Q-table JSON file; with ``catalog``, also check it belongs to it.

        Raises:
            DataFileError: If the file is missing, not JSON, of another format or version, inconsistent, or
                (with ``catalog``) made for other behaviors.
        """
        path = Path(path)
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise DataFileError(path, "Q-table file not found") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise DataFileError(path, f"not a readable Q-table JSON file ({exc})") from exc
        table = cls._from_document(path, document)
        if catalog is not None:
            table.check_catalog(catalog, path)
        return table

    @classmethod
    def from_json(cls, text: str, source: str | Path = "<q-table>") -> QTable:
        """Parse and validate the JSON text of a Q-table (as :meth:`to_json` writes it).

        Raises:
            DataFileError: Naming ``source`` when the text is not a valid Q-table.
        """
        try:
            document = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DataFileError(source, f"not a readable Q-table JSON document ({exc})") from exc
        return cls._from_document(Path(source), document)

    @classmethod
    def _from_document(cls, path: Path, document: Any) -> QTable:
        if not isinstance(document, dict) or document.get("format") != FORMAT:
            raise DataFileError(path, f"field 'format': expected {FORMAT!r}")
        if document.get("version") != VERSION:
            raise DataFileError(path, f"field 'version': expected {VERSION}, got {document.get('version')!r}")
        emotions = [e.label for e in EMOTIONS]
        if document.get("emotions") != emotions:
            raise DataFileError(path, f"field 'emotions': expected {emotions}")
        behaviors = document.get("behaviors")
        if not isinstance(behaviors, list) or len(behaviors) < 2 or not all(isinstance(b, str) for b in behaviors):
            raise DataFileError(path, "field 'behaviors': expected a list of at least 2 behavior ids")
        catalog = document.get("catalog")
        if not isinstance(catalog, str) or not catalog:
            raise DataFileError(path, "field 'catalog': expected a catalog name")
        try:
            values = np.array(document.get("values"), dtype=float)
        except (TypeError, ValueError):
            raise DataFileError(path, "field 'values': expected a table of numbers") from None
        if values.shape != (len(emotions), len(behaviors)):
            raise DataFileError(
                path, f"field 'values': expected shape {len(emotions)}x{len(behaviors)}, got {values.shape}"
            )
        if not np.isfinite(values).all():
            raise DataFileError(path, "field 'values': every value must be a finite number")
        return cls(
            catalog=catalog,
            behaviors=tuple(behaviors),
            values=values,
            hyperparameters=dict(document.get("hyperparameters") or {}),
            seed=document.get("seed"),
            user_model=document.get("user_model"),
            created=str(document.get("created", "")),
        )
