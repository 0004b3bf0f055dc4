"""The MLPerf Tiny keyword-spotting DS-CNN (a TFLite file) rebuilt as an ONNX graph that onnxruntime runs.

The upstream "float32" TFLite file keeps its convolution weights as int8 with a scale for each output channel
(weight-only quantisation; the activations are float). onnxruntime has no Conv for an int8 weight beside a float
input, so this reads every tensor with ai-edge-litert's interpreter, dequantises the int8 ones
(``w = scale * (q - zero_point)`` along the tensor's quantised dimension) and writes float32 ONNX operators.
The operators' options (padding, strides, pool sizes, fused activations) are not exposed by the interpreter:
they are read from the file's flatbuffer with the schema module that ships in ai-edge-litert.

Layout: the ONNX model takes ``mfcc`` as [N, 49, 10, 1] (time, coefficient, channel: the TFLite model's own NHWC
layout, so that the same array feeds either) and transposes it to NCHW inside the graph. Outputs:
``probabilities`` [N, 12] (softmax, classes in the order of the model's ``classes`` metadata) and ``embedding``
[N, 64] (the average-pooled features that the fully connected layer takes).

Run (from the repository root; needs the ``dev`` extras for ai-edge-litert and onnx):
    .venv/bin/python tools/convert_kws.py \
        [--tflite ../shared/models/kws/mlperf_tiny_ds_cnn/kws_ref_model_float32.tflite] \
        [--out src/hredm/voice/weights/kws_mlperf_ds_cnn.onnx]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TFLITE = ROOT.parent / "shared/models/kws/mlperf_tiny_ds_cnn/kws_ref_model_float32.tflite"
OUT = ROOT / "src/hredm/voice/weights/kws_mlperf_ds_cnn.onnx"
CLASSES = ["down", "go", "left", "no", "off", "on", "right", "stop", "up", "yes", "silence", "unknown"]
"""``word_labels`` of upstream_get_dataset.py, lower-cased: the TFLite file carries no labels of its own."""
METADATA = {
    "classes": json.dumps(CLASSES),
    "input": (
        "mfcc [N, 49, 10, 1] float32: 49 frames (30 ms Hann windows every 20 ms) x 10 MFCCs of one second of "
        "16 kHz audio divided by its maximum, as hredm.voice.mfcc computes it (upstream: keyword_spotting/"
        "get_dataset.py)"
    ),
    "sample_rate": "16000",
    "source": (
        "mlcommons/tiny 1afd2c98, benchmark/training/keyword_spotting/trained_models/kws_ref_model_float32.tflite "
        "(MLPerf Tiny keyword-spotting reference DS-CNN), int8 weights dequantised to float32"
    ),
    "licence": "Apache-2.0 (voice/weights/LICENSE-mlperf-tiny.md)",
    "trained_on": "Google Speech Commands v2 (Warden 2018, CC BY 4.0), upstream's training split, with noise",
    "outputs": "probabilities [N, 12] (softmax, order of 'classes'); embedding [N, 64] (pooled, before the last layer)",
}
PADDING = {0: "SAME", 1: "VALID"}
"""tflite.Padding."""


def _ops(path: Path) -> list[tuple[str, list[int], list[int], dict[str, Any]]]:
    """Every operator of the file's one subgraph, in order: name, input and output tensor indices, options."""
    from ai_edge_litert import schema_py_generated as schema

    model = schema.ModelT.InitFromPackedBuf(path.read_bytes(), 0)
    if len(model.subgraphs) != 1:
        raise SystemExit(f"{path}: {len(model.subgraphs)} subgraphs, expected one")
    names = {v: k for k, v in vars(schema.BuiltinOperator).items() if not k.startswith("_")}
    ops = []
    for op in model.subgraphs[0].operators:
        code = model.operatorCodes[op.opcodeIndex]
        name = names[max(code.builtinCode, code.deprecatedBuiltinCode)]  # old files keep it in the deprecated field
        options = dict(vars(op.builtinOptions)) if op.builtinOptions is not None else {}
        ops.append((name, [int(i) for i in op.inputs], [int(i) for i in op.outputs], options))
    return ops


def float_tflite(path: Path) -> bytes:
    """The TFLite file with its int8 weights dequantised to float32 (``scale * (q - zero_point)``), every other
    byte of the model as it was: a reference that TFLite runs entirely in float.

    The file as published is run by TFLite's "hybrid" kernels, which quantise each convolution's *input* to int8
    on the fly (per image for the built-in kernels, another way for XNNPACK): their outputs differ from a float
    computation, and from each other, by up to a few tenths of a probability on real clips. The float rebuild is
    what the ONNX model must match exactly; see the notice beside the model for the hybrid runtimes' numbers.
    """
    import flatbuffers
    from ai_edge_litert import schema_py_generated as schema

    model = schema.ModelT.InitFromPackedBuf(path.read_bytes(), 0)
    for tensor in model.subgraphs[0].tensors:
        data = model.buffers[tensor.buffer].data
        if tensor.type != schema.TensorType.INT8 or data is None or len(data) == 0:
            continue
        q = np.frombuffer(bytes(data), np.int8).reshape(tensor.shape).astype(np.float64)
        quant = tensor.quantization
        scales, zeros = np.asarray(quant.scale, np.float64), np.asarray(quant.zeroPoint, np.float64)
        shape = [1] * q.ndim
        if len(scales) > 1:
            shape[quant.quantizedDimension] = -1
        w = (scales.reshape(shape) * (q - zeros.reshape(shape))).astype(np.float32)
        model.buffers[tensor.buffer].data = np.frombuffer(w.tobytes(), np.uint8)
        tensor.type, tensor.quantization = schema.TensorType.FLOAT32, None
    builder = flatbuffers.Builder(1 << 16)
    builder.Finish(model.Pack(builder), file_identifier=b"TFL3")
    return bytes(builder.Output())


def _same_pads(size: tuple[int, ...], kernel: tuple[int, ...], stride: tuple[int, ...]) -> list[int]:
    """TFLite's SAME padding as ONNX pads [top, left, bottom, right]: the odd pixel goes after, as in TensorFlow."""
    before, after = [], []
    for n, k, s in zip(size, kernel, stride, strict=True):
        out = -(-n // s)
        total = max((out - 1) * s + k - n, 0)
        before.append(total // 2)
        after.append(total - total // 2)
    return before + after


class Converter:
    """Reads the TFLite file's tensors and builds the ONNX nodes for its operators, one by one."""

    def __init__(self, path: Path) -> None:
        from ai_edge_litert.interpreter import Interpreter

        self.interpreter = Interpreter(model_path=str(path))
        self.interpreter.allocate_tensors()
        self.details = {d["index"]: d for d in self.interpreter.get_tensor_details()}
        self.ops = _ops(path)
        self.nodes: list[Any] = []
        self.initializers: list[Any] = []
        self.names: dict[int, str] = {}  # tensor index -> ONNX value (activations are kept NCHW)

    def weight(self, index: int) -> np.ndarray:
        """A constant tensor as float32, dequantised if the file keeps it as integers."""
        d = self.details[index]
        q = np.asarray(self.interpreter.get_tensor(index))
        if q.dtype == np.float32:
            return q
        scales = np.asarray(d["quantization_parameters"]["scales"], np.float64)
        zeros = np.asarray(d["quantization_parameters"]["zero_points"], np.float64)
        axis = int(d["quantization_parameters"]["quantized_dimension"])
        if len(scales) == 0:
            raise SystemExit(f"tensor {d['name']} is {q.dtype} without a scale")
        shape = [1] * q.ndim
        shape[axis] = -1
        if len(scales) == 1:  # one scale for the whole tensor
            shape = [1] * q.ndim
        w = scales.reshape(shape) * (q.astype(np.float64) - zeros.reshape(shape))
        return w.astype(np.float32)

    def const(self, name: str, value: np.ndarray) -> str:
        from onnx import numpy_helper

        self.initializers.append(numpy_helper.from_array(np.ascontiguousarray(value), name))
        return name

    def node(self, op: str, inputs: list[str], output: str, **attrs: Any) -> str:
        from onnx import helper

        self.nodes.append(helper.make_node(op, inputs, [output], name=output, **attrs))
        return output

    def activation(self, value: str, fused: int, name: str) -> str:
        if fused == 0:  # NONE
            return value
        if fused == 1:  # RELU
            return self.node("Relu", [value], name)
        if fused == 3:  # RELU6
            bounds = [
                self.const(name + "_lo", np.zeros((), np.float32)),
                self.const(name + "_hi", np.full((), 6, np.float32)),
            ]
            return self.node("Clip", [value, *bounds], name)
        raise SystemExit(f"fused activation {fused} is not supported")

    def convert(self) -> Any:
        from onnx import TensorProto, helper

        (given,) = self.interpreter.get_input_details()
        self.names[given["index"]] = self.node("Transpose", ["mfcc"], "mfcc_nchw", perm=[0, 3, 1, 2])
        embedding = None
        for i, (op, ins, outs, opt) in enumerate(self.ops):
            x, out = self.names[ins[0]], f"op{i}_{op.lower()}"
            if op in ("CONV_2D", "DEPTHWISE_CONV_2D"):
                w = self.weight(ins[1])
                if op == "CONV_2D":  # OHWI -> OIHW
                    w, group = w.transpose(0, 3, 1, 2), 1
                else:  # 1 H W (C*M) -> (C*M) 1 H W, one group per input channel
                    channels = int(self.details[ins[0]]["shape"][3])
                    w, group = w.transpose(3, 0, 1, 2), channels
                stride = (int(opt["strideH"]), int(opt["strideW"]))
                dilation = (int(opt["dilationHFactor"]), int(opt["dilationWFactor"]))
                size = tuple(int(n) for n in self.details[ins[0]]["shape"][1:3])
                span = tuple((k - 1) * d + 1 for k, d in zip(w.shape[2:], dilation, strict=True))
                pads = _same_pads(size, span, stride) if PADDING[opt["padding"]] == "SAME" else [0, 0, 0, 0]
                inputs = [x, self.const(out + "_w", w)]
                if len(ins) > 2 and ins[2] >= 0:
                    inputs.append(self.const(out + "_b", self.weight(ins[2])))
                y = self.node(
                    "Conv",
                    inputs,
                    out + "_conv",
                    strides=list(stride),
                    dilations=list(dilation),
                    pads=pads,
                    group=group,
                    kernel_shape=list(w.shape[2:]),
                )
                self.names[outs[0]] = self.activation(y, int(opt["fusedActivationFunction"]), out)
            elif op == "AVERAGE_POOL_2D":
                kernel = (int(opt["filterHeight"]), int(opt["filterWidth"]))
                stride = (int(opt["strideH"]), int(opt["strideW"]))
                size = tuple(int(n) for n in self.details[ins[0]]["shape"][1:3])
                pads = _same_pads(size, kernel, stride) if PADDING[opt["padding"]] == "SAME" else [0, 0, 0, 0]
                # TFLite leaves padding out of the average: ONNX's count_include_pad=0
                y = self.node(
                    "AveragePool",
                    [x],
                    out + "_pool",
                    kernel_shape=list(kernel),
                    strides=list(stride),
                    pads=pads,
                    count_include_pad=0,
                )
                self.names[outs[0]] = self.activation(y, int(opt["fusedActivationFunction"]), out)
            elif op == "RESHAPE":
                # NCHW -> NHWC first, so that the flattened order is TFLite's; the batch stays free
                shape = np.asarray(self.interpreter.get_tensor(ins[1]), np.int64).copy()
                shape[0] = -1
                nhwc = self.node("Transpose", [x], out + "_nhwc", perm=[0, 2, 3, 1])
                self.names[outs[0]] = self.node("Reshape", [nhwc, self.const(out + "_shape", shape)], out)
            elif op == "FULLY_CONNECTED":
                embedding = x
                inputs = [x, self.const(out + "_w", self.weight(ins[1]))]
                if len(ins) > 2 and ins[2] >= 0:
                    inputs.append(self.const(out + "_b", self.weight(ins[2])))
                y = self.node("Gemm", inputs, out + "_gemm", transB=1)
                self.names[outs[0]] = self.activation(y, int(opt["fusedActivationFunction"]), out)
            elif op == "SOFTMAX":
                if float(opt["beta"]) != 1.0:
                    raise SystemExit(f"softmax beta {opt['beta']} is not supported")
                self.names[outs[0]] = self.node("Softmax", [x], out, axis=-1)
            else:
                raise SystemExit(f"operator {op} is not supported (this converter knows the DS-CNN's)")
        if embedding is None:
            raise SystemExit("no FULLY_CONNECTED operator: where would the embedding be?")
        (result,) = self.interpreter.get_output_details()
        self.node("Identity", [self.names[result["index"]]], "probabilities")
        self.node("Identity", [embedding], "embedding")
        classes = int(result["shape"][-1])
        width = int(self.details[self.ops[-2][1][0]]["shape"][-1])
        graph = helper.make_graph(
            self.nodes,
            "mlperf_tiny_kws_ds_cnn",
            [helper.make_tensor_value_info("mfcc", TensorProto.FLOAT, ["N", 49, 10, 1])],
            [
                helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, ["N", classes]),
                helper.make_tensor_value_info("embedding", TensorProto.FLOAT, ["N", width]),
            ],
            self.initializers,
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="hredm")
        model.ir_version = 8  # what onnxruntime 1.18 (the oldest hredm allows) reads
        helper.set_model_props(model, METADATA)
        return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tflite", type=Path, default=TFLITE)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    import onnx
    import onnxruntime as ort

    converter = Converter(args.tflite)
    model = converter.convert()
    onnx.checker.check_model(model, full_check=True)
    if len(CLASSES) != model.graph.output[0].type.tensor_type.shape.dim[1].dim_value:
        raise SystemExit("the model's outputs do not match the upstream class list")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, args.out)

    # The rebuild must give what TFLite computes from the same float weights; the published file's hybrid kernels
    # (int8 activations on the fly) differ from both by more, and are only reported.
    rng = np.random.default_rng(0)
    x = rng.normal(-5, 20, (64, 49, 10, 1)).astype(np.float32)  # about the range of real MFCCs
    session = ort.InferenceSession(str(args.out), providers=["CPUExecutionProvider"])
    ours = session.run(["probabilities"], {"mfcc": x})[0]
    exact = float(np.abs(ours - run_tflite(float_tflite(args.tflite), x)).max())
    hybrid = float(np.abs(ours - run_tflite(args.tflite.read_bytes(), x)).max())
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes)")
    print(f"largest difference of the probabilities on 64 random inputs: {exact:.1e} from TFLite with the same")
    print(f"float weights, {hybrid:.1e} from the published file under TFLite's hybrid kernels")
    if exact > 1e-5:
        raise SystemExit("the ONNX graph does not compute what the TFLite graph computes")


def run_tflite(model: bytes, x: np.ndarray) -> np.ndarray:
    """A TFLite model's first output for inputs ``x``, one at a time (the hybrid kernels quantise per call)."""
    from ai_edge_litert.interpreter import Interpreter

    interpreter = Interpreter(model_content=model)
    interpreter.allocate_tensors()
    (given,), (result,) = interpreter.get_input_details(), interpreter.get_output_details()
    out = []
    for row in x:
        interpreter.set_tensor(given["index"], row[None])
        interpreter.invoke()
        out.append(interpreter.get_tensor(result["index"])[0].copy())
    return np.asarray(out)


if __name__ == "__main__":
    main()
