"""One way to open an ONNX model on onnxruntime's CPU provider, for every model hredm runs (recogniser, detector)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hredm.errors import DataFileError


def open_session(path: Path, what: str, threads: int = 2, spin: bool = False) -> Any:
    """An ``onnxruntime.InferenceSession`` of ``path`` with ``threads`` intra-op threads.

    ``spin``: let the threads spin-wait between runs (faster for one model alone; two models run in turn take the
    cores from each other, see ``docs/perception.md``).

    Raises:
        DataFileError: If the file is missing (``"<what> not found"``) or not a readable ONNX model.
    """
    import onnxruntime as ort

    if not path.is_file():
        raise DataFileError(path, f"{what} not found")
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.log_severity_level = 3
    options.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin else "0")
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for a corrupt model
        raise DataFileError(path, f"not a readable ONNX model ({type(exc).__name__})") from None
