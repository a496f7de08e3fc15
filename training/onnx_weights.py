"""Read a shipped model's weights back out of its ONNX file, to fine-tune it (`--init model.onnx`).

Our exporter (:func:`training.export.export_onnx`, ``torch.onnx.export`` with ``dynamo=False``) keeps
every parameter and BatchNorm buffer as an initializer named by its state-dict key, so a network whose
BatchNorm follows an activation (FUnIE-GAN: conv → LeakyReLU → BN) is recoverable exactly. Where BatchNorm
directly follows a convolution (Deep SESR's RDBs) constant folding fuses the two into one ``onnx::Conv_*``
tensor that no longer maps to a key; those layers are left out (``seascope train`` reports how many
tensors it initialised and warns when layers are missing). fp16-storage exports hold
``<key>__fp16`` initializers behind a ``Cast``; those are read back as float32 (the fp16 rounding
stays). Quantised (int8 QDQ) files are refused: their weights are no longer the trained ones.
"""

from __future__ import annotations

from pathlib import Path


def onnx_state_dict(path: Path) -> dict:
    """{state-dict key: float32 torch tensor} for every float initializer of an ONNX file."""
    import numpy as np
    import onnx
    import torch
    from onnx import TensorProto, numpy_helper

    m = onnx.load(str(path))
    if any(n.op_type in ("DequantizeLinear", "QLinearConv") for n in m.graph.node):
        raise ValueError(f"{path}: a quantised (int8) model — fine-tune from its fp32/fp16 export instead")
    inits = {i.name: i for i in m.graph.initializer}
    arrays = {}
    for name, init in inits.items():
        if init.data_type in (TensorProto.FLOAT, TensorProto.FLOAT16, TensorProto.DOUBLE):
            arrays[name] = numpy_helper.to_array(init)
    for node in m.graph.node:  # fp16 storage: initializer → Cast(float) → the original name
        if node.op_type == "Cast" and len(node.input) == 1 and node.input[0] in arrays:
            arrays[node.output[0]] = arrays.pop(node.input[0])
    named = {k: v for k, v in arrays.items() if not k.startswith("onnx::") and "__" not in k}
    if not named:
        raise ValueError(f"{path}: no named weights (not exported by SeaScope's exporter?)")
    return {k: torch.from_numpy(np.array(v, dtype=np.float32)) for k, v in named.items()}
