"""Tiny ONNX graphs built with onnx.helper for engine tests (no training, exact answers)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def invert_upsample_model(path: Path, size: int | None = 32, scale: int = 2) -> Path:
    """y = nearest_upsample(1 - x, scale); fixed input size `size` (None = dynamic)."""
    from onnx import TensorProto, helper

    dim = size if size else "H"
    dimw = size if size else "W"
    x = helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, dim, dimw])
    y = helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 3, "OH", "OW"])
    one = helper.make_tensor("one", TensorProto.FLOAT, [], [1.0])
    scales = helper.make_tensor("scales", TensorProto.FLOAT, [4], [1.0, 1.0, float(scale), float(scale)])
    nodes = [
        helper.make_node("Sub", ["one", "image"], ["inv"]),
        helper.make_node("Resize", ["inv", "", "scales"], ["out"], mode="nearest"),
    ]
    return save_graph(helper.make_graph(nodes, "invert_upsample", [x], [y], initializer=[one, scales]), path)


def save_graph(graph, path: Path) -> Path:
    """Wrap an onnx.helper graph as an opset-17 / IR-8 model, check it and write it to `path`."""
    import onnx
    from onnx import helper

    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    path.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(path))
    return path


def write_card(
    folder: Path,
    model_id: str,
    onnx_file: str,
    size: int | None = 32,
    scale: int = 2,
    resize: str = "tile",
    sha256: str | None = None,
) -> Path:
    card = {
        "id": model_id,
        "name": "Invert + upsample (test)",
        "task": "superres",
        "version": "0.0.1",
        "architecture": "Sub + Resize(nearest)",
        "inputs": [
            {"name": "image", "value_range": [0, 1], "network_size": [size, size] if size else None, "resize": resize}
        ],
        "outputs": [{"name": "sr", "kind": "image", "value_range": [0, 1]}],
        "scale": scale,
        "tile_overlap": 8,
        "license": "MIT",
    }
    if sha256:
        card["weights"] = {"file": onnx_file, "sha256": sha256, "bytes": 0}
    p = folder / "card.json"
    p.write_text(json.dumps(card))
    return p


def reference(image: np.ndarray, scale: int = 2) -> np.ndarray:
    inv = 255 - image.astype(np.int32)
    return np.repeat(np.repeat(inv, scale, axis=0), scale, axis=1).astype(np.uint8)
