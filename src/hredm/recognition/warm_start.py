"""A training run that starts from an exported model's weights (``hredm emotion train --init MODEL.onnx``).

A run's checkpoints live in its run folder, which a later session on a fresh machine may not have; the shipped
ONNX model is in git. Its graph holds every weight of the network, but the exporter folded each batch norm into
the convolution before it (``conv(x)·γ/σ + β − γ·μ/σ`` became one convolution with a bias). Unfolding cannot recover
the original split, but any split that computes the same function will do; this one also gives training-mode batch
norm the statistics it will see:

- the convolution keeps the folded weight ``W`` (no bias), its output ``z = W * x``;
- one pass over training images measures each channel's mean ``m`` and variance ``v`` of ``z``;
- the batch norm gets running mean ``m``, running variance ``v``, scale ``√(v + ε)`` and shift ``m + b`` (``b``: the
  folded bias), so ``√(v + ε)·(z − m)/√(v + ε) + m + b = z + b`` exactly in evaluation, and on a training batch
  with those statistics.

The temperature and softmax at the end of the exported graph are not weights and are left out: training
continues on logits.
"""

from __future__ import annotations

from pathlib import Path
from typing import cast

import numpy as np
import torch
from torch import nn

from hredm.errors import DataFileError
from hredm.recognition.network import SEResNet

# The operators of an hredm export of an SE-ResNet (batch norms folded into the convolutions).
EXPORTED_OPS = frozenset(
    {"Conv", "Gemm", "Relu", "ReduceMean", "Sigmoid", "Unsqueeze", "Mul", "Add", "Reshape", "Flatten", "Div", "Softmax"}
)


def _read(path: Path) -> tuple[dict[str, np.ndarray], list[tuple[str, list[str]]], float]:
    """The file's weights, its nodes (operator and inputs) and the temperature its metadata records."""
    import onnx
    from onnx import numpy_helper

    try:
        proto = onnx.load(str(path))
    except Exception as exc:  # onnx raises DecodeError, OSError, ...: all mean "not a model we can read"
        raise DataFileError(path, f"not an ONNX model ({exc})") from None
    from hredm.recognition.metadata import parse_metadata

    calibration = parse_metadata(path, {p.key: p.value for p in proto.metadata_props}).get("calibration") or {}
    arrays = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
    nodes = [(n.op_type, list(n.input)) for n in proto.graph.node]
    return arrays, nodes, float(calibration.get("temperature", 1.0))


def _module_name(weight: str) -> str:
    """``network.stages.0.1.residual.2.0.weight`` → ``stages.0.1.residual.2.0`` (the exporter's wrapper)."""
    return weight.removeprefix("network.").removesuffix(".weight")


def _batch_norm_after(model: SEResNet, conv: str, path: Path) -> str:
    """The batch norm that follows convolution ``conv`` in its ``conv_bn`` pair (``…0`` → ``…1``)."""
    parent, _, index = conv.rpartition(".")
    name = f"{parent}.{int(index) + 1}" if index.isdigit() else conv
    try:
        module = model.get_submodule(name)
    except AttributeError:
        module = None
    if not isinstance(module, nn.BatchNorm2d):
        raise DataFileError(path, f"no batch norm follows {conv} in this architecture: another model's weights")
    return name


@torch.no_grad()
def load_exported_weights(model: SEResNet, path: str | Path, inputs: torch.Tensor, batch: int = 256) -> None:
    """Load an hredm ONNX model's weights into ``model`` (the same architecture), unfolding its batch norms.

    Args:
        inputs: Network inputs (``N×C×S×S``, preprocessed as in training) to measure each channel's statistics.

    Raises:
        DataFileError: The file is not an ONNX model, or not one of this architecture.
    """
    path = Path(path)
    arrays, nodes, temperature = _read(path)
    state = {k: v.clone() for k, v in model.state_dict().items()}
    folded_bias: dict[str, torch.Tensor] = {}  # per batch norm
    convolutions: dict[str, str] = {}  # the convolution before each batch norm
    assigned: set[str] = set()

    def put(key: str, value: np.ndarray) -> None:
        if key not in state:
            raise DataFileError(path, f"holds {key}, which this architecture has not: another model's weights")
        tensor = torch.as_tensor(np.array(value)).to(state[key].dtype)
        if state[key].shape != tensor.shape:
            expected = tuple(state[key].shape)
            raise DataFileError(path, f"{key} has shape {tuple(tensor.shape)}, this architecture's is {expected}")
        state[key] = tensor
        assigned.add(key)

    def stored(name: str) -> np.ndarray:
        if name not in arrays:
            raise DataFileError(path, f"weight {name!r} is not stored in the file: not an hredm export")
        return arrays[name]

    for op, inputs_of in nodes:
        if op not in EXPORTED_OPS:
            raise DataFileError(path, f"has a {op} node, which an hredm export of this network has not")
        if op == "Conv":
            if len(inputs_of) < 2:
                raise DataFileError(path, "has a convolution without weights")
            conv = _module_name(inputs_of[1])
            bn = _batch_norm_after(model, conv, path)
            convolutions[bn] = conv
            put(f"{conv}.weight", stored(inputs_of[1]))
            has_bias = len(inputs_of) > 2 and inputs_of[2]
            bias = stored(inputs_of[2]) if has_bias else np.zeros(state[f"{bn}.bias"].shape)
            folded_bias[bn] = torch.tensor(np.asarray(bias, dtype=np.float32))
            # An identity batch norm plus the folded bias: the exported function exactly, for the statistics pass.
            eps = float(cast(nn.BatchNorm2d, model.get_submodule(bn)).eps)
            for key, value in (("weight", 1.0), ("running_mean", 0.0), ("running_var", 1.0 - eps)):
                put(f"{bn}.{key}", np.full(state[f"{bn}.{key}"].shape, value, dtype=np.float32))
            put(f"{bn}.bias", folded_bias[bn].numpy())
        elif op == "Gemm":
            for name in inputs_of[1:]:
                put(name.removeprefix("network."), stored(name))
    missing = [k for k in state if k not in assigned and not k.endswith("num_batches_tracked")]
    if missing:
        raise DataFileError(path, f"lacks {len(missing)} of this architecture's weights (e.g. {missing[0]})")
    model.load_state_dict(state)
    _measure_batch_norms(model, convolutions, folded_bias, inputs, batch)
    _check_against_runtime(model, path, temperature, inputs[:256])


def _check_against_runtime(
    model: SEResNet, path: Path, temperature: float, inputs: torch.Tensor, tolerance: float = 1e-3
) -> None:
    """The loaded network must compute what onnxruntime computes on the file (any weight read wrong, or a node
    this loader does not know, shows here)."""
    from hredm.onnx_session import open_session

    session = open_session(path, "emotion model", threads=2)
    expected = session.run(None, {session.get_inputs()[0].name: inputs.float().contiguous().numpy()})[0]
    with torch.no_grad():
        got = torch.softmax(model.eval()(inputs.float()) / temperature, 1).numpy()
    worst = float(np.abs(got - expected).max())
    if not worst <= tolerance:
        raise DataFileError(path, f"its weights, loaded, compute another function (probabilities off by {worst:.3g})")


def _measure_batch_norms(
    model: SEResNet,
    convolutions: dict[str, str],
    folded_bias: dict[str, torch.Tensor],
    inputs: torch.Tensor,
    batch: int,
) -> None:
    """Give every batch norm the mean and variance of its convolution's output over ``inputs`` (see the module)."""
    sums: dict[str, list[torch.Tensor]] = {}
    hooks = []
    for name, conv_name in convolutions.items():
        conv = model.get_submodule(conv_name)

        def record(_module: nn.Module, _args: object, z: torch.Tensor, name: str = name) -> None:
            z = z.double()
            moments = [z.sum((0, 2, 3)), (z * z).sum((0, 2, 3)), torch.tensor(z.numel() / z.shape[1])]
            sums[name] = [a + b for a, b in zip(sums[name], moments, strict=True)] if name in sums else moments

        hooks.append(conv.register_forward_hook(record))
    model.eval()
    try:
        for start in range(0, len(inputs), batch):
            model(inputs[start : start + batch].float())
    finally:
        for hook in hooks:
            hook.remove()
    for name, (total, squares, count) in sums.items():
        bn = model.get_submodule(name)
        assert isinstance(bn, nn.BatchNorm2d)
        mean = total / count
        var = (squares / count - mean * mean).clamp_min(0)
        bn.running_mean.copy_(mean)  # type: ignore[union-attr]
        bn.running_var.copy_(var)  # type: ignore[union-attr]
        bn.weight.copy_((var + bn.eps).sqrt())
        bn.bias.copy_(mean + folded_bias[name].double())


__all__ = ["load_exported_weights"]
