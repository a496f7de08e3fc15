"""Stateful pipeline stages of the diver-following system.

- `mdpm`: the MDPM tracker on the stage's input image. Params: `window` [w, h] (30, 30),
  `slide` (T, 15), `epsilon` (0.1), `intensity_range` ("auto" or "lo,hi"), `color_space`
  ("" | "rgb" | "hsv") + `color_lo` / `color_hi` (3 values), `pool` (p, 64), `delta` (75),
  `band` [1, 2] Hz, `nfft` (64), `sigma` (2), `max_jump` (4 windows; 0 = dense), `min_in_range`
  (1.0), `taper` (hann | none), `detrend` (linear | mean), `fps` (0 = the footage's
  frame rate: `Frame.fps`, else the median timestamp step, else 10). Outputs per frame:
  `detected`, `box` ([x, y, w, h] or null), `score`, `trajectory`, `spectrum`, `mdpm` (extra
  state) and `boxes` (the flipper window as a `diver-flippers` box when detected, for overlays).
- `follow-detect`: the detector of the `follow` pipeline, `detector` = "best" (default: the
  `divers` pipeline's model, best validation score in the cards, `detector.py`), a detect model
  id to pin it (e.g. "ddd", the dissertation's DDD) or "mdpm"; model params `mode` (DDD's single |
  multi), `score_threshold`, forwarded when the card has them; mdpm params as above. Outputs
  `boxes` and `detector` ({id, chosen}), + the mdpm outputs when detector = mdpm.
- `follow-servo`: reads `boxes`, picks the target (`label`: "auto" = best `diver*` box) and runs
  the PID servo (`servo.py`; flat params `yaw_kp`, `pitch_limit`, `surge_ki`, …,
  `target_size`, `min_confidence`, `lost_after`, …). Outputs `yaw`, `pitch`, `surge`, `state`,
  `follow` (search hint, errors, low-confidence run, target).
"""

from __future__ import annotations

from typing import Any

from app.frames import Frame
from app.inference.base import ParamError, coerce_like
from app.inference.card import OutputSpec
from app.pipeline.core import StageSpec
from app.systems.diver_following.detector import DetectorChoice, detector_params, resolve_detector
from app.systems.diver_following.mdpm import MDPMConfig, MDPMTracker
from app.systems.diver_following.servo import ServoConfig, ServoController, pick_target

MDPM_DEFAULTS: dict[str, Any] = {
    "window": [30, 30],
    "slide": 15,
    "epsilon": 0.1,
    "intensity_range": "auto",
    "color_space": "",
    "color_lo": [0.0, 0.0, 0.0],
    "color_hi": [255.0, 255.0, 255.0],
    "pool": 64,
    "delta": 75.0,
    "band": [1.0, 2.0],
    "nfft": 64,
    "sigma": 2.0,
    "max_jump": 4.0,
    "min_in_range": 1.0,
    "taper": "hann",
    "detrend": "linear",
    "fps": 0.0,
}
DETECT_DEFAULTS: dict[str, Any] = {"detector": "best", "mode": "single", "score_threshold": 0.5, **MDPM_DEFAULTS}
SERVO_DEFAULTS: dict[str, Any] = {**ServoConfig().flat(), "label": "auto"}


def _params(name: str, kind: str, defaults: dict[str, Any], given: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ParamError(f"stage {name!r} ({kind}) has no parameter(s) {unknown}; known: {sorted(defaults)}")
    return {k: coerce_like(defaults[k], given.get(k, v), f"{name}.{k}") for k, v in defaults.items()}


def mdpm_config(p: dict[str, Any]) -> MDPMConfig:
    rng = p["intensity_range"]
    if isinstance(rng, str) and rng.strip().lower() != "auto":
        try:
            rng = [float(v) for v in rng.strip("[]() ").replace(";", ",").split(",")]
        except ValueError:
            raise ParamError("intensity_range must be 'auto' or 'lo,hi'") from None
        if len(rng) != 2:
            raise ParamError("intensity_range must be 'auto' or 'lo,hi'")
    elif isinstance(rng, str):
        rng = "auto"
    color = None
    if p["color_space"]:
        color = {"space": p["color_space"], "lo": list(p["color_lo"]), "hi": list(p["color_hi"])}
    try:
        window: Any = tuple(int(v) for v in p["window"])  # any length: MDPMConfig checks it (ValueError)
        return MDPMConfig(
            window=window,
            slide=p["slide"],
            epsilon=p["epsilon"],
            intensity_range=rng,
            color_range=color,
            pool=p["pool"],
            delta=p["delta"],
            band=tuple(p["band"]),
            nfft=p["nfft"],
            sigma=p["sigma"],
            max_jump=p["max_jump"],
            min_in_range=p["min_in_range"],
            taper=p["taper"],
            detrend=p["detrend"],
        )
    except ValueError as exc:
        raise ParamError(f"mdpm: {exc}") from None


class FrameRate:
    """The footage's true frame rate: param > Frame.fps > median timestamp step > 10."""

    def __init__(self, fixed: float = 0.0) -> None:
        self.fixed = float(fixed)
        self.ts: list[float] = []

    def __call__(self, frame: Frame) -> float:
        if self.fixed > 0:
            return self.fixed
        if frame.fps and frame.fps > 0:
            return float(frame.fps)
        self.ts = (self.ts + [float(frame.timestamp)])[-31:]
        if len(self.ts) >= 2:
            import numpy as np

            d = np.diff(self.ts)
            d = d[d > 0]
            if len(d):
                return float(1.0 / np.median(d))
        return 10.0

    def reset(self) -> None:
        self.ts = []


MDPM_SPECS = {
    "detected": OutputSpec(
        name="detected", kind="scalar", dtype="bool", description="flipper motion detected (amplitude > δ)"
    ),
    "box": OutputSpec(
        name="box", kind="json", dtype="json", description="[x, y, w, h] flipper window (winner's last window)"
    ),
    "score": OutputSpec(
        name="score",
        kind="scalar",
        dtype="float32",
        value_range=(0, 1),
        description="min(1, band amplitude / 2δ); ≥ 0.5 ⇔ detected",
    ),
    "trajectory": OutputSpec(
        name="trajectory",
        kind="json",
        dtype="json",
        description="winning trajectory: [{frame, window, box}] over the last T frames",
    ),
    "spectrum": OutputSpec(
        name="spectrum",
        kind="json",
        dtype="json",
        description="{freqs, amplitudes, band, delta, peak_hz, peak_amplitude, pool_peaks}",
    ),
    "mdpm": OutputSpec(name="mdpm", kind="json", dtype="json", description="bootstrapping, windows in R, fps, grid"),
    "boxes": OutputSpec(name="boxes", kind="boxes", dtype="json", description='[{"label", "score", "box"}]'),
}
DETECTOR_SPEC = OutputSpec(
    name="detector",
    kind="json",
    dtype="json",
    description='the detector that made `boxes`: {"id", "chosen"} ("best: …" or "pinned")',
)


def mdpm_outputs(o: dict[str, Any], grid: tuple[int, int] | None) -> dict[str, Any]:
    boxes = [{"label": "diver-flippers", "score": o["score"], "box": o["box"]}] if o["detected"] else []
    return {
        "detected": o["detected"],
        "box": o["box"],
        "score": o["score"],
        "trajectory": o["trajectory"],
        "spectrum": o["spectrum"],
        "boxes": boxes,
        "mdpm": {
            "bootstrapping": o["bootstrapping"],
            "in_range": o["in_range"],
            "windows": o["windows"],
            "fps": o["fps"],
            "grid": list(grid) if grid else None,
        },
    }


def _image(frame: Frame, ctx: dict[str, Any], src: str, name: str):
    import numpy as np

    if src == "auto":
        src = ctx.get("__last_image__", "image")
    img = frame.image if src == "image" else ctx.get(src)
    if not isinstance(img, np.ndarray) or img.ndim != 3:
        raise ParamError(f"stage {name!r}: input {src!r} is not an image")
    return img


class MDPMStage:
    def __init__(self, spec: StageSpec, registry: Any = None) -> None:
        self.name = spec.name or "mdpm"
        self.input = spec.input
        self.params = _params(self.name, "mdpm", MDPM_DEFAULTS, spec.params)
        self.tracker = MDPMTracker(mdpm_config(self.params))
        self.rate = FrameRate(self.params["fps"])

    def output_specs(self) -> dict[str, OutputSpec]:
        return dict(MDPM_SPECS)

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]:
        img = _image(frame, ctx, self.input, self.name)
        try:
            o = self.tracker.step(img, self.rate(frame), frame.index)
        except ValueError as exc:
            raise ParamError(f"stage {self.name!r}: {exc}") from None
        return mdpm_outputs(o, getattr(self.tracker, "grid", None))

    def reset(self) -> None:
        self.tracker.reset()
        self.rate.reset()


class FollowDetectStage:
    def __init__(self, spec: StageSpec, registry: Any = None) -> None:
        self.name = spec.name or "follow-detect"
        self.input = spec.input
        p = _params(self.name, "follow-detect", DETECT_DEFAULTS, spec.params)
        if p["mode"] not in ("single", "multi"):
            raise ParamError(f"{self.name}.mode must be 'single' or 'multi'")
        self.registry = registry
        self.choice: DetectorChoice | None = None
        self.model_params: dict[str, Any] = {}
        if p["detector"] == "mdpm":
            self.tracker: MDPMTracker | None = MDPMTracker(mdpm_config(p))
        else:
            self.tracker = None
            try:
                self.choice = resolve_detector(registry, p["detector"])
                self.model_params = detector_params(registry.card(self.choice.id), p, set(spec.params))
            except ParamError as exc:
                raise ParamError(f"stage {self.name!r}: {exc}") from None
            p["detector"] = self.choice.id  # the resolved id: what the run uses (and prepares)
        self.params = p
        self.rate = FrameRate(p["fps"])

    def output_specs(self) -> dict[str, OutputSpec]:
        if self.tracker is not None:
            return dict(MDPM_SPECS)
        return {"boxes": MDPM_SPECS["boxes"], "detector": DETECTOR_SPEC}

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]:
        img = _image(frame, ctx, self.input, self.name)
        if self.tracker is not None:
            o = self.tracker.step(img, self.rate(frame), frame.index)
            return mdpm_outputs(o, getattr(self.tracker, "grid", None))
        assert self.choice is not None
        out = self.registry.get(self.choice.id).predict(img, **self.model_params)
        return {"boxes": out["boxes"], "detector": self.choice.as_dict()}

    def reset(self) -> None:
        if self.tracker is not None:
            self.tracker.reset()
        self.rate.reset()


class FollowServoStage:
    def __init__(self, spec: StageSpec, registry: Any = None) -> None:
        self.name = spec.name or "follow-servo"
        p = _params(self.name, "follow-servo", SERVO_DEFAULTS, spec.params)
        self.label = p.pop("label")
        try:
            self.controller = ServoController(ServoConfig.from_params({k: v for k, v in p.items()}))
        except ValueError as exc:
            raise ParamError(f"stage {self.name!r}: {exc}") from None

    def output_specs(self) -> dict[str, OutputSpec]:
        def s(n, kind, d, vr=None):
            return OutputSpec(
                name=n, kind=kind, dtype="float32" if kind == "scalar" else "json", value_range=vr, description=d
            )

        return {
            "yaw": s("yaw", "scalar", "yaw rate command, + = turn right", (-1, 1)),
            "pitch": s("pitch", "scalar", "pitch command, + = nose up", (-1, 1)),
            "surge": s("surge", "scalar", "forward speed command, + = forward", (-1, 1)),
            "state": OutputSpec(
                name="state", kind="json", dtype="str", description="idle | tracking | uncertain | lost"
            ),
            "follow": s("follow", "json", "search hint, errors, low-confidence run, target"),
        }

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]:
        boxes = ctx.get("boxes") or []
        if self.label == "auto":
            cands = [b for b in boxes if str(b.get("label", "")).startswith("diver")]
            target = max(cands, key=lambda b: float(b.get("score", 1.0))) if cands else None
        else:
            target = pick_target(boxes, self.label)
        cmd = self.controller.step(target, frame.width, frame.image.shape[0], t=frame.timestamp)
        return {
            "yaw": cmd["yaw"],
            "pitch": cmd["pitch"],
            "surge": cmd["surge"],
            "state": cmd["state"],
            "follow": {k: cmd[k] for k in ("search", "error", "low_confidence_run", "target")},
        }

    def reset(self) -> None:
        self.controller.reset()


#: Stage types of this system (registered by `app.systems.stage_types`).
STAGES = {"mdpm": MDPMStage, "follow-detect": FollowDetectStage, "follow-servo": FollowServoStage}
