"""Model and image assistance for the editor: enhanced views, pre-labels, SLIC superpixels,
optical-flow propagation to the next frame and keyframe interpolation.

Everything returns masks in the item's raw-frame pixel grid ``(H, W) uint8``, whatever size a
model works at, so annotating on an enhanced (or super-resolved) view never shifts the mask.
"""

from __future__ import annotations

from typing import Any, cast

import cv2
import numpy as np

from app.annotation.labels import conform
from app.annotation.service import AnnotationService, NotFound
from app.store.files import atomic_write_bytes


def _fit(arr: np.ndarray, w: int, h: int, nearest: bool = False) -> np.ndarray:
    if arr.shape[:2] == (h, w):
        return arr
    return cv2.resize(arr, (w, h), interpolation=cv2.INTER_NEAREST if nearest else cv2.INTER_AREA)


def _cache(svc: AnnotationService, item_id: str, key: str):
    it = svc.item(item_id)
    return svc.root / it.dataset_id / "cache" / item_id / key


def view_image(svc: AnnotationService, item_id: str, view: str = "raw") -> tuple[bytes, str]:
    """Bytes + media type of the item's image, raw or through an enhancement / SESR model."""
    it = svc.item(item_id)
    if view in ("", "raw"):
        p = svc.image_path(it)
        ext = p.suffix.lower().lstrip(".")
        return p.read_bytes(), {
            "jpg": "image/jpeg",
            "jpeg": "image/jpeg",
            "png": "image/png",
            "bmp": "image/bmp",
            "webp": "image/webp",
        }.get(ext, "application/octet-stream")
    cached = _cache(svc, item_id, f"view-{view}.jpg")
    if cached.is_file():
        return cached.read_bytes(), "image/jpeg"
    if svc.registry is None or view not in svc.registry:
        raise NotFound(f"view {view!r} is not a registered model")
    out = svc.registry.get(view).predict(svc.image_rgb(it))
    img = next((v for v in out.values() if isinstance(v, np.ndarray) and v.ndim == 3 and v.shape[-1] == 3), None)
    if img is None:
        raise NotFound(f"model {view!r} returns no image")
    if img.dtype != np.uint8:
        img = np.clip(img * (255.0 if img.max() <= 1.0 else 1.0), 0, 255).astype(np.uint8)
    img = _fit(img, it.width, it.height)
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])
    atomic_write_bytes(cached, buf.tobytes())
    return buf.tobytes(), "image/jpeg"


def views(svc: AnnotationService) -> list[dict]:
    out = [{"id": "raw", "name": "Raw frame"}]
    if svc.registry is not None:
        for task in ("enhance", "sesr"):
            out += [
                {"id": c.id, "name": getattr(c, "name", c.id) or c.id, "task": task} for c in svc.registry.cards(task)
            ]
    return out


def prelabel_models(svc: AnnotationService) -> list[dict]:
    if svc.registry is None:
        return []
    return [{"id": c.id, "task": t} for t in ("saliency", "segment", "sesr") for c in svc.registry.cards(t)]


#: the model task whose output fits an annotation task's labels
MODEL_TASK = {"suim": "segment", "suim5": "segment", "saliency": "saliency", "saliency-soft": "saliency"}


def default_prelabel_model(svc: AnnotationService, task: str) -> str | None:
    """The pre-label model for an annotation task: SUIM classes → a segmentation model (the registry's
    best measured one, else the first registered), saliency → a saliency model. None when none is."""
    reg = svc.registry
    kind = MODEL_TASK.get(task)
    if reg is None or kind is None:
        return None
    best = getattr(reg, "best", None)
    card = best(kind) if best is not None else None
    if card is None:
        cards = reg.cards(kind)
        card = cards[0] if cards else None
    return card.id if card is not None else None


def prelabel_defaults(svc: AnnotationService) -> dict[str, str | None]:
    return {task: default_prelabel_model(svc, task) for task in MODEL_TASK}


def prelabel(
    svc: AnnotationService,
    item_id: str,
    model_id: str | None = None,
    threshold: float = 0.5,
    class_value: int | None = None,
) -> np.ndarray:
    """A model's proposal for an item, in the dataset's label space (not saved). ``model_id`` None
    takes :func:`default_prelabel_model` for the dataset's task."""
    it = svc.item(item_id)
    ds = svc.dataset(it.dataset_id)
    if svc.registry is None:
        raise NotFound("no model registry")
    model_id = model_id or default_prelabel_model(svc, ds.task)
    if model_id is None:
        raise NotFound(f"no {MODEL_TASK.get(ds.task, ds.task)} model registered for a {ds.task} pre-label")
    out = svc.registry.get(model_id).predict(svc.image_rgb(it))
    seg = _labels_from_output(svc.registry.card(model_id), out)
    if seg is not None:
        seg = _fit(seg, it.width, it.height, nearest=True)
        if ds.task in ("suim", "suim5"):
            return conform(ds.task, seg)
        return np.where(seg > 0, 255, 0).astype(np.uint8)  # foreground of a segmenter as saliency
    sal = out.get("saliency")
    if sal is None:
        sal = next((v for v in out.values() if isinstance(v, np.ndarray) and v.ndim == 2), None)
    if sal is None:
        raise NotFound(f"model {model_id!r} gives no saliency or label map")
    sal = _fit(np.asarray(sal, np.float32), it.width, it.height)
    if sal.max() > 1.0:
        sal = sal / 255.0
    if ds.task == "saliency-soft":
        return np.clip(np.rint(sal * 255), 0, 255).astype(np.uint8)
    on = sal >= threshold
    if ds.task == "saliency":
        return np.where(on, 255, 0).astype(np.uint8)
    value = int(class_value if class_value is not None else 1)
    return np.where(on, value, 0).astype(np.uint8)


def _labels_from_output(card, out: dict) -> np.ndarray | None:
    """SUIM class indices ``(h, w) uint8`` from a segmentation model's ``mask`` output, or None.

    Accepts an index map, an RGB SUIM mask or per-class scores ``(h, w, C)`` (argmax); indices are
    mapped through the card's class codes (``classes`` on the output spec or in ``params``) when given.
    """
    from app.metrics.segmentation import SUIM_CODES, rgb_to_suim

    spec = next((o for o in card.outputs if o.kind == "mask"), None)
    if spec is None or spec.name not in out:
        return None
    arr = np.asarray(out[spec.name])
    codes = getattr(spec, "classes", None) or card.params.get("classes")
    if not (isinstance(codes, (list, tuple)) and all(isinstance(c, str) for c in codes)):
        codes = None  # a class *count* (SUIM-Net's `classes: 5|8` parameter) is no code list
    if arr.ndim == 3 and arr.shape[-1] == 3 and arr.dtype == np.uint8 and not codes:
        return rgb_to_suim(arr)
    if arr.ndim == 3:
        if arr.shape[-1] == 1:
            arr = (arr[..., 0] >= (0.5 if np.issubdtype(arr.dtype, np.floating) else 128)).astype(np.uint8)
        else:
            arr = np.argmax(arr, axis=-1)
    arr = arr.astype(np.int64)
    if codes:
        lut = np.array([SUIM_CODES.index(c) if c in SUIM_CODES else 0 for c in codes], np.uint8)
        return lut[np.clip(arr, 0, len(lut) - 1)]
    return np.clip(arr, 0, 7).astype(np.uint8)


def merge_proposal(
    current: np.ndarray,
    proposal: np.ndarray,
    classes: list[int] | None = None,
    region: tuple[int, int, int, int] | None = None,
    only_unlabelled: bool = False,
) -> np.ndarray:
    """``current`` with the accepted part of a pre-label ``proposal`` written over it.

    Accepted pixels: all (``classes`` None) or those the proposal gives one of ``classes``; inside
    ``region`` ``(x, y, w, h)`` when given; and only where ``current`` is background (0) with
    ``only_unlabelled``. Everything else keeps its existing label.
    """
    if current.shape != proposal.shape:
        raise ValueError(f"proposal is {proposal.shape[::-1]}, the mask is {current.shape[::-1]}")
    sel = np.ones(current.shape, bool) if classes is None else np.isin(proposal, np.asarray(classes, np.int64))
    if region is not None:
        x, y, w, h = (int(v) for v in region)
        if w <= 0 or h <= 0:
            raise ValueError("region needs a positive width and height")
        box = np.zeros_like(sel)
        box[max(0, y) : max(0, y + h), max(0, x) : max(0, x + w)] = True
        sel &= box
    if only_unlabelled:
        sel &= current == 0
    out = current.copy()
    out[sel] = proposal[sel]
    return out


def accept_prelabel(
    svc: AnnotationService,
    item_id: str,
    expected: int,
    model_id: str | None = None,
    threshold: float = 0.5,
    class_value: int | None = None,
    classes: list[int] | None = None,
    region: tuple[int, int, int, int] | None = None,
    only_unlabelled: bool = False,
    author: str = "anonymous",
):
    """Accept (all or part of) a pre-label: exactly one new version on top of head ``expected``
    (a stale ``expected`` raises Conflict, so an accept never overwrites a newer save)."""
    it = svc.item(item_id)
    model_id = model_id or default_prelabel_model(svc, svc.dataset(it.dataset_id).task)
    proposal = prelabel(svc, item_id, model_id, threshold, class_value)
    merged = merge_proposal(svc.mask(item_id), proposal, classes, region, only_unlabelled)
    part = "" if classes is None else ":classes=" + ",".join(str(int(c)) for c in classes)
    part += "" if region is None else ":region=" + ",".join(str(int(v)) for v in region)
    return svc.save_mask(item_id, merged, expected, author=author, tool=f"prelabel:{model_id}{part}")


def superpixels(
    svc: AnnotationService, item_id: str, n_segments: int = 600, compactness: float = 10.0, view: str = "raw"
) -> bytes:
    """SLIC labels of the item as a PNG whose RGB holds the 24-bit label (R low byte)."""
    n_segments = int(np.clip(n_segments, 16, 20000))
    key = f"slic-{view}-{n_segments}-{compactness:g}.png"
    cached = _cache(svc, item_id, key)
    if cached.is_file():
        return cached.read_bytes()
    from skimage.segmentation import slic

    it = svc.item(item_id)
    if view in ("", "raw"):
        img = svc.image_rgb(it)
    else:
        data, _ = view_image(svc, item_id, view)
        bgr = cast(np.ndarray, cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR))  # our own PNG
        img = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    scale = min(1.0, 640.0 / max(it.width, it.height))  # SLIC at ≤ 640 px, labels upsampled
    small = (
        cv2.resize(
            img, (max(1, round(it.width * scale)), max(1, round(it.height * scale))), interpolation=cv2.INTER_AREA
        )
        if scale < 1
        else img
    )
    lab = slic(small, n_segments=n_segments, compactness=compactness, start_label=0).astype(np.int32)
    lab = _fit(lab, it.width, it.height, nearest=True) if scale < 1 else lab
    rgb = np.stack([lab & 255, (lab >> 8) & 255, (lab >> 16) & 255], -1).astype(np.uint8)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    atomic_write_bytes(cached, buf.tobytes())
    return buf.tobytes()


def _gray_small(img: np.ndarray, scale: float) -> np.ndarray:
    g = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    return cv2.resize(g, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else g


def warp_mask(mask: np.ndarray, src_rgb: np.ndarray, dst_rgb: np.ndarray, soft: bool = False) -> np.ndarray:
    """Carry ``mask`` (on ``src_rgb``) onto ``dst_rgb`` with dense Farneback flow (dst → src, backward warp)."""
    h, w = dst_rgb.shape[:2]
    if src_rgb.shape[:2] != (h, w):
        src_rgb = cv2.resize(src_rgb, (w, h))
    scale = min(1.0, 480.0 / max(h, w))
    a, b = _gray_small(dst_rgb, scale), _gray_small(src_rgb, scale)
    flow: Any = cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 4, 21, 3, 5, 1.1, 0)
    if scale < 1:
        flow = cv2.resize(flow, (w, h), interpolation=cv2.INTER_LINEAR) / scale
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    return cv2.remap(
        mask,
        gx + flow[..., 0],
        gy + flow[..., 1],
        cv2.INTER_LINEAR if soft else cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_REPLICATE,
    )


def propagate(svc: AnnotationService, item_id: str, to_item: str | None = None) -> tuple[str, np.ndarray]:
    """The head mask of ``item_id`` warped onto the next item (or ``to_item``); returns (target id, mask)."""
    it = svc.item(item_id)
    nxt = svc.item(to_item) if to_item else svc.neighbour(item_id, +1)
    if nxt is None:
        raise NotFound(f"item {item_id} is the last of its dataset")
    ds = svc.dataset(it.dataset_id)
    m = warp_mask(svc.mask(item_id), svc.image_rgb(it), svc.image_rgb(nxt), soft=ds.task == "saliency-soft")
    return nxt.id, conform(ds.task, m)


def interpolate_masks(a: np.ndarray, b: np.ndarray, t: float, values: list[int], soft: bool = False) -> np.ndarray:
    """Shape interpolation between two keyframe masks at ``t`` in [0, 1].

    Per non-background class: both keyframe shapes are moved along the line between their
    centroids to the time-``t`` position, then their signed distance fields are blended; a pixel
    takes the class whose blended field is most inside (background where none is). Soft saliency
    masks blend linearly.
    """
    if soft:
        return np.clip(np.rint((1 - t) * a.astype(np.float32) + t * b.astype(np.float32)), 0, 255).astype(np.uint8)
    from scipy.ndimage import distance_transform_edt as edt

    h, w = a.shape

    def sdf(m: np.ndarray) -> np.ndarray:
        if not m.any():
            return np.full(m.shape, 1e6, np.float32)
        if m.all():
            return np.full(m.shape, -1e6, np.float32)
        return (edt(~m) - edt(m)).astype(np.float32)

    def shift(m: np.ndarray, dx: float, dy: float) -> np.ndarray:
        M = np.array([[1, 0, dx], [0, 1, dy]], np.float32)
        return cv2.warpAffine(m.astype(np.uint8), M, (w, h), flags=cv2.INTER_NEAREST) > 0

    out = np.zeros_like(a)
    best = np.full(a.shape, np.inf, np.float32)
    for v in values:
        if v == 0:
            continue
        ma, mb = a == v, b == v
        if not ma.any() and not mb.any():
            continue
        if ma.any() and mb.any():
            (ya, xa), (yb, xb) = np.argwhere(ma).mean(0), np.argwhere(mb).mean(0)
            ma = shift(ma, t * (xb - xa), t * (yb - ya))
            mb = shift(mb, -(1 - t) * (xb - xa), -(1 - t) * (yb - ya))
        s = (1 - t) * sdf(ma) + t * sdf(mb)
        sel = (s < 0) & (s < best)
        out[sel] = v
        best[sel] = s[sel]
    return out


def interpolate(svc: AnnotationService, from_item: str, to_item: str, author: str = "anonymous") -> list[str]:
    """Fill every item strictly between two keyframes (by sequence) with interpolated masks, saved as
    new versions (tool ``interpolate``); returns the ids written."""
    a, b = svc.item(from_item), svc.item(to_item)
    if a.dataset_id != b.dataset_id:
        raise ValueError("keyframes must belong to the same dataset")
    if a.seq > b.seq:
        a, b = b, a
    ds = svc.dataset(a.dataset_id)
    ma, mb = svc.mask(a.id), svc.mask(b.id)
    between = [it for it in svc.items(ds.id) if a.seq < it.seq < b.seq]
    values = [c["value"] for c in ds.classes]
    written = []
    for it in between:
        t = (it.seq - a.seq) / (b.seq - a.seq)
        m = interpolate_masks(ma, mb, t, values, soft=ds.task == "saliency-soft")
        if m.shape != (it.height, it.width):
            m = _fit(m, it.width, it.height, nearest=True)
        svc.save_mask(
            it.id, m, expected=svc.item(it.id).head_version, author=author, tool=f"interpolate:{a.id}..{b.id}"
        )
        written.append(it.id)
    return written
