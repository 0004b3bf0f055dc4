"""A training run that starts from an exported model's weights (``hredm emotion train --init MODEL.onnx``).

A run's checkpoints live in its run folder, which a later session on a fresh machine may not have; the shipped
ONNX model is in git. Its graph holds every weight of the network, but the exporter folded each batch norm into
the convolution before it (``conv(x)·γ/σ + β − γ·μ/σ`` became one convolution with a bias). Unfolding cannot recover
the original split, but any split that computes the same function will do; this one also gives training-mode batch
norm the statistics it will see:

- the convolution keeps the folded weight ``W`` (no bias), its output ``z = W * x``;
- one pass over training images measures each channel's mean ``m`` and variance ``v`` of ``z``;
- the batch norm gets running mean ``m``, running variance ``v − ε``, scale ``√v`` and shift ``m + b`` (``b``: the
  folded bias), so ``√v·(z − m)/√v + m + b = z + b`` exactly in evaluation, and nearly so on a training batch.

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


def _initializers(path: Path) -> tuple[dict[str, np.ndarray], list[tuple[str, list[str]]]]:
    import onnx
    from onnx import numpy_helper

    try:
        graph = onnx.load(str(path)).graph
    except Exception as exc:  # onnx raises DecodeError, OSError, ...: all mean "not a model we can read"
        raise DataFileError(path, f"not an ONNX model ({exc})") from None
    arrays = {i.name: numpy_helper.to_array(i) for i in graph.initializer}
    return arrays, [(n.op_type, list(n.input)) for n in graph.node]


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
    arrays, nodes = _initializers(path)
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

    for op, inputs_of in nodes:
        if op == "Conv":
            conv = _module_name(inputs_of[1])
            bn = _batch_norm_after(model, conv, path)
            convolutions[bn] = conv
            put(f"{conv}.weight", arrays[inputs_of[1]])
            bias = arrays[inputs_of[2]] if len(inputs_of) > 2 else np.zeros(state[f"{bn}.bias"].shape)
            folded_bias[bn] = torch.tensor(np.asarray(bias, dtype=np.float32))
            # An identity batch norm plus the folded bias: the exported function exactly, for the statistics pass.
            eps = float(cast(nn.BatchNorm2d, model.get_submodule(bn)).eps)
            for key, value in (("weight", 1.0), ("running_mean", 0.0), ("running_var", 1.0 - eps)):
                put(f"{bn}.{key}", np.full(state[f"{bn}.{key}"].shape, value, dtype=np.float32))
            put(f"{bn}.bias", folded_bias[bn].numpy())
        elif op == "Gemm":
            for name in inputs_of[1:]:
                put(name.removeprefix("network."), arrays[name])
    missing = [k for k in state if k not in assigned and not k.endswith("num_batches_tracked")]
    if missing:
        raise DataFileError(path, f"lacks {len(missing)} of this architecture's weights (e.g. {missing[0]})")
    model.load_state_dict(state)
    _measure_batch_norms(model, convolutions, folded_bias, inputs, batch)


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
        running_var = (var - bn.eps).clamp_min(0)
        bn.running_mean.copy_(mean)  # type: ignore[union-attr]
        bn.running_var.copy_(running_var)  # type: ignore[union-attr]
        bn.weight.copy_((running_var + bn.eps).sqrt())
        bn.bias.copy_(mean + folded_bias[name].double())


__all__ = ["load_exported_weights"]
