"""Export a trained checkpoint to a single-file ONNX model that carries its own metadata."""

from __future__ import annotations

import contextlib
import json
import logging
import tempfile
import warnings
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from hredm.files import atomic_write_bytes
from hredm.recognition.calibration import Calibration
from hredm.recognition.data import CLASS_NAMES
from hredm.recognition.metadata import METADATA_KEY, MODEL_FORMAT, MODEL_VERSION, read_metadata

__all__ = ["METADATA_KEY", "export_onnx", "model_metadata", "read_metadata"]
from hredm.recognition.train import load_checkpoint, model_from_checkpoint, native_bf16, predict_logits

OPSET = 18


class _WithSoftmax(nn.Module):
    """The network followed by a softmax at a temperature: the ONNX model outputs (calibrated) probabilities over
    the five emotions."""

    def __init__(self, network: nn.Module, temperature: float = 1.0) -> None:
        super().__init__()
        self.network = network
        self.temperature = temperature

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.network(x) / self.temperature, dim=1)


@contextlib.contextmanager
def _quiet_exporter() -> Iterator[None]:
    """The dynamo exporter logs warnings about torchvision operators this network does not use."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def model_metadata(state: dict[str, Any], calibration: Calibration | None = None) -> dict[str, Any]:
    """What the exported model says about itself (class names, input, preprocessing, data, metrics, calibration)."""
    config = state["config"]
    history = state.get("history", [])
    # best.pt is chosen among the epochs at the model's own input size (see train.py); older runs had one size.
    full = [h for h in history if h.get("size", config["preprocessing"]["size"]) == config["preprocessing"]["size"]]
    best = (
        max(full or history, key=lambda h: max(h["val_accuracy"], _or_zero(h.get("val_accuracy_ema"))))
        if history
        else {}
    )
    if "epoch" in state:  # a checkpoint that names the epoch its weights are from (another than the best one)
        best = next((h for h in history if h.get("epoch") == state["epoch"]), {"epoch": state["epoch"]})
    return {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        "class_names": list(CLASS_NAMES),
        "architecture": config["model"],
        "input": {
            "name": "input",
            "layout": "NCHW",
            "dtype": "float32",
            "channels": config["preprocessing"]["channels"],
            "size": config["preprocessing"]["size"],
        },
        "output": {
            "name": "probabilities",
            "meaning": "softmax over class_names" + (" at the calibrated temperature" if calibration else ""),
        },
        "preprocessing": {
            **config["preprocessing"],
            "color": "grayscale (ITU-R 601 luma), replicated to channels",
            "resize": "bilinear to size x size",
            "scale": "(x / 255 - mean) / std",
        },
        "training_data": {
            "source": state.get("data", ""),
            "class_counts": state.get("train_counts", {}),
            "skipped": state.get("train_skipped", {}),
        },
        "recipe": config,
        "epochs_trained": len(history),
        "best_epoch": best.get("epoch"),
        "weights": state.get("weights", "raw"),
        "validation": state.get("val_report", {}),
        "calibration": calibration.to_dict() if calibration else None,
        "exported": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def checkpoint_logits(checkpoint: str | Path, images: np.ndarray, flip: bool = False) -> np.ndarray:
    """The checkpoint's logits for uint8 ``N×S×S`` crops, preprocessed as at inference."""
    state = load_checkpoint(checkpoint)
    network, config = model_from_checkpoint(state)
    # The precision of inference is this machine's choice, not the recipe's (bf16 is slow without native support).
    return predict_logits(network, images, config.preprocessing, config.bf16 and native_bf16(), flip=flip)


def _or_zero(value: float | None) -> float:
    return 0.0 if value is None or value != value else float(value)  # missing, or NaN (no average was kept)


def export_onnx(
    checkpoint: str | Path, out: str | Path, calibration: Calibration | None = None, prior_shift: float = 0.0
) -> Path:
    """Write ``out`` (one ``.onnx`` file, weights inside) from a training checkpoint; with ``calibration``, its
    temperature is part of the graph and its findings are in the metadata; ``prior_shift`` is the class-prior knob
    the recogniser applies by default (metadata ``prior_shift``; see ``recognizer.PRIOR_GAP``).

    Raises:
        DataFileError: If the checkpoint is missing, corrupt or of another class list.
    """
    import onnx

    state = load_checkpoint(checkpoint)
    network, config = model_from_checkpoint(state)
    model = _WithSoftmax(network, calibration.temperature if calibration else 1.0).eval()
    prep = config.preprocessing
    example = torch.zeros(2, prep.channels, prep.size, prep.size)
    with tempfile.TemporaryDirectory() as tmp, _quiet_exporter():
        path = Path(tmp) / "model.onnx"
        torch.onnx.export(
            model,
            (example,),
            str(path),
            input_names=["input"],
            output_names=["probabilities"],
            dynamic_shapes={"x": {0: torch.export.Dim("batch", min=1, max=4096)}},
            opset_version=OPSET,
            dynamo=True,
            external_data=False,
            verbose=False,
        )
        proto = onnx.load(str(path))
    metadata = proto.metadata_props.add()
    metadata.key = METADATA_KEY
    metadata.value = json.dumps(model_metadata(state, calibration) | {"prior_shift": float(prior_shift)})
    proto.doc_string = f"hredm emotion recogniser ({config.model}), classes {', '.join(CLASS_NAMES)}"
    return atomic_write_bytes(out, proto.SerializeToString())
