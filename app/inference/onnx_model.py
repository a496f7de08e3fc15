"""ONNX models: one lazily selected and compiled, thread-safe runner per model (see `selection`).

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
from app.inference.backends.base import BudgetedRunner, MissingBackend  # noqa: F401 - re-exported
from app.inference.card import ModelCard


def _ort():
    try:
        import onnxruntime as ort
    except ImportError as exc:  # pragma: no cover - onnxruntime is a core dependency
        raise MissingBackend("onnxruntime is not installed: pip install onnxruntime") from exc
    return ort


class OnnxModel:
    """An ONNX model whose runtime (backend × precision) is chosen on first use.

    `selector` defaults to the process-wide one built from the settings (`backend`,
    `backend_pins`, `data_dir`); every run holds a slot of the shared thread budget.
    """

    def __init__(self, card: ModelCard, path: Path, intra_op_threads: int = 1, selector=None) -> None:
        self.card = card
        self.path = Path(path)
        self.intra_op_threads = intra_op_threads
        self._selector = selector
        self._runner: BudgetedRunner | None = None
        self.selection = None
        self._lock = threading.Lock()

    # -- runtime ---------------------------------------------------------------------------
    @property
    def loaded(self) -> bool:
        return self._runner is not None

    @property
    def backend(self) -> str | None:
        return self.selection.backend if self.selection else None

    @property
    def precision(self) -> str | None:
        return self.selection.precision if self.selection else None

    def runtime(self) -> dict[str, Any] | None:
        """What `/v1/models` shows: backend, precision, who chose it, speed and fidelity (None = not loaded)."""
        sel = self.selection
        if sel is None:
            return None
        return {"backend": sel.backend, "precision": sel.precision, "selected_by": sel.selected_by,
                "ms_per_frame": sel.ms, "fidelity": sel.fidelity, "threads": self.intra_op_threads}

    def runner(self) -> BudgetedRunner:
        if self._runner is None:
            with self._lock:
                if self._runner is None:
                    from app.inference import selection as sl

                    selector = self._selector or sl.default_selector()
                    digest = self.card.weights.sha256 if self.card.weights else None
                    resolved = selector.resolve(self.card, self.path, self.intra_op_threads, sha=digest)
                    self.selection = resolved.selection
                    self._runner = BudgetedRunner(resolved.runner)
        return self._runner

    def session(self):
        """The onnxruntime session when the selected backend is onnxruntime (else None)."""
        return getattr(self.runner().inner, "session", None)

    def run_tensor(self, x: np.ndarray) -> list[np.ndarray]:
        return self.runner().run(x)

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
