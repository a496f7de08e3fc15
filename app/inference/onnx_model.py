"""ONNX models served by onnxruntime: one lazily created, thread-safe session per model.

The card drives the I/O: `inputs[0]` gives value range, network size and resize policy
(`none` = any size, `resize`, `letterbox`, `tile` = overlapping tiles blended with linear
ramps); each output gives its ONNX output index (`onnx_output`, default its position), kind and
value range, and optional `post` ("sigmoid", "argmax"). Super-resolution outputs are exactly
`scale ×` the input (card field `scale`).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np

from app.frames import check_rgb
from app.inference import preprocess as pp
from app.inference.base import merge_params
from app.inference.card import ModelCard


class MissingBackend(RuntimeError):
    """The requested runtime is not installed; the message names the extra to install."""


def _ort():
    try:
        import onnxruntime as ort
    except ImportError as exc:  # pragma: no cover - onnxruntime is a core dependency
        raise MissingBackend("onnxruntime is not installed: pip install onnxruntime") from exc
    return ort


class OnnxModel:
    def __init__(self, card: ModelCard, path: Path, intra_op_threads: int = 1) -> None:
        self.card = card
        self.path = Path(path)
        self.intra_op_threads = intra_op_threads
        self._session = None
        self._lock = threading.Lock()

    # -- session ---------------------------------------------------------------------------
    @property
    def loaded(self) -> bool:
        return self._session is not None

    def session(self):
        if self._session is None:
            with self._lock:
                if self._session is None:
                    ort = _ort()
                    opts = ort.SessionOptions()
                    opts.intra_op_num_threads = self.intra_op_threads
                    opts.inter_op_num_threads = 1
                    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
                    self._session = ort.InferenceSession(
                        str(self.path), sess_options=opts, providers=["CPUExecutionProvider"]
                    )
        return self._session

    def run_tensor(self, x: np.ndarray) -> list[np.ndarray]:
        sess = self.session()
        name = sess.get_inputs()[0].name
        return sess.run(None, {name: x})

    # -- image API -------------------------------------------------------------------------
    def predict(self, image: np.ndarray, **params: Any) -> dict[str, Any]:
        check_rgb(image)
        merge_params(self.card, params)  # validates names; networks take no runtime params yet
        spec = self.card.inputs[0]
        vr = tuple(spec.value_range)
        size = tuple(spec.network_size) if spec.network_size else None
        img = image if spec.color_order == "RGB" else image[..., ::-1]

        def net(tile: np.ndarray) -> list[np.ndarray]:
            return [o[0] for o in self.run_tensor(pp.to_tensor(tile, vr))]

        mode = spec.resize if size else "none"
        h, w = img.shape[:2]
        if mode == "none":
            raw = net(img)
        elif mode == "resize":
            raw = net(pp.resize(img, size))
            raw = [self._resize_chw(o, (w * self._out_scale(o, size), h * self._out_scale(o, size))) for o in raw]
        elif mode == "letterbox":
            boxed, lb = pp.letterbox(img, size)
            raw = []
            for o in net(boxed):
                s = self._out_scale(o, size)
                hwc = pp.unletterbox(o.transpose(1, 2, 0), lb, s)
                raw.append(hwc.reshape(hwc.shape[0], hwc.shape[1], -1).transpose(2, 0, 1))
        elif mode == "tile":
            overlap = int(getattr(self.card, "tile_overlap", 32) or 32)
            outs = pp.tiled_multi(img, size, lambda t: [o.transpose(1, 2, 0) for o in net(t)], overlap)
            raw = [o.transpose(2, 0, 1) for o in outs]
        else:  # pragma: no cover - validated by the card schema
            raise ValueError(mode)
        return self._decode(raw)

    @staticmethod
    def _out_scale(o: np.ndarray, size: tuple[int, int]) -> int:
        return max(1, round(o.shape[-1] / size[0]))

    @staticmethod
    def _resize_chw(o: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        hwc = pp.resize(np.ascontiguousarray(o.transpose(1, 2, 0)).astype(np.float32), size)
        return hwc.reshape(hwc.shape[0], hwc.shape[1], -1).transpose(2, 0, 1)

    def _decode(self, raw: list[np.ndarray]) -> dict[str, Any]:
        outputs: dict[str, Any] = {}
        for pos, spec in enumerate(self.card.outputs):
            idx = int(getattr(spec, "onnx_output", pos))
            t = raw[idx]
            post = getattr(spec, "post", None)
            if post == "sigmoid":
                t = 1.0 / (1.0 + np.exp(-t))
            if spec.kind == "image":
                vr = tuple(spec.value_range or (0.0, 1.0))
                outputs[spec.name] = pp.from_tensor(t, vr)
            elif spec.kind == "score_map":
                outputs[spec.name] = np.clip(t[0], 0.0, 1.0).astype(np.float32)
            elif spec.kind == "mask" and post == "argmax":
                outputs[spec.name] = np.argmax(t, axis=0).astype(np.uint8)
            elif spec.kind == "scalar":
                outputs[spec.name] = float(np.asarray(t).reshape(-1)[0])
            else:
                outputs[spec.name] = t
        return outputs
