"""What an exported emotion model says about itself: its ``hredm`` metadata entry, read and checked.

Apart from training and export (no torch here): the recogniser reads it with onnxruntime alone, and training's
warm start and ``--init`` check read it too, without the exporter and the trainer importing each other.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hredm.errors import DataFileError
from hredm.recognition.data import CLASS_NAMES

MODEL_FORMAT = "hredm.emotion-model"
MODEL_VERSION = 1
METADATA_KEY = "hredm"


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata embedded in an exported model.

    Raises:
        DataFileError: If the file is not an ONNX model exported by hredm.
    """
    import onnx

    path = Path(path)
    try:
        proto = onnx.load(str(path), load_external_data=False)
    except Exception as exc:  # onnx raises DecodeError and others for a corrupt file
        raise DataFileError(path, f"not a readable ONNX model ({type(exc).__name__})") from None
    return parse_metadata(path, {p.key: p.value for p in proto.metadata_props})


def parse_metadata(path: str | Path, props: dict[str, str]) -> dict[str, Any]:
    """Validate the ``hredm`` metadata entry of a model's properties."""
    try:
        metadata = json.loads(props[METADATA_KEY])
    except (KeyError, json.JSONDecodeError):
        raise DataFileError(path, "ONNX model has no hredm metadata; export it with 'hredm emotion export'") from None
    if metadata.get("format") != MODEL_FORMAT or metadata.get("version") != MODEL_VERSION:
        raise DataFileError(path, f"not an {MODEL_FORMAT} version {MODEL_VERSION} model")
    if tuple(metadata.get("class_names", ())) != CLASS_NAMES:
        raise DataFileError(path, f"model classes {metadata.get('class_names')} differ from {list(CLASS_NAMES)}")
    return metadata
