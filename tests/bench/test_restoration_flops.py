"""FLOP counting behind `seascope bench restoration` (the share-of-peak figures depend on it)."""

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from app.bench.restoration import conv_gflop


def _conv_model(path, dynamic: bool):
    dims = [1, 3, "h", "w"] if dynamic else [1, 3, 8, 10]
    w = numpy_helper.from_array(np.ones((4, 3, 3, 3), np.float32), "w")
    node = helper.make_node("Conv", ["x", "w"], ["y"], pads=[1, 1, 1, 1])
    g = helper.make_graph(
        [node],
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, dims)],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)],
        [w],
    )
    onnx.save(helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)]), str(path))
    return path


def test_static_shapes_count_every_mac(tmp_path):
    p = _conv_model(tmp_path / "s.onnx", dynamic=False)
    assert conv_gflop(p) == 2 * (4 * 8 * 10) * (3 * 3 * 3) / 1e9


def test_unresolved_shapes_are_measured_on_the_input(tmp_path):
    p = _conv_model(tmp_path / "d.onnx", dynamic=True)
    assert conv_gflop(p) == 0.0  # shape inference alone cannot size the output
    x = np.zeros((1, 3, 8, 10), np.float32)
    assert conv_gflop(p, x) == 2 * (4 * 8 * 10) * (3 * 3 * 3) / 1e9
