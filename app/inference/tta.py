"""Test-time augmentation (TTA) of a fixed-size dense-prediction network, declared by a card's `tta`
field (:class:`app.inference.card.TtaSpec`) and run by `OnnxModel` before the card's decoder.

The network input ``x`` is the decoder's prepared ``(1, C, h, w)`` tensor at the card's network size;
every network output must be a dense map ``(1, K, h, w)`` aligned with it (e.g. class probabilities).
Each augmentation is one geometric view of ``x``; its outputs are mapped back to the base grid
``(h, w)`` and the views are averaged (the mean of the probabilities, not of the labels):

- ``scales`` — the view is ``x`` resized to ``(s·w, s·h)`` (bilinear). The network's input shape is
  fixed, so a view larger than the network size (s > 1: objects look bigger) is covered by
  overlapping network-size windows blended with linear ramps (`preprocess.tiled_multi`, overlap
  32 px; 1.25 and 1.5 → 2 × 2 windows at 320 × 240), and a smaller one (s < 1: more context per
  receptive field) is padded by reflection to the network size and cropped back. The outputs are
  resized back to ``(w, h)`` (bilinear). ``s = 1`` is the plain run.
- ``flip`` — every scale is also run on the horizontally mirrored view, whose outputs are mirrored back.

Cost: one network run per view and window: ``(1 + flip) × Σ_s windows(s)`` runs (`runs_per_frame`).
The ONNX graphs have a fixed batch of 1, so the runs are sequential.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import cv2
import numpy as np

from app.inference import preprocess as pp

Net = Callable[[np.ndarray], list[np.ndarray]]  #: (1, C, h, w) float32 → outputs (1, K, h, w)
#: overlap in pixels of the network-size windows that cover an up-scaled view
WINDOW_OVERLAP = 32


def windows(scale: float, size: tuple[int, int], overlap: int = WINDOW_OVERLAP) -> int:
    """Network runs one view at ``scale`` takes for a network of ``size = (w, h)``."""
    w, h = size
    sw, sh = _scaled(scale, size)
    ov = min(overlap, w // 2, h // 2)
    return len(pp.tile_starts(max(sh, h), h, ov)) * len(pp.tile_starts(max(sw, w), w, ov))


def runs_per_frame(flip: bool, scales: Sequence[float], size: tuple[int, int]) -> int:
    """Network runs of one TTA prediction (every view and window)."""
    return (2 if flip else 1) * sum(windows(s, size) for s in scales)


def _scaled(scale: float, size: tuple[int, int]) -> tuple[int, int]:
    w, h = size
    return max(1, round(w * scale)), max(1, round(h * scale))


def _hwc_outputs(raw: list[np.ndarray], h: int, w: int) -> list[np.ndarray]:
    """Network outputs `(1, K, h, w)` → float32 `(h, w, K)`; anything else is refused."""
    out = []
    for i, o in enumerate(raw):
        a = np.asarray(o)
        if a.ndim != 4 or a.shape[0] != 1 or a.shape[2:] != (h, w):
            raise ValueError(
                f"test-time augmentation needs dense outputs (1, K, {h}, {w}) aligned with the "
                f"input; output {i} is {a.shape}"
            )
        out.append(np.ascontiguousarray(a[0].transpose(1, 2, 0), np.float32))
    return out


def _view(net: Net, img: np.ndarray, scale: float) -> list[np.ndarray]:
    """Outputs `(h, w, K)` of one view: ``img`` `(h, w, C)` at ``scale``, mapped back to `(h, w)`."""
    h, w = img.shape[:2]

    def run(tile: np.ndarray) -> list[np.ndarray]:
        th, tw = tile.shape[:2]
        return _hwc_outputs(net(np.ascontiguousarray(tile.transpose(2, 0, 1)[None], np.float32)), th, tw)

    if scale == 1.0:
        return run(img)
    sw, sh = _scaled(scale, (w, h))
    scaled = cv2.resize(img, (sw, sh), interpolation=cv2.INTER_LINEAR if scale > 1 else cv2.INTER_AREA)
    scaled = scaled.reshape(sh, sw, -1)
    outs = pp.tiled_multi(scaled, (w, h), run, WINDOW_OVERLAP)
    back = []
    for o in outs:
        k = o.shape[2]
        r = cv2.resize(np.ascontiguousarray(o), (w, h), interpolation=cv2.INTER_LINEAR)
        back.append(r.reshape(h, w, k))
    return back


def augmented(net: Net, x: np.ndarray, flip: bool = False, scales: Sequence[float] = (1.0,)) -> list[np.ndarray]:
    """The mean over the views (every scale, each also mirrored when ``flip``) of ``net``'s outputs,
    as ``(1, K, h, w)`` float32 on the grid of ``x`` `(1, C, h, w)` (see the module docstring)."""
    x = np.asarray(x, np.float32)
    if x.ndim != 4 or x.shape[0] != 1:
        raise ValueError(f"test-time augmentation runs one image (1, C, h, w), got {x.shape}")
    if not scales:
        raise ValueError("test-time augmentation needs at least one scale")
    img = np.ascontiguousarray(x[0].transpose(1, 2, 0))
    acc: list[np.ndarray] | None = None
    n = 0
    for s in scales:
        for mirrored in (False, True) if flip else (False,):
            outs = _view(net, np.ascontiguousarray(img[:, ::-1]) if mirrored else img, float(s))
            if mirrored:
                outs = [o[:, ::-1] for o in outs]
            acc = outs if acc is None else [a + o for a, o in zip(acc, outs)]
            n += 1
    assert acc is not None
    return [np.ascontiguousarray((a / n).transpose(2, 0, 1)[None], np.float32) for a in acc]
