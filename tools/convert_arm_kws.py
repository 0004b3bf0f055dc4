"""Convert one of ARM's frozen DS-CNN keyword-spotting graphs to ONNX (dev only; needs neither TensorFlow nor hredm).

The graphs (``../shared/models/kws/arm_ds_cnn/DS_CNN_{S,M,L}.pb``, ARM-software/ML-KWS-for-MCU ``8151349b``,
Apache 2.0) take a WAV file's bytes and run ``DecodeWav`` → ``AudioSpectrogram`` → ``Mfcc`` → the DS-CNN →
``labels_softmax``. hredm computes the front end itself (``hredm.voice.tf_mfcc``, a numpy copy of those three
ops), so the ONNX written here starts at the MFCC: input ``mfcc`` [N, frames, coefficients] (the ``Mfcc`` op's
output, 49 × 10 for these graphs), outputs ``probabilities`` [N, 12] (softmax, in ``labels.txt``'s order) and
``embedding`` [N, C] (the average-pooled features the last fully connected layer reads).

The GraphDef is read with a small protobuf wire-format reader below (no TensorFlow, no compiled .proto). The
network is translated op by op (Conv2D, DepthwiseConv2dNative, BiasAdd, FusedBatchNorm, Relu, AvgPool, Squeeze,
MatMul, Softmax); each inference-mode batch norm is folded into the convolution before it. The front end's
parameters are read from the graph's ``DecodeWav``, ``AudioSpectrogram`` and ``Mfcc`` attributes and written to
the ONNX metadata (``front_end``), with the classes, the source and the licence.

    .venv/bin/python tools/convert_arm_kws.py --size L   # -> src/hredm/voice/weights/kws_arm_ds_cnn_l.onnx

``tests/voice/test_arm_kws.py`` checks the result (with the numpy front end) against TensorFlow's own outputs
(``tools/arm_kws_reference.py``).
"""

from __future__ import annotations

import argparse
import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT.parent / "shared" / "models" / "kws" / "arm_ds_cnn"
WEIGHTS = ROOT / "src" / "hredm" / "voice" / "weights"
SOURCE = "ARM-software/ML-KWS-for-MCU 8151349b, Pretrained_models/DS_CNN/DS_CNN_{size}.pb"
LICENCE = (
    "Apache-2.0 (ML-KWS-for-MCU: Copyright 2017 The TensorFlow Authors, modifications Copyright 2017 Arm Inc.; "
    "LICENSE-arm-ml-kws.md)"
)
TRAINED_ON = "Google Speech Commands v0.01 (12 classes)"
OPSET = 17
IR_VERSION = 8  # readable by onnxruntime 1.18, hredm's oldest

# --- a minimal protobuf wire-format reader -------------------------------------------------------------------


def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = buf[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, pos
        shift += 7


def _fields(buf: bytes) -> dict[int, list[tuple[int, int | bytes]]]:
    """A message's fields: number → [(wire type, value)] (a varint as int, anything else as its bytes)."""
    out: dict[int, list[tuple[int, int | bytes]]] = {}
    pos = 0
    while pos < len(buf):
        key, pos = _varint(buf, pos)
        number, wire = key >> 3, key & 7
        value: int | bytes
        if wire == 0:
            value, pos = _varint(buf, pos)
        elif wire == 1:
            value, pos = buf[pos : pos + 8], pos + 8
        elif wire == 2:
            length, pos = _varint(buf, pos)
            value, pos = buf[pos : pos + length], pos + length
        elif wire == 5:
            value, pos = buf[pos : pos + 4], pos + 4
        else:
            raise ValueError(f"protobuf wire type {wire} is not supported")
        out.setdefault(number, []).append((wire, value))
    return out


def _signed(v: int) -> int:
    return v - (1 << 64) if v >= 1 << 63 else v


def _ints(entries: list[tuple[int, int | bytes]]) -> list[int]:
    """A repeated int64/int32/bool/enum field, packed or not."""
    values: list[int] = []
    for wire, value in entries:
        if wire == 0:
            values.append(_signed(int(value)))
        else:
            buf, pos = bytes(value), 0
            while pos < len(buf):
                v, pos = _varint(buf, pos)
                values.append(_signed(v))
    return values


def _floats(entries: list[tuple[int, int | bytes]]) -> list[float]:
    values: list[float] = []
    for _, value in entries:
        raw = bytes(value)
        values.extend(struct.unpack(f"<{len(raw) // 4}f", raw))
    return values


_DTYPES = {1: np.float32, 3: np.int32, 9: np.int64}  # TensorFlow's DT_FLOAT, DT_INT32, DT_INT64


def _tensor(buf: bytes) -> np.ndarray:
    f = _fields(buf)
    dtype = _DTYPES[_ints(f[1])[0]]
    shape: list[int] = []
    for _, raw in _fields(bytes(f[2][0][1])).get(2, []) if 2 in f else []:
        dim = _fields(bytes(raw))
        shape.append(_ints(dim[1])[0] if 1 in dim else 0)  # proto3 leaves a size of 0 out
    count = int(np.prod(shape)) if shape else 1
    if 4 in f:  # tensor_content: the raw little-endian values
        return np.frombuffer(bytes(f[4][0][1]), dtype=dtype).reshape(shape).copy()
    if dtype == np.float32:
        values = np.asarray(_floats(f.get(5, [])), dtype=dtype)
    else:
        values = np.asarray(_ints(f.get(7 if dtype == np.int32 else 10, [])), dtype=dtype)
    if values.size == count:
        return values.reshape(shape)
    if values.size == 1:  # TensorFlow's short form: one value repeated over the whole shape
        return np.full(shape, values[0], dtype=dtype)
    raise ValueError(f"a constant of shape {shape} holds {values.size} values")


def _attr(buf: bytes) -> Any:
    f = _fields(buf)
    if 1 in f:  # list
        items = _fields(bytes(f[1][0][1]))
        if 3 in items:
            return _ints(items[3])
        if 4 in items:
            return _floats(items[4])
        return [bytes(v).decode() for _, v in items.get(2, [])]
    if 2 in f:
        return bytes(f[2][0][1]).decode()
    if 3 in f:
        return _ints(f[3])[0]
    if 4 in f:
        return _floats(f[4])[0]
    if 5 in f:
        return bool(_ints(f[5])[0])
    if 6 in f:
        return ("type", _ints(f[6])[0])
    if 8 in f:
        return _tensor(bytes(f[8][0][1]))
    return None  # shape and the rest: not needed here


@dataclass
class Node:
    name: str
    op: str
    inputs: list[str]
    attrs: dict[str, Any] = field(default_factory=dict)


def read_graph(path: Path) -> dict[str, Node]:
    """The frozen GraphDef's nodes by name (attributes decoded; constants as numpy arrays under ``value``)."""
    nodes: dict[str, Node] = {}
    for _, raw in _fields(path.read_bytes()).get(1, []):
        f = _fields(bytes(raw))
        attrs = {}
        for _, entry in f.get(5, []):
            e = _fields(bytes(entry))
            attrs[bytes(e[1][0][1]).decode()] = _attr(bytes(e[2][0][1])) if 2 in e else None
        node = Node(
            name=bytes(f[1][0][1]).decode(),
            op=bytes(f[2][0][1]).decode(),
            inputs=[bytes(v).decode() for _, v in f.get(3, [])],
            attrs=attrs,
        )
        nodes[node.name] = node
    return nodes


# --- the translation ----------------------------------------------------------------------------------------


def _const(nodes: dict[str, Node], name: str) -> np.ndarray:
    node = nodes[name.split(":")[0]]
    while node.op == "Identity":
        node = nodes[node.inputs[0].split(":")[0]]
    if node.op != "Const":
        raise ValueError(f"{name} is a {node.op}, not a constant")
    value = node.attrs["value"]
    assert isinstance(value, np.ndarray)
    return value


def _same_pads(size: int, kernel: int, stride: int) -> tuple[int, int, int]:
    """TensorFlow's SAME padding (the odd one at the end), and the output size."""
    out = -(-size // stride)
    total = max((out - 1) * stride + kernel - size, 0)
    return total // 2, total - total // 2, out


def front_end(nodes: dict[str, Node]) -> dict[str, Any]:
    """The parameters of the graph's DecodeWav, AudioSpectrogram and Mfcc ops."""
    by_op = {n.op: n for n in nodes.values()}
    wav, spec, mfcc = by_op["DecodeWav"].attrs, by_op["AudioSpectrogram"].attrs, by_op["Mfcc"].attrs
    return {
        "sample_rate": 16000,  # the graph's Mfcc takes the WAV's own rate; the models were trained at 16 kHz
        "desired_samples": wav["desired_samples"],
        "desired_channels": wav["desired_channels"],
        "window_size": spec["window_size"],
        "stride": spec["stride"],
        "magnitude_squared": spec["magnitude_squared"],
        "upper_frequency_limit": mfcc["upper_frequency_limit"],
        "lower_frequency_limit": mfcc["lower_frequency_limit"],
        "filterbank_channel_count": mfcc["filterbank_channel_count"],
        "dct_coefficient_count": mfcc["dct_coefficient_count"],
    }


def convert(pb: Path, labels: list[str], size: str) -> onnx.ModelProto:
    nodes = read_graph(pb)
    params = front_end(nodes)
    samples, window, stride = (int(params[k]) for k in ("desired_samples", "window_size", "stride"))
    frames, coefficients = 1 + (samples - window) // stride, int(params["dct_coefficient_count"])
    consumers: dict[str, list[Node]] = {}
    for n in nodes.values():
        for i in n.inputs:
            consumers.setdefault(i.split(":")[0], []).append(n)

    shape4 = _const(nodes, "Reshape_1/shape").tolist()
    if shape4[1:] != [frames, coefficients, 1]:
        raise ValueError(f"the network takes {shape4}, the front end gives {frames} × {coefficients}")
    onnx_nodes = [helper.make_node("Reshape", ["mfcc", "nchw_shape"], ["x0"], name="to_nchw")]
    inits = [numpy_helper.from_array(np.array([-1, 1, frames, coefficients], np.int64), "nchw_shape")]
    h, w, c = frames, coefficients, 1
    current, k = "x0", 0
    pending: dict[str, Any] | None = None  # a convolution whose bias and batch norm are still being folded

    def flush() -> None:
        nonlocal pending, current, k
        if pending is None:
            return
        k += 1
        wname, bname = f"conv{k}_w", f"conv{k}_b"
        inits.extend(
            [numpy_helper.from_array(pending.pop("w"), wname), numpy_helper.from_array(pending.pop("b"), bname)]
        )
        onnx_nodes.append(helper.make_node("Conv", [current, wname, bname], [f"x{k}"], name=f"conv{k}", **pending))
        current, pending = f"x{k}", None

    node = consumers["Reshape_1"][0]
    while True:
        a = node.attrs
        if node.op in ("Conv2D", "DepthwiseConv2dNative"):
            flush()
            if a.get("data_format", "NHWC") != "NHWC":
                raise ValueError(f"{node.name}: data format {a['data_format']}")
            weights = _const(nodes, node.inputs[1])  # [kh, kw, in, out] or [kh, kw, in, multiplier]
            kh, kw = weights.shape[:2]
            _, sh, sw, _ = a["strides"]
            if a["padding"] == "SAME":
                top, bottom, oh = _same_pads(h, kh, sh)
                left, right, ow = _same_pads(w, kw, sw)
            else:
                top = bottom = left = right = 0
                oh, ow = (h - kh) // sh + 1, (w - kw) // sw + 1
            if node.op == "Conv2D":
                oihw, group = weights.transpose(3, 2, 0, 1), 1
            else:
                oihw, group = weights.transpose(2, 3, 0, 1).reshape(-1, 1, kh, kw), c
            pending = {
                "w": np.ascontiguousarray(oihw, dtype=np.float32),
                "b": np.zeros(oihw.shape[0], np.float32),
                "kernel_shape": [kh, kw],
                "strides": [sh, sw],
                "pads": [top, left, bottom, right],
                "group": group,
            }
            h, w, c = oh, ow, oihw.shape[0]
        elif node.op == "BiasAdd" and pending is not None:
            pending["b"] = pending["b"] + _const(nodes, node.inputs[1])
        elif node.op == "FusedBatchNorm" and pending is not None:
            if a.get("is_training"):
                raise ValueError(f"{node.name} is in training mode")
            scale, offset, mean, var = (_const(nodes, i).astype(np.float64) for i in node.inputs[1:5])
            factor = scale / np.sqrt(var + float(a["epsilon"]))
            pending["w"] = (pending["w"] * factor[:, None, None, None]).astype(np.float32)
            pending["b"] = ((pending["b"] - mean) * factor + offset).astype(np.float32)
        elif node.op == "Relu":
            flush()
            k += 1
            onnx_nodes.append(helper.make_node("Relu", [current], [f"x{k}"], name=f"relu{k}"))
            current = f"x{k}"
        elif node.op == "AvgPool":
            flush()
            _, kh, kw, _ = a["ksize"]
            _, sh, sw, _ = a["strides"]
            if a["padding"] != "VALID":
                raise ValueError(f"{node.name}: {a['padding']} pooling")
            k += 1
            onnx_nodes.append(
                helper.make_node(
                    "AveragePool", [current], [f"x{k}"], name="avg_pool", kernel_shape=[kh, kw], strides=[sh, sw]
                )
            )
            current, h, w = f"x{k}", (h - kh) // sh + 1, (w - kw) // sw + 1
        elif node.op == "Squeeze":
            if a["squeeze_dims"] != [1, 2] or (h, w) != (1, 1):
                raise ValueError(f"{node.name}: squeezes {a['squeeze_dims']} of {h} × {w}")
            inits.append(numpy_helper.from_array(np.array([-1, c], np.int64), "embedding_shape"))
            onnx_nodes.append(helper.make_node("Reshape", [current, "embedding_shape"], ["embedding"], name="squeeze"))
            current = "embedding"
        elif node.op == "MatMul":
            if a.get("transpose_a") or a.get("transpose_b"):
                raise ValueError(f"{node.name}: transposed MatMul")
            fc_w = _const(nodes, node.inputs[1]).astype(np.float32)
            (add,) = consumers[node.name]
            if add.op != "BiasAdd":
                raise ValueError(f"{node.name} is followed by {add.op}")
            inits.extend(
                [
                    numpy_helper.from_array(fc_w, "fc_w"),
                    numpy_helper.from_array(_const(nodes, add.inputs[1]).astype(np.float32), "fc_b"),
                ]
            )
            onnx_nodes.append(helper.make_node("Gemm", [current, "fc_w", "fc_b"], ["logits"], name="fc1"))
            current, node = "logits", add
        elif node.op == "Softmax":
            onnx_nodes.append(helper.make_node("Softmax", [current], ["probabilities"], name="softmax", axis=-1))
            break
        else:
            raise ValueError(f"{node.name}: {node.op} is not supported here")
        (node,) = consumers[node.name]

    if fc_w.shape[1] != len(labels):
        raise ValueError(f"{fc_w.shape[1]} outputs, {len(labels)} labels")
    graph = helper.make_graph(
        onnx_nodes,
        f"arm_ds_cnn_{size.lower()}",
        [helper.make_tensor_value_info("mfcc", TensorProto.FLOAT, ["N", frames, coefficients])],
        [
            helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, ["N", len(labels)]),
            helper.make_tensor_value_info("embedding", TensorProto.FLOAT, ["N", c]),
        ],
        inits,
    )
    model = helper.make_model(
        graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="hredm tools/convert_arm_kws.py"
    )
    model.ir_version = IR_VERSION
    model.doc_string = (
        f"ARM's DS-CNN {size} keyword spotter (Hello Edge, Zhang et al. 2017), trained on {TRAINED_ON}; input: the "
        "MFCC of TensorFlow's legacy AudioSpectrogram + Mfcc ops (hredm.voice.tf_mfcc), batch norm folded."
    )
    meta = {
        "classes": json.dumps(labels),
        "source": SOURCE.format(size=size),
        "licence": LICENCE,
        "trained_on": TRAINED_ON,
        "front_end": json.dumps(params),
        "embedding": f"average-pooled features before fc1 ({c})",
    }
    helper.set_model_props(model, meta)
    onnx.checker.check_model(model, full_check=True)
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=("S", "M", "L"), default="L")
    parser.add_argument("--models", type=Path, default=MODELS, help="the arm_ds_cnn folder (the .pb files, labels.txt)")
    parser.add_argument(
        "--out", type=Path, default=None, help="default: src/hredm/voice/weights/kws_arm_ds_cnn_<size>.onnx"
    )
    args = parser.parse_args()
    labels = (args.models / "labels.txt").read_text().split()
    model = convert(args.models / f"DS_CNN_{args.size}.pb", labels, args.size)
    out = args.out or WEIGHTS / f"kws_arm_ds_cnn_{args.size.lower()}.onnx"
    onnx.save(model, str(out))
    print(f"DS_CNN_{args.size} -> {out} ({out.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
