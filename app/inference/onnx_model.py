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
from app.inference.backends.base import BudgetedRunner, MissingBackend, close_runner  # noqa: F401 - re-exported
from app.inference.base import ParamError, merge_params
from app.inference.card import ModelCard

#: values of the ``full_res`` parameter of tiled enhancers (see `with_full_res_param`)
FULL_RES_MODES = ("transfer", "tile")
#: largest output tile side of an any-size (``resize: none``) model: bounds activation memory
MAX_OUTPUT_TILE = 768


def full_res_eligible(card: ModelCard) -> bool:
    """A tiled same-size enhancer: can run once at network size + full-res transfer instead of tiling."""
    spec = card.inputs[0]
    return (
        card.kind == "onnx"
        and card.task == "enhance"
        and spec.resize == "tile"
        and bool(spec.network_size)
        and not getattr(card, "scale", None)
        and any(o.kind == "image" for o in card.outputs)
    )


def with_full_res_param(card: ModelCard) -> ModelCard:
    """Add ``full_res`` (``"transfer"`` default: one network-size run + edge-aware colour transfer,
    `app.systems.enhancement.transfer`; ``"tile"``: overlapping tiles) to an eligible card's params."""
    if not full_res_eligible(card) or "full_res" in card.params:
        return card
    return card.model_copy(update={"params": {**card.params, "full_res": "transfer"}})


def bounded_tile(card: ModelCard) -> int | None:
    """Input tile side for an any-size model whose outputs are all images or maps (SR, SESR): output
    tiles stay ≤ `MAX_OUTPUT_TILE`² so one run's activations are bounded whatever the frame size.
    None for fixed-size models and models with scalar outputs (a score cannot be tiled)."""
    spec = card.inputs[0]
    if spec.network_size or spec.resize != "none":
        return None
    if not card.outputs or any(o.kind not in ("image", "score_map", "mask") for o in card.outputs):
        return None
    scale = int(getattr(card, "scale", None) or 1)
    return max(64, min(256, MAX_OUTPUT_TILE // scale))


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
        self.card = with_full_res_param(card)
        self.path = Path(path)
        self.intra_op_threads = intra_op_threads
        self._selector = selector
        self._runner: BudgetedRunner | None = None
        self.selection: Any = None  # the backend Selection once resolved
        self._lock = threading.Lock()
        self._mem_mb: float | None = None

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

    def memory_mb(self) -> float:
        """Estimated memory of the open session: the RSS growth over its build and first run (floor:
        twice the weights file), used by the registry's eviction budget."""
        floor = 2.0 * (self.path.stat().st_size if self.path.is_file() else 0) / 2**20
        return max(floor, self._mem_mb or 0.0)

    def runtime(self) -> dict[str, Any] | None:
        """What `/v1/models` shows: backend, precision, who chose it, speed and fidelity (None = not loaded)."""
        sel = self.selection
        if sel is None:
            return None
        return {
            "backend": sel.backend,
            "precision": sel.precision,
            "selected_by": sel.selected_by,
            "ms_per_frame": sel.ms,
            "fidelity": sel.fidelity,
            "threads": self.intra_op_threads,
        }

    def runner(self) -> BudgetedRunner:
        """The runner, built on first use without ever waiting for a measurement: a pinned or cached
        choice is compiled at once; otherwise onnxruntime fp32 answers now and the selection runs in
        the background (`Selector.submit`), the chosen runner replacing it when it is done."""
        if self._runner is None:
            with self._lock:
                if self._runner is None:
                    from app.inference import selection as sl

                    selector = self._selector or sl.default_selector()
                    digest = self.card.weights.sha256 if self.card.weights else None
                    if getattr(selector, "background", False):
                        resolved = selector.resolve_now(
                            self.card, self.path, self.intra_op_threads, sha=digest, on_done=self._adopt
                        )
                    else:
                        resolved = selector.resolve(self.card, self.path, self.intra_op_threads, sha=digest)
                    self.selection = resolved.selection
                    self._runner = BudgetedRunner(resolved.runner)
        return self._runner

    def _adopt(self, resolved) -> None:
        """Swap in the runner the background selection chose (the interim one is dropped; calls in
        flight finish on it)."""
        with self._lock:
            if self._runner is None:  # closed meanwhile: nothing to swap
                return
            self.selection = resolved.selection
            if resolved.runner is not None:
                self._runner = BudgetedRunner(resolved.runner)

    def close(self) -> None:
        """Release the session (eviction); the next call builds it again (from the cached choice).
        The reference is dropped, not the session closed: a call in flight on another thread finishes
        on it and the memory goes back when that call returns."""
        from app.inference.backends.base import release_memory

        with self._lock:
            runner, self._runner = self._runner, None
        if runner is not None:
            del runner
            release_memory()

    def session(self):
        """The onnxruntime session when the selected backend is onnxruntime (else None)."""
        return getattr(self.runner().inner, "session", None)

    def run_tensor(self, x: np.ndarray) -> list[np.ndarray]:
        return self.runner().run(x)

    # -- image API -------------------------------------------------------------------------
    def predict(self, image: np.ndarray, **params: Any) -> dict[str, Any]:
        if self._mem_mb is None and self._runner is None:
            from app.inference.backends.base import rss_mb

            before = rss_mb()
            out = self._predict(image, **params)
            self._mem_mb = max(0.0, rss_mb() - before)
            return out
        return self._predict(image, **params)

    def _predict(self, image: np.ndarray, **params: Any) -> dict[str, Any]:
        check_rgb(image)
        if self.card.decoder is not None:
            return self._predict_decoded(image, merge_params(self.card, params))
        merge_params(self.card, params)  # validates names; networks take no runtime params yet
        spec = self.card.inputs[0]
        vr = spec.value_range
        size = spec.network_size or None
        img = image if spec.color_order == "RGB" else image[..., ::-1]

        def net(tile: np.ndarray) -> list[np.ndarray]:
            return [o[0] for o in self.run_tensor(pp.to_tensor(tile, vr))]

        mode = spec.resize if size else "none"
        net_size = size or (0, 0)  # read only when mode != 'none', i.e. when size is set
        h, w = img.shape[:2]
        if mode == "tile" and full_res_eligible(self.card):
            full_res = str(params.get("full_res", self.card.params.get("full_res", "transfer")))
            if full_res not in FULL_RES_MODES:
                raise ParamError(f"parameter {self.card.id}.full_res: {full_res!r} is not one of {FULL_RES_MODES}")
            if full_res == "transfer" and (w, h) != net_size:
                return self._predict_transfer(img, net_size, net)
        tile = bounded_tile(self.card) if mode == "none" else None
        if tile is not None and max(h, w) > tile:
            return self._predict_tiled_paste(img, tile, net)
        if mode == "none":
            raw = net(img)
        elif mode == "resize":
            raw = net(pp.resize(img, net_size))
            raw = [
                self._resize_chw(o, (w * self._out_scale(o, net_size), h * self._out_scale(o, net_size))) for o in raw
            ]
        elif mode == "letterbox":
            boxed, lb = pp.letterbox(img, net_size)
            raw = []
            for o in net(boxed):
                s = self._out_scale(o, net_size)
                hwc = pp.unletterbox(o.transpose(1, 2, 0), lb, s)
                raw.append(hwc.reshape(hwc.shape[0], hwc.shape[1], -1).transpose(2, 0, 1))
        elif mode == "tile":
            overlap = int(self.card.tile_overlap or 32)
            outs = pp.tiled_multi(img, net_size, lambda t: [o.transpose(1, 2, 0) for o in net(t)], overlap)
            raw = [o.transpose(2, 0, 1) for o in outs]
        else:  # pragma: no cover - validated by the card schema
            raise ValueError(mode)
        return self._decode(raw)

    def _predict_transfer(self, img: np.ndarray, size: tuple[int, int], net) -> dict[str, Any]:
        """One run at network size; image outputs carried to full size by the edge-aware affine
        colour transfer, other outputs resized."""
        from app.systems.enhancement.transfer import transfer

        h, w = img.shape[:2]
        low_in = pp.resize(img, size)
        low = self._decode(net(low_in))
        out: dict[str, Any] = {}
        for spec in self.card.outputs:
            v = low[spec.name]
            if spec.kind == "image" and isinstance(v, np.ndarray) and v.ndim == 3 and v.shape[2] == 3:
                out[spec.name] = transfer(img, low_in, v)
            elif isinstance(v, np.ndarray) and v.ndim >= 2:
                out[spec.name] = pp.resize(v, (w, h), cv2_nearest() if v.dtype == np.uint8 and v.ndim == 2 else None)
            else:
                out[spec.name] = v
        return out

    def _predict_tiled_paste(self, img: np.ndarray, tile: int, net) -> dict[str, Any]:
        """Any-size model on a large image: fixed tiles (overlap 16 px), each output decoded per tile and
        its centre pasted into a preallocated output (cut in the middle of each overlap), so memory is
        one tile's activations plus the final outputs — no full-size float accumulators."""
        h, w = img.shape[:2]
        ov = 16

        def even(length: int) -> int:  # fewest tiles ≤ `tile`, then the smallest size that covers evenly
            if length <= tile:
                return length
            n = -(-(length - ov) // (tile - ov))
            return min(tile, -(-(length - ov) // n) + ov)

        th, tw = even(h), even(w)
        ys, xs = pp.tile_starts(h, th, ov), pp.tile_starts(w, tw, ov)

        def cuts(starts: list[int], n: int, length: int) -> list[tuple[int, int]]:
            edges = [0] + [(starts[i + 1] + starts[i] + n) // 2 for i in range(len(starts) - 1)] + [length]
            return [(edges[i], edges[i + 1]) for i in range(len(starts))]

        cy, cx = cuts(ys, th, h), cuts(xs, tw, w)
        result: dict[str, Any] = {}
        for y, (y0, y1) in zip(ys, cy):
            for x, (x0, x1) in zip(xs, cx):
                dec = self._decode(net(np.ascontiguousarray(img[y : y + th, x : x + tw])))
                for name, v in dec.items():
                    s = max(1, round(v.shape[0] / th))
                    if name not in result:
                        result[name] = np.empty((h * s, w * s) + v.shape[2:], v.dtype)
                    result[name][y0 * s : y1 * s, x0 * s : x1 * s] = v[
                        (y0 - y) * s : (y1 - y) * s, (x0 - x) * s : (x1 - x) * s
                    ]
        return result

    @staticmethod
    def _out_scale(o: np.ndarray, size: tuple[int, int]) -> int:
        return max(1, round(o.shape[-1] / size[0]))

    @staticmethod
    def _resize_chw(o: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        hwc = pp.resize(np.ascontiguousarray(o.transpose(1, 2, 0)).astype(np.float32), size)
        return hwc.reshape(hwc.shape[0], hwc.shape[1], -1).transpose(2, 0, 1)

    def _predict_decoded(self, image: np.ndarray, params: dict[str, Any]) -> dict[str, Any]:
        """A card with a named decoder (`app.inference.decoders`): its `prepare` builds the network
        input (default: the card's resize + value range), the runner runs it, its `decode` gives the outputs.
        A card with `tta` whose param ``tta`` is on runs every augmentation (`app.inference.tta`, one
        run each: batch 1) and hands the decoder the mean of the outputs instead of one run's."""
        from app.inference.decoders import DecodeInput, get_decoder

        dec = get_decoder(self.card.decoder or "")
        if dec.prepare is not None:
            x, context = dec.prepare(image, self.card, params)
        else:
            spec = self.card.inputs[0]
            img = image if spec.color_order == "RGB" else image[..., ::-1]
            size = spec.network_size
            x, context = pp.to_tensor(pp.resize(img, size) if size else img, spec.value_range), {}
        x = np.ascontiguousarray(x, np.float32)
        tta = self.card.tta
        if tta is not None and params.get("tta"):
            from app.inference.tta import augmented

            raw = augmented(self.run_tensor, x, tta.flip, tta.scales)
        else:
            raw = self.run_tensor(x)
        return dec.decode(raw, self.card, DecodeInput(image, params, context))

    def _decode(self, raw: list[np.ndarray]) -> dict[str, Any]:
        outputs: dict[str, Any] = {}
        for pos, spec in enumerate(self.card.outputs):
            t = raw[spec.onnx_index(pos)]
            post = spec.post
            if post == "sigmoid":
                t = 1.0 / (1.0 + np.exp(-t))
            if spec.kind == "image":
                outputs[spec.name] = pp.from_tensor(t, spec.value_range or (0.0, 1.0))
            elif spec.kind == "score_map":
                outputs[spec.name] = np.clip(t[0], 0.0, 1.0).astype(np.float32)
            elif spec.kind == "mask" and post == "argmax":
                outputs[spec.name] = np.argmax(t, axis=0).astype(np.uint8)
            elif spec.kind == "scalar":
                outputs[spec.name] = float(np.asarray(t).reshape(-1)[0])
            else:
                outputs[spec.name] = t
        return outputs


def cv2_nearest() -> int:
    import cv2

    return cv2.INTER_NEAREST
