"""Per-model backend selection: measured speed under a fidelity floor, cached per machine.

For one ONNX model (its card and file):

1. **Pins first.** ``Settings.backend_pins[model_id]`` (``"openvino:bf16"``, ``"openvino"``,
   ``"onnxruntime:int8"`` …) or the global ``Settings.backend`` (``auto`` | ``onnxruntime`` |
   ``openvino``). A pin with a precision is used as is (``selected_by = "pin"``); a pin naming
   only a backend restricts the automatic choice to it. An unknown name is an `UnknownBackend`
   error; a pinned backend that is not installed is a `MissingBackend` error naming the extra.
2. **Cache.** The choice is stored in ``<data_dir>/engine/selection.json`` under a key made of the
   CPU (model name, speed flags such as ``avx2 avx512_vnni avx512_bf16 amx_bf16``, core count), the
   threads, the model file's sha256, the backend versions and the restriction. A changed model
   file (sha256) or a new runtime re-measures.
3. **Measure.** Every available backend × precision (`app.inference.backends.candidates`) is
   compiled, timed on the model's own input size (card ``inputs[0].network_size``; median after
   warm-up) and compared with the fp32 onnxruntime reference on calibration images (frames of the
   sample footage and the sample stills, cropped to the input size; int8 is calibrated on a
   disjoint subset). Fidelity per output: PSNR over the output's value range for images and other
   tensors (floor: card ``fidelity_floor_db``, default 45 dB; the worst image counts), max abs diff
   for score maps and un-argmaxed masks (card ``max_abs_diff``, default 0.02), label agreement for
   argmax masks (card ``mask_agreement_floor``, default 0.999).
4. **Choose** the fastest combination meeting every floor; the reference always qualifies, so the
   fallback is onnxruntime fp32 (``selected_by = "default"`` when it was the only candidate).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import statistics
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.core.paths import SAMPLE_MEDIA_DIR
from app.inference import backends as bk
from app.inference import preprocess as pp
from app.inference.backends.base import MissingBackend, Runner, UnknownBackend
from app.inference.card import ModelCard

log = logging.getLogger(__name__)

DEFAULT_FLOOR_DB = 45.0
DEFAULT_MAX_ABS_DIFF = 0.02
DEFAULT_MASK_AGREEMENT = 0.999
DEFAULT_SIZE = (256, 256)
ROOT = Path(__file__).resolve().parents[2]
SAMPLE_DIR = SAMPLE_MEDIA_DIR
CACHE_VERSION = 1
_CACHE_LOCK = threading.Lock()
_MEASURE_LOCK = threading.Lock()  # one measurement at a time per process (concurrent ones skew timings)


# -- calibration images ----------------------------------------------------------------------
def _crop_to(img: np.ndarray, size: tuple[int, int], pos: float = 0.5) -> np.ndarray:
    """Resize so `img` covers `size = (w, h)` (aspect kept), then crop at relative position `pos`."""
    w, h = size
    ih, iw = img.shape[:2]
    s = max(w / iw, h / ih)
    nw, nh = max(w, math.ceil(iw * s)), max(h, math.ceil(ih * s))
    img = pp.resize(img, (nw, nh))
    x0, y0 = int((nw - w) * pos), int((nh - h) * pos)
    return np.ascontiguousarray(img[y0 : y0 + h, x0 : x0 + w])


def _synthetic(size: tuple[int, int], n: int) -> list[np.ndarray]:
    """Smooth water-coloured scenes, only when no sample media is on disk."""
    w, h = size
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    out = []
    for i in range(n):
        base = 0.5 + 0.25 * np.sin(xx / (5 + i)) * np.cos(yy / (4 + i)) + 0.15 * rng.random((h, w))
        att = np.array([0.25 + 0.05 * i % 0.3, 0.7, 0.85], np.float32)
        veil = np.array([0.05, 0.35, 0.45], np.float32)
        img = np.stack([base, base * 0.9, base * 0.8], 2) * att + veil * (1 - att)
        out.append(np.clip(img * 255, 0, 255).astype(np.uint8))
    return out


def calibration_images(size: tuple[int, int], n: int = 12, sample_dir: Path | None = None) -> list[np.ndarray]:
    """`n` RGB uint8 images of `size = (w, h)`: sample stills and evenly spaced frames of the sample
    clip (``sample_media/``), cropped at varying positions; synthetic scenes if none is on disk."""
    from app.media import open_media, read_image

    sample_dir = Path(sample_dir or SAMPLE_DIR)
    sources: list[np.ndarray] = []
    stills = sorted((sample_dir / "stills").glob("*/*.jpg")) + sorted((sample_dir / "stills").glob("*/*.png"))
    for p in stills[: max(1, n // 2)]:
        try:
            sources.append(read_image(p))
        except Exception as exc:  # noqa: BLE001 - a bad sample only shrinks the set
            log.debug("calibration still %s skipped: %s", p, exc)
    clip = sample_dir / "rov_sample.mp4"
    if clip.is_file() and len(sources) < n:
        try:
            with open_media(clip) as src:
                k = n - len(sources)
                for j in range(k):
                    sources.append(src.read(int((j + 0.5) * len(src) / k)))
        except Exception as exc:  # noqa: BLE001 - an unreadable clip only shrinks the set (as a bad sample)
            log.debug("calibration clip %s skipped: %s", clip, exc)
    if not sources:
        return _synthetic(size, n)
    positions = (0.5, 0.0, 1.0, 0.25, 0.75)
    # interleave stills and frames so both halves of a split see both kinds
    half = len(sources) // 2
    order = [x for pair in zip(sources[:half], sources[half:]) for x in pair] + sources[2 * half :]
    return [_crop_to(img, size, positions[i % len(positions)]) for i, img in enumerate(order[:n])]


def model_size(card: ModelCard) -> tuple[int, int]:
    """The size a model is measured and calibrated at: its network size; for any-size models the
    card's ``selection_size``, else half the input tile it runs on (`onnx_model.bounded_tile`: 48² for
    an 8× SR model — a 384² output; the full 768² tile already needs ~150 MB per 64-channel
    activation and seconds per run on two cores), else 256²."""
    spec = card.inputs[0]
    if spec.network_size:
        return tuple(int(v) for v in spec.network_size)  # type: ignore[return-value]
    size = getattr(card, "selection_size", None)
    if size:
        return tuple(size)
    from app.inference.onnx_model import bounded_tile

    tile = bounded_tile(card)
    return (max(32, tile // 2),) * 2 if tile else DEFAULT_SIZE


def to_tensors(card: ModelCard, images: Sequence[np.ndarray]) -> list[np.ndarray]:
    spec = card.inputs[0]
    vr = spec.value_range
    out = []
    for img in images:
        if spec.color_order == "BGR":
            img = img[..., ::-1]
        elif spec.color_order == "GRAY":
            img = np.round(img.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)).astype(np.uint8)
        out.append(pp.to_tensor(np.ascontiguousarray(img), vr))
    return out


# -- fidelity --------------------------------------------------------------------------------
def psnr(ref: np.ndarray, out: np.ndarray, peak: float) -> float:
    mse = float(np.mean((ref.astype(np.float64) - out.astype(np.float64)) ** 2))
    if mse <= 0:
        return float("inf")
    return 10.0 * math.log10(peak * peak / mse)


def _sigmoid(t: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-t))


def floors(card: ModelCard) -> dict[str, float]:
    return {
        "fidelity_floor_db": float(getattr(card, "fidelity_floor_db", None) or DEFAULT_FLOOR_DB),
        "max_abs_diff": float(getattr(card, "max_abs_diff", None) or DEFAULT_MAX_ABS_DIFF),
        "mask_agreement_floor": float(getattr(card, "mask_agreement_floor", None) or DEFAULT_MASK_AGREEMENT),
    }


def fidelity(card: ModelCard, refs: Sequence[list[np.ndarray]], outs: Sequence[list[np.ndarray]]) -> dict[str, Any]:
    """Compare candidate outputs `outs[i]` with reference outputs `refs[i]` (i = image)."""
    fl = floors(card)
    per: dict[str, dict[str, Any]] = {}
    ok = True
    specs = [] if card.decoder else list(card.outputs)  # a decoder's outputs are not the raw tensors
    n_out = len(refs[0]) if refs else 0
    for idx in range(n_out):
        spec = next((s for pos, s in enumerate(specs) if s.onnx_index(pos) == idx), None)
        name = spec.name if spec else f"output{idx}"
        kind = spec.kind if spec else "tensor"
        post = getattr(spec, "post", None) if spec else None
        r_all = [r[idx] for r in refs]
        o_all = [o[idx] for o in outs]
        if any(r.shape != o.shape for r, o in zip(r_all, o_all)):
            per[name] = {"error": "shape mismatch", "ok": False}
            ok = False
            continue
        if post == "sigmoid":
            r_all, o_all = [_sigmoid(r) for r in r_all], [_sigmoid(o) for o in o_all]
        if kind == "mask" and post == "argmax":
            agree = min(float(np.mean(np.argmax(r, 1) == np.argmax(o, 1))) for r, o in zip(r_all, o_all))
            good = agree >= fl["mask_agreement_floor"]
            per[name] = {"mask_agreement": round(agree, 6), "floor": fl["mask_agreement_floor"], "ok": good}
        elif kind in ("score_map", "mask"):
            diff = max(float(np.max(np.abs(r.astype(np.float64) - o))) for r, o in zip(r_all, o_all))
            good = diff <= fl["max_abs_diff"]
            per[name] = {"max_abs_diff": round(diff, 6), "floor": fl["max_abs_diff"], "ok": good}
        else:
            if kind == "image":
                lo, hi = tuple(spec.value_range or (0.0, 1.0))  # type: ignore[union-attr]
                peaks = [float(hi - lo)] * len(r_all)
            else:
                peaks = [float(np.ptp(r)) or 1.0 for r in r_all]
            vals = [psnr(r, o, p) for r, o, p in zip(r_all, o_all, peaks)]
            worst = min(vals)
            good = worst >= fl["fidelity_floor_db"]
            per[name] = {
                "psnr_db": _num(worst),
                "psnr_db_mean": _num(statistics.fmean([v for v in vals if math.isfinite(v)] or [float("inf")])),
                "floor": fl["fidelity_floor_db"],
                "ok": good,
            }
        ok = ok and good
    return {"ok": ok, "outputs": per}


def _num(v: float) -> float | None:
    return None if not math.isfinite(v) else round(v, 2)


# -- timing ----------------------------------------------------------------------------------
def time_runner(
    runner: Runner, x: np.ndarray, repeats: int = 10, warmup: int = 2, budget_s: float | None = None
) -> dict[str, float]:
    """Median ms of `repeats` runs after `warmup`; with `budget_s`, stop early once that much time
    was spent (at least 3 timed runs) so a first-use selection of a heavy model stays short."""
    for _ in range(max(0, warmup)):
        runner.run(x)
    ts: list[float] = []
    start = time.perf_counter()
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        runner.run(x)
        ts.append((time.perf_counter() - t0) * 1000.0)
        if budget_s is not None and len(ts) >= 3 and time.perf_counter() - start > budget_s:
            break
    return {"ms": round(statistics.median(ts), 3), "ms_min": round(min(ts), 3), "repeats": len(ts)}


def measured_on() -> str:
    """Where a measurement was taken: CPU model, speed flags, cores and the load average (shared
    machines: a timing under load is not an idle figure)."""
    import os

    cpu: dict[str, Any] = bk.cpu_info()
    try:
        load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not on Linux/macOS
        load = "n/a"
    return (
        f"measured on {cpu.get('model') or 'unknown CPU'} ({' '.join(cpu.get('flags') or []) or 'no speed flags'}, "
        f"{cpu.get('cpus')} CPUs), load average {load}"
    )


# -- results ---------------------------------------------------------------------------------
@dataclass
class Selection:
    model_id: str
    backend: str
    precision: str
    selected_by: str  # auto | pin | default
    sha256: str
    ms: float | None = None
    fidelity: dict[str, Any] | None = None
    table: list[dict[str, Any]] = field(default_factory=list)
    key: str = ""
    cached: bool = False
    note: str = ""

    @property
    def spec(self) -> str:
        return f"{self.backend}:{self.precision}"

    def public(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("key", None)
        return d


@dataclass
class Resolved:
    selection: Selection
    runner: Runner


class _Lazy:
    """Calibration tensors computed once, only when something needs them (int8 compile)."""

    def __init__(self, fn) -> None:
        self.fn = fn
        self._v = None

    def __call__(self):
        if self._v is None:
            self._v = self.fn()
        return self._v


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            h.update(block)
    return h.hexdigest()


class Selector:
    """Runs and caches the selection; one per process is enough (`default_selector()`)."""

    def __init__(
        self,
        data_dir: Path | None = None,
        backend: str = "auto",
        pins: dict[str, str] | None = None,
        repeats: int = 10,
        warmup: int = 2,
        n_calib: int = 4,
        n_eval: int = 2,
        time_budget_s: float | None = 2.0,
        deadline_s: float | None = 20.0,
        background: bool = False,
        sample_dir: Path | None = None,
        extra_backends: Sequence[bk.Backend] = (),
    ) -> None:
        """`time_budget_s`: timing per candidate; `deadline_s`: the whole measurement of one model —
        candidates not started by then are reported as skipped (the reference always runs).
        `background`: `OnnxModel` answers with onnxruntime fp32 at once and the measurement runs in
        the background worker (`submit`, `selection_state`)."""
        self.data_dir = Path(data_dir) if data_dir is not None else Path(tempfile.gettempdir()) / "seascope-engine"
        self.backend = (backend or "auto").lower()
        self.pins = dict(pins or {})
        self.repeats, self.warmup = repeats, warmup
        self.n_calib, self.n_eval = n_calib, n_eval
        self.time_budget_s = time_budget_s
        self.deadline_s = deadline_s
        self.background = background
        self._states: dict[str, str] = {}
        self._queue: list[tuple] = []
        self._qcond = threading.Condition()
        self._worker: threading.Thread | None = None
        self.sample_dir = sample_dir
        self.extra_backends = list(extra_backends)  # tests inject fakes here
        if self.backend != "auto":
            bk.parse(self.backend)  # validate early: clear error for a typo

    @classmethod
    def from_settings(cls, settings=None) -> Selector:
        if settings is None:
            from app.core.config import get_settings

            settings = get_settings()
        return cls(
            data_dir=Path(settings.data_dir) / "engine",
            backend=getattr(settings, "backend", "auto"),
            pins=getattr(settings, "backend_pins", {}) or {},
            background=True,
            sample_dir=Path(settings.sample_media).parent if getattr(settings, "sample_media", None) else None,
        )

    # -- paths ---------------------------------------------------------------------------
    @property
    def cache_path(self) -> Path:
        return self.data_dir / "selection.json"

    @property
    def quant_dir(self) -> Path:
        return self.data_dir / "quantized"

    def _load(self) -> dict[str, Any]:
        try:
            raw = json.loads(self.cache_path.read_text(encoding="utf-8"))
            return raw if raw.get("version") == CACHE_VERSION else {"version": CACHE_VERSION, "models": {}}
        except (OSError, ValueError):
            return {"version": CACHE_VERSION, "models": {}}

    def _save(self, raw: dict[str, Any]) -> None:
        from app.store.files import atomic_write_json

        self.cache_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.cache_path, raw)

    def cached(self, model_id: str) -> dict[str, Any] | None:
        return self._load()["models"].get(model_id)

    # -- candidates ----------------------------------------------------------------------
    def _restriction(self, card: ModelCard) -> tuple[str | None, str | None, str]:
        """(family, precision, selected_by) from the per-model pin, else the global setting."""
        pin = self.pins.get(card.id)
        if pin:
            name, precision = bk.parse(pin)
            return name, precision, "pin"
        if self.backend != "auto":
            name, precision = bk.parse(self.backend)
            return name, precision, "pin"
        return None, None, "auto"

    def candidates(self, family: str | None) -> list[bk.Backend]:
        found = bk.candidates(family)
        found += [b for b in self.extra_backends if (family is None or b.name == family) and b.available()]
        return found

    def key(self, card: ModelCard, sha: str, threads: int, family: str | None, cands: Sequence[bk.Backend]) -> str:
        blob = {
            "cpu": bk.cpu_info(),
            "threads": threads,
            "sha256": sha,
            "family": family,
            "size": model_size(card),
            "floors": floors(card),
            "backends": sorted(f"{bk.spec(b)}={b.version()}" for b in cands),
        }
        return hashlib.sha256(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:32]

    # -- the work ------------------------------------------------------------------------
    def _images(self, card: ModelCard) -> tuple[list[np.ndarray], list[np.ndarray]]:
        imgs = calibration_images(model_size(card), self.n_calib + self.n_eval, self.sample_dir)
        calib = imgs[0::2][: self.n_calib] + imgs[1::2][self.n_eval :]
        evals = imgs[1::2][: self.n_eval]
        return to_tensors(card, calib), to_tensors(card, evals)

    def measure(
        self,
        card: ModelCard,
        path: Path,
        threads: int,
        cands: Sequence[bk.Backend],
        sha: str = "",
        repeats: int | None = None,
    ) -> list[dict[str, Any]]:
        """Compile, time and check every candidate; rows in candidate order (reference first)."""
        """Bounded: tensors at `model_size` (never the full frame), `n_calib` + `n_eval` images, each
        timed run holds a slot of the shared thread budget (a background selection queues behind live
        inference instead of oversubscribing the cores), every candidate's session is closed as soon as
        it has been measured, and candidates not started within `deadline_s` are skipped."""
        from app.inference.backends.base import BudgetedRunner, close_runner

        t_start = time.perf_counter()
        calib_t, eval_t = self._images(card)
        calibration = _Lazy(lambda: calib_t)
        ref = bk.make("onnxruntime", "fp32").compile(path, threads)
        ref_b = BudgetedRunner(ref)
        refs, t_runs = [], []
        for x in eval_t:
            t0 = time.perf_counter()
            refs.append(ref_b.run(x))
            t_runs.append(time.perf_counter() - t0)
        t_run = min(t_runs)  # one forward pass at the measurement size, seconds
        rows: list[dict[str, Any]] = []
        repeats = repeats or self.repeats
        warmup = self.warmup if t_run < 0.25 else 1  # a slow model is warm after one run
        # what each candidate costs at least: eval + warm-up + 3 timed runs (+ int8 calibration passes)
        needs = [
            t_run * (3 if bk.spec(b) == bk.REFERENCE else len(eval_t) + warmup + 3)
            + (2 * t_run * len(calib_t) if b.precision == "int8" else 0)
            for b in cands
        ]
        for n_done, b in enumerate(cands):
            row: dict[str, Any] = {"backend": b.name, "precision": b.precision, "version": b.version()}
            via = getattr(b, "int8_via", None)  # OpenVINO only
            if via and b.precision == "int8":
                row["int8_via"] = via
            is_ref = bk.spec(b) == bk.REFERENCE and b.__class__.__name__ == "OrtBackend"
            budget_s = self.time_budget_s
            if self.deadline_s is not None:
                left = self.deadline_s - (time.perf_counter() - t_start)
                need = needs[n_done]
                if not is_ref and rows and need > left:
                    row.update(
                        ok=False,
                        skipped=f"selection deadline of {self.deadline_s:g} s: needs ≈ {need:.1f} s, "
                        f"{max(0.0, left):.1f} s left",
                    )
                    rows.append(row)
                    continue
                # time beyond the 3 timed runs: an equal share of what the remaining candidates leave
                share = max(0.0, left - sum(needs[n_done:])) / max(1, len(cands) - n_done)
                budget_s = share if budget_s is None else min(budget_s, share)
            runner = None
            try:
                t0 = time.perf_counter()
                runner = (
                    ref
                    if is_ref
                    else b.compile(path, threads, calibration=calibration, cache_dir=self.quant_dir, tag=sha)
                )
                row["compile_s"] = round(time.perf_counter() - t0, 3)
                budgeted = BudgetedRunner(runner)
                outs = [budgeted.run(x) for x in eval_t]
                row["fidelity"] = fidelity(card, refs, outs)
                del outs
                row.update(time_runner(budgeted, eval_t[0], repeats, 0 if is_ref else warmup, budget_s))
                row["ok"] = bool(row["fidelity"]["ok"])
            except Exception as exc:  # noqa: BLE001 - a failing candidate is reported, not fatal
                log.warning("backend %s failed for %s: %s", bk.spec(b), card.id, exc)
                row["error"] = f"{type(exc).__name__}: {exc}"
                row["ok"] = False
            finally:
                if runner is not None and runner is not ref:
                    close_runner(runner)  # released as soon as it has been measured
                runner = None
            rows.append(row)
        del refs
        close_runner(ref)
        return rows

    @staticmethod
    def choose(rows: Sequence[dict[str, Any]], margin: float = 0.05) -> dict[str, Any] | None:
        """The fastest row meeting the floors; within `margin` of it, the higher precision wins
        (then the earlier candidate: onnxruntime before OpenVINO), so timing noise never trades
        fidelity for nothing."""
        good = [r for r in rows if r.get("ok") and r.get("ms") is not None]
        if not good:
            return None
        fastest = min(r["ms"] for r in good)
        near = [r for r in good if r["ms"] <= fastest * (1 + margin)]
        rank = {"fp32": 0, "fp16": 1, "bf16": 1, "int8": 2}
        return min(near, key=lambda r: (rank.get(r["precision"], 3), good.index(r)))

    def lookup(
        self, card: ModelCard, path: Path, threads: int = 1, sha: str | None = None, force: bool = False
    ) -> Selection | None:
        """The choice without measuring: a pin, the cached entry, or the reference when it is the only
        candidate. None when a measurement is needed."""
        path = Path(path)
        sha = sha or file_sha256(path)
        family, precision, by = self._restriction(card)
        if family is not None:
            bk.require(family)
        if family and precision:  # fully pinned: no measurement
            return Selection(card.id, family, precision, "pin", sha, note="pinned in settings")
        cands = self.candidates(family)
        if not cands:
            raise MissingBackend(f"no backend can run {card.id!r} here")
        key = self.key(card, sha, threads, family, cands)
        with _CACHE_LOCK:
            raw = self._load()
            entry = raw["models"].get(card.id)
            if entry and not force:
                if entry.get("sha256") != sha:
                    log.info(
                        "model %s changed (sha256 %s… → %s…): re-selecting backend",
                        card.id,
                        str(entry.get("sha256"))[:12],
                        sha[:12],
                    )
                elif entry.get("key") == key:
                    return Selection(**{**entry, "cached": True})
        if len(cands) == 1 and bk.spec(cands[0]) == bk.REFERENCE:
            return Selection(
                card.id,
                "onnxruntime",
                "fp32",
                "default" if by == "auto" else by,
                sha,
                key=key,
                note="only onnxruntime fp32 is available here",
            )
        return None

    def select(
        self, card: ModelCard, path: Path, threads: int = 1, force: bool = False, sha: str | None = None
    ) -> Selection:
        """The choice for this model on this machine (cached unless `force`); no runner is built."""
        path = Path(path)
        sha = sha or file_sha256(path)
        found = self.lookup(card, path, threads, sha, force)
        if found is not None:
            if found.selected_by == "pin" and not found.key:
                return found
            if found.cached:
                return found
            sel = found
        else:
            family, _precision, by = self._restriction(card)
            cands = self.candidates(family)
            key = self.key(card, sha, threads, family, cands)
            with _MEASURE_LOCK:
                rows = self.measure(card, path, threads, cands, sha)
            best = self.choose(rows)
            if best is None:  # the reference failed too: fall back to it anyway and say so
                sel = Selection(
                    card.id,
                    "onnxruntime",
                    "fp32",
                    "default",
                    sha,
                    table=rows,
                    key=key,
                    note="no candidate met the fidelity floor",
                )
            else:
                sel = Selection(
                    card.id,
                    best["backend"],
                    best["precision"],
                    by,
                    sha,
                    ms=best["ms"],
                    fidelity=best.get("fidelity"),
                    table=rows,
                    key=key,
                )
            sel.note = (sel.note + "; " if sel.note else "") + measured_on()
        with _CACHE_LOCK:
            raw = self._load()
            raw["models"][card.id] = {k: v for k, v in asdict(sel).items() if k != "cached"}
            # the tables stay small: rows keep timing and fidelity, never tensors
            try:
                self._save(raw)
            except OSError as exc:  # read-only data dir: the choice still holds for this process
                log.warning("could not cache backend selection in %s: %s", self.cache_path, exc)
        return sel

    def _backend(self, name: str, precision: str) -> bk.Backend:
        for b in self.extra_backends:
            if b.name == name and b.precision == precision:
                return b
        return bk.make(name, precision)

    def resolve(self, card: ModelCard, path: Path, threads: int = 1, sha: str | None = None) -> Resolved:
        """Select (or read the pin / cache) and compile the runner."""
        sel = self.select(card, path, threads, sha=sha)
        b = self._backend(sel.backend, sel.precision)
        if not b.available():
            if sel.selected_by == "pin":
                raise MissingBackend(
                    f"model {card.id!r} is pinned to {sel.spec}, which cannot run here"
                    + (f": {bk.EXTRAS[sel.backend]}" if sel.backend in bk.EXTRAS else "")
                )
            sel = Selection(card.id, "onnxruntime", "fp32", "default", sel.sha256, note=f"{sel.spec} unavailable")
            b = bk.make("onnxruntime", "fp32")
        calib = _Lazy(lambda: self._images(card)[0])
        runner = b.compile(Path(path), threads, calibration=calib, cache_dir=self.quant_dir, tag=sel.sha256)
        return Resolved(sel, runner)

    # -- background selection ----------------------------------------------------------------
    def selection_state(self, model_id: str) -> str | None:
        """``"pending"`` (queued), ``"measuring"``, ``"done"``, ``"failed"``, or None (never asked)."""
        return self._states.get(model_id)

    def cancel_pending(self) -> list[str]:
        """Drop the queued (not yet started) selections, e.g. at shutdown; the one measuring finishes
        (bounded by `deadline_s`), and so do the hand-overs to its other model objects. The dropped
        models keep their interim onnxruntime fp32 runner; their selection is queued again when their
        session is next built (after an eviction or a restart). Returns the ids dropped."""
        with self._qcond:
            keep = [item for item in self._queue if self._states.get(item[0].id) == "measuring"]
            dropped = sorted({item[0].id for item in self._queue} - {item[0].id for item in keep})
            self._queue[:] = keep
            for mid in dropped:
                if self._states.get(mid) == "pending":
                    del self._states[mid]
        return dropped

    def resolve_now(
        self, card: ModelCard, path: Path, threads: int = 1, sha: str | None = None, on_done=None
    ) -> Resolved:
        """A runner without waiting: the pinned / cached choice compiled now, or onnxruntime fp32 now
        (``selected_by = "interim"``) with the measurement queued in the background; `on_done(Resolved)`
        receives the chosen runner then (``runner = None`` when fp32 stays the choice)."""
        path = Path(path)
        sha = sha or file_sha256(path)
        found = self.lookup(card, path, threads, sha)
        if found is not None:
            self._states[card.id] = "done"
            return self.resolve(card, path, threads, sha=sha)
        interim = Selection(
            card.id,
            "onnxruntime",
            "fp32",
            "interim",
            sha,
            note="backend selection running in the background; onnxruntime fp32 until it is done",
        )
        runner = bk.make("onnxruntime", "fp32").compile(path, threads)
        self.submit(card, path, threads, sha, on_done)
        return Resolved(interim, runner)

    def submit(self, card: ModelCard, path: Path, threads: int = 1, sha: str | None = None, on_done=None) -> str:
        """Queue one model's selection for the background worker (one model at a time); returns its state."""
        with self._qcond:
            state = self._states.get(card.id)
            if state in ("pending", "measuring"):
                if on_done is not None:  # a second model object for the same id: tell it too
                    self._queue.append((card, Path(path), threads, sha, on_done, True))
                    self._qcond.notify()
                return state
            self._states[card.id] = "pending"
            self._queue.append((card, Path(path), threads, sha, on_done, False))
            if self._worker is None or not self._worker.is_alive():
                self._worker = threading.Thread(target=self._work, name="backend-selection", daemon=True)
                self._worker.start()
            self._qcond.notify()
        return "pending"

    def _work(self) -> None:
        while True:
            with self._qcond:
                if not self._queue:
                    self._qcond.wait(timeout=30)
                    if not self._queue:
                        self._worker = None
                        return
                card, path, threads, sha, on_done, follower = self._queue.pop(0)
            try:
                if not follower:
                    self._states[card.id] = "measuring"
                    sel = self.select(card, path, threads, sha=sha)
                else:
                    sel = self.select(card, path, threads, sha=sha)  # cached by now
                self._states[card.id] = "done"
                if on_done is not None:
                    runner: Any = None  # None: the interim runner stays
                    if sel.spec != bk.REFERENCE or sel.selected_by == "pin":
                        runner = self.resolve(card, path, threads, sha=sha).runner
                    on_done(Resolved(sel, runner))
            except Exception:  # logged; the interim fp32 runner keeps serving
                log.exception("background backend selection failed for %s", card.id)
                self._states[card.id] = "failed"
            finally:
                bk.release_memory()

    def wait(self, model_id: str, timeout: float = 60.0) -> str | None:
        """Block until `model_id`'s selection is no longer pending or measuring (tests, CLI)."""
        t_end = time.monotonic() + timeout
        while self._states.get(model_id) in ("pending", "measuring") and time.monotonic() < t_end:
            time.sleep(0.05)
        return self._states.get(model_id)


_default: Selector | None = None
_default_lock = threading.Lock()


def default_selector() -> Selector:
    global _default
    with _default_lock:
        if _default is None:
            _default = Selector.from_settings()
        return _default


def set_default_selector(selector: Selector | None) -> None:
    global _default
    with _default_lock:
        _default = selector


def selection_state(model_id: str) -> str | None:
    """The process-wide selector's state for `model_id` (see `Selector.selection_state`)."""
    return default_selector().selection_state(model_id)


__all__ = [
    "MissingBackend",
    "Resolved",
    "Selection",
    "Selector",
    "UnknownBackend",
    "calibration_images",
    "default_selector",
    "fidelity",
    "selection_state",
    "floors",
    "model_size",
    "psnr",
    "set_default_selector",
    "time_runner",
    "to_tensors",
]
