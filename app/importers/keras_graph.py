"""Keras model JSON (functional `Model` config) + weights → ONNX graph (NCHW, opset 17).

Conventions (architectures.md §1):
- the ONNX input is `(1, C, H, W)` float32 in the value range the Keras model was trained on (the
  released graphs: [−1, 1]); every op is emitted directly in NCHW (no transposes);
- Conv2D kernels `(kh, kw, Cin, Cout)` → OIHW (axes 3, 2, 0, 1); "same" padding is TF's
  asymmetric rule computed from the actual input size (out = ceil(in/s), the odd pixel goes
  bottom/right — FUnIE-GAN e1 pads 1/2, e4/e5 0/1); "valid" = no padding; a fused activation
  becomes its own node;
- BatchNormalization in inference mode with the layer's own epsilon (moving statistics);
- UpSampling2D nearest → `Resize` (asymmetric coordinates, floor) = pixel replication;
- Concatenate on the channel axis keeps the Keras operand order; Dropout is the identity.

Spatial size: fixed, from the model's `batch_input_shape` or `input_size=(H, W)` (needed when the
JSON leaves it open). A fixed-size model is served with `resize: "tile"` so any image works.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.importers.errors import ImportWeightsError
from app.importers.onnx_build import OnnxBuilder, same_pads

SUPPORTED = (
    "InputLayer",
    "Conv2D",
    "LeakyReLU",
    "Activation",
    "ReLU",
    "BatchNormalization",
    "UpSampling2D",
    "Concatenate",
    "Add",
    "ZeroPadding2D",
    "Dropout",
)
_ACT = {"relu": "Relu", "tanh": "Tanh", "sigmoid": "Sigmoid"}


@dataclass(eq=False)
class Layer:
    name: str
    cls: str
    config: dict[str, Any]
    inputs: list[str]


@dataclass
class Graph:
    name: str
    layers: list[Layer]  # topological order
    inputs: list[str]
    outputs: list[str]

    def layer(self, name: str) -> Layer:
        for lyr in self.layers:
            if lyr.name == name:
                return lyr
        raise KeyError(name)


@dataclass
class Plan:
    graph: Graph
    shapes: dict[str, tuple[int, int, int]]  # layer → (C, H, W) of its output
    expected: dict[str, tuple[str, dict[str, tuple[int, ...]]]]  # weighted layer → (class, {short: shape})
    input_shape: tuple[int, int, int]


@dataclass
class Converted:
    model: Any  # onnx.ModelProto
    input_name: str
    input_shape: tuple[int, int, int, int]
    outputs: list[tuple[str, tuple[int, int, int]]]  # ONNX output name, (C, H, W)
    keras_outputs: list[str]
    parameters: int
    notes: list[str] = field(default_factory=list)


# -- parsing -----------------------------------------------------------------------------------
def _history(obj: Any, out: list[str]) -> None:
    """Inbound layer names from a Keras-3 style `{"args": …}` node (`keras_history`)."""
    if isinstance(obj, dict):
        if "keras_history" in obj.get("config", {}):
            out.append(obj["config"]["keras_history"][0])
            return
        for v in obj.values():
            _history(v, out)
    elif isinstance(obj, list):
        for v in obj:
            _history(v, out)


def _inbound(layer: dict[str, Any]) -> list[str]:
    nodes = layer.get("inbound_nodes") or []
    if not nodes:
        return []
    if len(nodes) > 1:
        raise ImportWeightsError(
            f"layer {layer.get('name')!r} is called {len(nodes)} times (shared layers are not supported)"
        )
    node = nodes[0]
    if isinstance(node, dict):  # Keras 3
        names: list[str] = []
        _history(node.get("args", []), names)
        return names
    names = []
    for ref in node:
        if ref[1] != 0 or ref[2] != 0:
            raise ImportWeightsError(
                f"layer {layer.get('name')!r}: inbound {ref[:3]} uses a shared-layer node (not supported)"
            )
        names.append(ref[0])
    return names


def _refs(refs: Any) -> list[str]:
    if refs and isinstance(refs[0], str):  # a single ["name", 0, 0]
        refs = [refs]
    return [r[0] for r in refs]


def parse(model_json: str | bytes | dict[str, Any]) -> Graph:
    """A functional Keras `Model` (or a plain `Sequential`) config → `Graph` in topological order."""
    if isinstance(model_json, (str, bytes)):
        try:
            model_json = json.loads(model_json)
        except ValueError as exc:
            raise ImportWeightsError(f"model JSON does not parse: {exc}") from exc
    if not isinstance(model_json, dict):
        raise ImportWeightsError("model JSON: expected an object with class_name/config")
    cls = model_json.get("class_name", "Model")
    cfg = model_json.get("config", model_json)
    if cls == "Sequential":
        layers_raw = cfg["layers"] if isinstance(cfg, dict) else cfg
        layers: list[Layer] = []
        prev: str | None = None
        for raw in layers_raw:
            name = raw["config"]["name"]
            if prev is None and raw["class_name"] != "InputLayer":
                shape = raw["config"].get("batch_input_shape") or raw["config"].get("batch_shape")
                layers.append(Layer("input", "InputLayer", {"batch_input_shape": shape}, []))
                prev = "input"
            layers.append(Layer(name, raw["class_name"], raw["config"], [prev] if prev else []))
            prev = name
        return Graph(
            cfg.get("name", "sequential") if isinstance(cfg, dict) else "sequential",
            layers,
            [layers[0].name],
            [prev or layers[0].name],
        )
    if not isinstance(cfg, dict) or "layers" not in cfg:
        raise ImportWeightsError(f"model JSON: class {cls!r} without a layers list is not a Keras model config")
    raw_layers = [
        Layer(r.get("name") or r["config"]["name"], r["class_name"], r.get("config", {}), _inbound(r))
        for r in cfg["layers"]
    ]
    by_name = {lyr.name: lyr for lyr in raw_layers}
    if len(by_name) != len(raw_layers):
        raise ImportWeightsError("model JSON: duplicate layer names")
    done: set[str] = set()
    ordered: list[Layer] = []
    pending = list(raw_layers)
    while pending:
        ready = [lyr for lyr in pending if all(i in done for i in lyr.inputs)]
        rest = [lyr for lyr in pending if not all(i in done for i in lyr.inputs)]
        if not ready:
            missing = sorted({i for lyr in rest for i in lyr.inputs if i not in by_name})
            raise ImportWeightsError(f"model JSON: unresolved inbound layers {missing or [r.name for r in rest][:5]}")
        ordered += ready
        done |= {lyr.name for lyr in ready}
        pending = rest
    return Graph(
        cfg.get("name", "model"), ordered, _refs(cfg.get("input_layers", [])), _refs(cfg.get("output_layers", []))
    )


# -- shape analysis ----------------------------------------------------------------------------
def _pair(v: Any) -> tuple[int, int]:
    if isinstance(v, int):
        return v, v
    return int(v[0]), int(v[1])


def _channel_axis(layer: Layer, axis: Any) -> None:
    if axis not in (-1, 3, [-1], [3]):
        raise ImportWeightsError(
            f"layer {layer.name!r} ({layer.cls}): axis {axis} is not the channel axis "
            "(only channels-last channel-axis ops are supported)"
        )


def _check_format(layer: Layer) -> None:
    fmt = layer.config.get("data_format")
    if fmt not in (None, "channels_last"):
        raise ImportWeightsError(f"layer {layer.name!r} ({layer.cls}): data_format {fmt!r} is not supported")


def _zero_pads(layer: Layer) -> tuple[int, int, int, int]:
    p = layer.config.get("padding", 1)
    if isinstance(p, int):
        return p, p, p, p
    a, b = p
    if isinstance(a, int) and isinstance(b, int):
        return a, a, b, b  # (symmetric height, symmetric width)
    return int(a[0]), int(a[1]), int(b[0]), int(b[1])  # top, bottom, left, right


def _conv_geometry(layer: Layer, h: int, w: int) -> tuple[list[int], int, int]:
    c = layer.config
    kh, kw = _pair(c["kernel_size"])
    sh, sw = _pair(c.get("strides", 1))
    dh, dw = _pair(c.get("dilation_rate", 1))
    pad = c.get("padding", "valid")
    if pad == "same":
        t, b, oh = same_pads(h, kh, sh, dh)
        left, r, ow = same_pads(w, kw, sw, dw)
        return [t, left, b, r], oh, ow
    if pad == "valid":
        oh = (h - ((kh - 1) * dh + 1)) // sh + 1
        ow = (w - ((kw - 1) * dw + 1)) // sw + 1
        if oh < 1 or ow < 1:
            raise ImportWeightsError(f"layer {layer.name!r}: 'valid' conv on {h}×{w} gives an empty output")
        return [0, 0, 0, 0], oh, ow
    raise ImportWeightsError(f"layer {layer.name!r} (Conv2D): padding {pad!r} is not supported")


def analyse(graph: Graph, input_size: tuple[int, int] | None = None) -> Plan:
    """Output shape of every layer and the weights each weighted layer needs."""
    if len(graph.inputs) != 1:
        raise ImportWeightsError(f"model has {len(graph.inputs)} inputs; one image input is supported")
    shapes: dict[str, tuple[int, int, int]] = {}
    expected: dict[str, tuple[str, dict[str, tuple[int, ...]]]] = {}
    input_shape: tuple[int, int, int] | None = None
    for lyr in graph.layers:
        if lyr.cls not in SUPPORTED:
            raise ImportWeightsError(
                f"layer {lyr.name!r}: Keras layer type {lyr.cls!r} is not supported by the "
                f"converter (supported: {', '.join(SUPPORTED)})"
            )
        c = lyr.config
        ins = [shapes[i] for i in lyr.inputs]
        if lyr.cls == "InputLayer":
            bis = c.get("batch_input_shape") or c.get("batch_shape")
            if not bis or len(bis) != 4:
                raise ImportWeightsError(f"input {lyr.name!r}: expected a 4-D (N, H, W, C) input, got {bis}")
            _, h, w, ch = bis
            if input_size is not None:
                h, w = input_size
            if h is None or w is None:
                raise ImportWeightsError(f"input {lyr.name!r} has an open spatial size {bis}: give input_size=(H, W)")
            shapes[lyr.name] = input_shape = (int(ch), int(h), int(w))
            continue
        if len(ins) < 1:
            raise ImportWeightsError(f"layer {lyr.name!r} ({lyr.cls}) has no inbound layer")
        cin, h, w = ins[0]
        if lyr.cls == "Conv2D":
            _check_format(lyr)
            if int(c.get("groups", 1)) != 1:
                raise ImportWeightsError(f"layer {lyr.name!r}: grouped convolution is not supported")
            act = c.get("activation", "linear")
            if act not in ("linear", None, *_ACT):
                raise ImportWeightsError(f"layer {lyr.name!r} (Conv2D): activation {act!r} is not supported")
            kh, kw = _pair(c["kernel_size"])
            _, oh, ow = _conv_geometry(lyr, h, w)
            f = int(c["filters"])
            exp: dict[str, tuple[int, ...]] = {"kernel": (kh, kw, cin, f)}
            if c.get("use_bias", True):
                exp["bias"] = (f,)
            expected[lyr.name] = (lyr.cls, exp)
            shapes[lyr.name] = (f, oh, ow)
        elif lyr.cls == "BatchNormalization":
            _channel_axis(lyr, c.get("axis", -1))
            exp = {}
            if c.get("scale", True):
                exp["gamma"] = (cin,)
            if c.get("center", True):
                exp["beta"] = (cin,)
            exp["moving_mean"] = (cin,)
            exp["moving_variance"] = (cin,)
            expected[lyr.name] = (lyr.cls, exp)
            shapes[lyr.name] = (cin, h, w)
        elif lyr.cls == "UpSampling2D":
            _check_format(lyr)
            interp = c.get("interpolation", "nearest")
            if interp != "nearest":
                raise ImportWeightsError(
                    f"layer {lyr.name!r} (UpSampling2D): interpolation {interp!r} is not supported (nearest only)"
                )
            sh, sw = _pair(c.get("size", 2))
            shapes[lyr.name] = (cin, h * sh, w * sw)
        elif lyr.cls == "Concatenate":
            _channel_axis(lyr, c.get("axis", -1))
            if any(s[1:] != (h, w) for s in ins):
                raise ImportWeightsError(f"layer {lyr.name!r} (Concatenate): spatial sizes differ {ins}")
            shapes[lyr.name] = (sum(s[0] for s in ins), h, w)
        elif lyr.cls == "Add":
            if any(s != ins[0] for s in ins):
                raise ImportWeightsError(f"layer {lyr.name!r} (Add): shapes differ {ins}")
            shapes[lyr.name] = ins[0]
        elif lyr.cls == "ZeroPadding2D":
            _check_format(lyr)
            t, b, left, r = _zero_pads(lyr)
            shapes[lyr.name] = (cin, h + t + b, w + left + r)
        elif lyr.cls == "Activation":
            act = c.get("activation")
            if act not in ("linear", *_ACT):
                raise ImportWeightsError(f"layer {lyr.name!r} (Activation): {act!r} is not supported")
            shapes[lyr.name] = ins[0]
        elif lyr.cls == "ReLU":
            if c.get("max_value") is not None or float(c.get("threshold", 0) or 0) != 0:
                raise ImportWeightsError(f"layer {lyr.name!r} (ReLU): max_value/threshold are not supported")
            shapes[lyr.name] = ins[0]
        else:  # LeakyReLU, Dropout
            shapes[lyr.name] = ins[0]
    assert input_shape is not None
    for o in graph.outputs:
        if o not in shapes:
            raise ImportWeightsError(f"output layer {o!r} is not in the graph")
    return Plan(graph, shapes, expected, input_shape)


# -- emission ----------------------------------------------------------------------------------
def build_onnx(
    plan: Plan,
    weights: dict[str, dict[str, np.ndarray]],
    output_names: list[str] | None = None,
    input_name: str = "input",
    doc: str = "",
    metadata: dict[str, str] | None = None,
) -> Converted:
    g = plan.graph
    b = OnnxBuilder(g.name)
    tensor: dict[str, str] = {}
    params = 0
    for lyr in g.layers:
        c = lyr.config
        x = [tensor[i] for i in lyr.inputs]
        out = lyr.name
        if lyr.cls == "InputLayer":
            tensor[lyr.name] = input_name
            continue
        if lyr.cls == "Conv2D":
            wts = weights[lyr.name]
            params += sum(int(a.size) for a in wts.values())
            kern = b.const(f"{lyr.name}.weight", wts["kernel"].transpose(3, 2, 0, 1).astype(np.float32))
            inputs = [x[0], kern]
            if "bias" in wts:
                inputs.append(b.const(f"{lyr.name}.bias", wts["bias"].astype(np.float32)))
            _, h, w = plan.shapes[lyr.inputs[0]]
            pads, _, _ = _conv_geometry(lyr, h, w)
            act = c.get("activation", "linear")
            conv_out = out if act in ("linear", None) else f"{lyr.name}.preact"
            b.node(
                "Conv",
                inputs,
                conv_out,
                kernel_shape=list(_pair(c["kernel_size"])),
                strides=list(_pair(c.get("strides", 1))),
                dilations=list(_pair(c.get("dilation_rate", 1))),
                pads=pads,
            )
            if conv_out != out:
                b.node(_ACT[act], [conv_out], out)
        elif lyr.cls == "BatchNormalization":
            wts = weights[lyr.name]
            params += sum(int(a.size) for a in wts.values())
            ch = plan.shapes[lyr.name][0]
            gamma = wts.get("gamma", np.ones(ch, np.float32))
            beta = wts.get("beta", np.zeros(ch, np.float32))
            names = [
                b.const(f"{lyr.name}.{k}", v.astype(np.float32))
                for k, v in (
                    ("gamma", gamma),
                    ("beta", beta),
                    ("moving_mean", wts["moving_mean"]),
                    ("moving_variance", wts["moving_variance"]),
                )
            ]
            b.node("BatchNormalization", [x[0], *names], out, epsilon=float(c.get("epsilon", 1e-3)))
        elif lyr.cls == "LeakyReLU":
            alpha = c.get("alpha", c.get("negative_slope", 0.3))
            b.node("LeakyRelu", [x[0]], out, alpha=float(alpha))
        elif lyr.cls == "ReLU":
            slope = float(c.get("negative_slope", 0) or 0)
            if slope:
                b.node("LeakyRelu", [x[0]], out, alpha=slope)
            else:
                b.node("Relu", [x[0]], out)
        elif lyr.cls == "Activation":
            act = c["activation"]
            if act == "linear":
                tensor[lyr.name] = x[0]
                continue
            b.node(_ACT[act], [x[0]], out)
        elif lyr.cls == "UpSampling2D":
            sh, sw = _pair(c.get("size", 2))
            scales = b.const(f"{lyr.name}.scales", np.array([1, 1, sh, sw], np.float32))
            b.node(
                "Resize",
                [x[0], "", scales],
                out,
                mode="nearest",
                coordinate_transformation_mode="asymmetric",
                nearest_mode="floor",
            )
        elif lyr.cls == "Concatenate":
            b.node("Concat", x, out, axis=1)
        elif lyr.cls == "Add":
            b.node("Add" if len(x) == 2 else "Sum", x, out)
        elif lyr.cls == "ZeroPadding2D":
            t, bt, left, r = _zero_pads(lyr)
            pad_name = b.const(f"{lyr.name}.pads", np.array([0, 0, t, left, 0, 0, bt, r], np.int64))
            b.node("Pad", [x[0], pad_name], out, mode="constant")
        elif lyr.cls == "Dropout":
            tensor[lyr.name] = x[0]
            continue
        else:  # pragma: no cover - analyse() rejects these
            raise ImportWeightsError(f"layer {lyr.name!r}: {lyr.cls} not supported")
        tensor[lyr.name] = out
    names = list(output_names) if output_names else list(g.outputs)
    if len(names) != len(g.outputs):
        raise ImportWeightsError(f"model has {len(g.outputs)} outputs {g.outputs}; {len(names)} names given")
    outs: list[tuple[str, tuple[int, int, int]]] = []
    for kname, oname in zip(g.outputs, names):
        src = tensor[kname]
        if src != oname:
            b.node("Identity", [src], oname)
        outs.append((oname, plan.shapes[kname]))
    ci, hi, wi = plan.input_shape
    model = b.model([(input_name, [1, ci, hi, wi])], [(n, [1, *s]) for n, s in outs], doc=doc, metadata=metadata)
    return Converted(model, input_name, (1, ci, hi, wi), outs, list(g.outputs), params)


def convert(
    model_json: str | bytes | dict[str, Any],
    weights: Any,
    input_size: tuple[int, int] | None = None,
    output_names: list[str] | None = None,
    doc: str = "",
    metadata: dict[str, str] | None = None,
) -> Converted:
    """JSON + weights (`keras_h5.H5Weights`, or `{layer: {short_name: array}}`) → `Converted`."""
    from app.importers.keras_h5 import H5Weights, match_weights

    plan = analyse(parse(model_json), input_size)
    notes: list[str] = []
    if isinstance(weights, H5Weights):
        matched = match_weights(plan.expected, weights, notes)
    else:
        matched = {}
        for name, (cls, exp) in plan.expected.items():
            if name not in weights:
                raise ImportWeightsError(f"layer {name!r} ({cls}) has no weights")
            for k, shape in exp.items():
                if k not in weights[name]:
                    raise ImportWeightsError(f"layer {name!r} ({cls}): weight {k!r} missing")
                if tuple(np.shape(weights[name][k])) != tuple(shape):
                    raise ImportWeightsError(
                        f"layer {name!r} ({cls}) weight {k!r}: shape mismatch — got "
                        f"{tuple(np.shape(weights[name][k]))}, the graph expects {tuple(shape)}"
                    )
            matched[name] = {k: np.asarray(weights[name][k], np.float32) for k in exp}
    conv = build_onnx(plan, matched, output_names, doc=doc, metadata=metadata)
    conv.notes = notes
    return conv
