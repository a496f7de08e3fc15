"""A minimal `onnx.helper` graph builder shared by the converters (opset 17, IR 8, one file)."""

from __future__ import annotations

from typing import Any

import numpy as np

OPSET = 17
IR_VERSION = 8


class OnnxBuilder:
    def __init__(self, name: str) -> None:
        self.name = name
        self.nodes: list[Any] = []
        self.inits: dict[str, np.ndarray] = {}
        self._n = 0

    def unique(self, base: str) -> str:
        self._n += 1
        return f"{base}__{self._n}"

    def const(self, name: str, arr: np.ndarray) -> str:
        if name in self.inits:
            raise ValueError(f"initializer {name!r} defined twice")
        self.inits[name] = np.ascontiguousarray(arr)
        return name

    def node(self, op: str, inputs: list[str], output: str | None = None, **attrs: Any) -> str:
        from onnx import helper

        out = output or self.unique(op.lower())
        self.nodes.append(helper.make_node(op, inputs, [out], name=self.unique(f"{op}_{out}"), **attrs))
        return out

    def model(
        self,
        inputs: list[tuple[str, list[int | str]]],
        outputs: list[tuple[str, list[int | str]]],
        doc: str = "",
        metadata: dict[str, str] | None = None,
    ):
        from onnx import TensorProto, checker, helper, numpy_helper

        def vi(name: str, shape: list[int | str]):
            return helper.make_tensor_value_info(name, TensorProto.FLOAT, shape)

        graph = helper.make_graph(
            self.nodes,
            self.name,
            [vi(n, s) for n, s in inputs],
            [vi(n, s) for n, s in outputs],
            initializer=[numpy_helper.from_array(a, name=k) for k, a in self.inits.items()],
        )
        model = helper.make_model(
            graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="seascope.importers", doc_string=doc
        )
        model.ir_version = IR_VERSION
        for k, v in (metadata or {}).items():
            entry = model.metadata_props.add()
            entry.key, entry.value = k, str(v)
        checker.check_model(model)
        return model


def same_pads(size: int, k: int, stride: int, dilation: int = 1) -> tuple[int, int, int]:
    """TF/Keras 'same': (pad_before, pad_after, out) — out = ceil(in/s), extra pixel after."""
    eff = (k - 1) * dilation + 1
    out = -(-size // stride)
    total = max((out - 1) * stride + eff - size, 0)
    return total // 2, total - total // 2, out
