"""BBox-reactive visual servo for diver following (dissertation Ch. 2 'Field Experiments and
Feasibility Analysis'; Islam, Fulton, Sattar, JFR 2019): tracking-by-detection, the controller
brings the observed box of the target diver to the image centre and keeps it at a set size.

Sign conventions (image x to the right, y down; commands normalised to [−1, 1] before saturation):
- **yaw** > 0 = turn right (clockwise seen from above). Error e_yaw = (cx − W/2) / (W/2):
  a diver right of centre gives a positive yaw command.
- **pitch** > 0 = nose up. Error e_pitch = (H/2 − cy) / (H/2): a diver above centre gives a
  positive pitch command.
- **surge** > 0 = forward. The box size is the distance proxy: s = sqrt(w·h / (W·H));
  e_surge = (target_size − s) / target_size: a small (far) diver gives a positive surge, a diver
  closer than the set size gives a negative (back-off) command, bounded by `surge_limits`.
Each axis has its own PID (`kp`, `ki`, `kd`, output `limit` = saturation, `i_limit` = anti-windup
bound of the integral term), stepped with the real time between frames (dt).

Confidence handling: a detection counts when its score ≥ `min_confidence` (default 0.5). A run of
low-confidence / missing detections first puts the controller in `uncertain` (it keeps servoing on
a low-confidence box when one exists, as the field system did, else coasts: last commands decayed
by `coast_decay` per frame, integrators frozen); after `lost_after` consecutive such frames
(default 27, the run after which the dissertation's robot lost its diver) the state becomes
`lost`: surge 0, pitch 0, integrators reset, and a search behaviour — yaw at `search_yaw` toward
the side where the diver was last seen (`search` hint "yaw-left"/"yaw-right"; "hover" when it was
never seen). States: `idle` (nothing seen yet), `tracking`, `uncertain`, `lost`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from app.core.values import Boxes


@dataclass
class PIDGains:
    kp: float = 1.0
    ki: float = 0.0
    kd: float = 0.0
    limit: float = 1.0  #: |output| saturation
    i_limit: float = 1.0  #: |integral| bound (anti-windup)


class PID:
    """Textbook PID with output saturation and a clamped integrator."""

    def __init__(self, gains: PIDGains) -> None:
        self.g = gains
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.prev: float | None = None

    def step(self, error: float, dt: float, integrate: bool = True) -> float:
        g = self.g
        if integrate and dt > 0:
            self.integral = float(np.clip(self.integral + error * dt, -g.i_limit, g.i_limit))
        deriv = 0.0 if self.prev is None or dt <= 0 else (error - self.prev) / dt
        self.prev = error
        out = g.kp * error + g.ki * self.integral + g.kd * deriv
        return float(np.clip(out, -g.limit, g.limit))


@dataclass
class ServoConfig:
    # defaults tuned in the closed-loop simulation (bench.simulate_follow: 10 Hz commands, a robot
    # with 40°/s yaw rate, 25°/s pitch rate, 0.8 m/s surge at command ±1, 70° HFOV)
    yaw: PIDGains = field(default_factory=lambda: PIDGains(3.0, 1.0, 0.1, 1.0, 0.5))
    pitch: PIDGains = field(default_factory=lambda: PIDGains(2.5, 0.5, 0.0, 1.0, 0.5))
    surge: PIDGains = field(default_factory=lambda: PIDGains(2.0, 0.5, 0.0, 1.0, 1.0))
    surge_limits: tuple[float, float] = (-0.3, 1.0)  #: (max back-off, max forward)
    target_size: float = 0.3  #: desired sqrt(box area / image area)
    min_confidence: float = 0.5
    lost_after: int = 27
    coast_decay: float = 0.8
    search_yaw: float = 0.3
    label: str = "diver"  #: which box label is the target

    @classmethod
    def from_params(cls, params: dict[str, Any] | None) -> ServoConfig:
        """Flat params (`yaw_kp`, `pitch_limit`, `surge_ki`, `min_confidence`, …) → config."""
        cfg = cls()
        for k, v in (params or {}).items():
            axis, _, name = k.partition("_")
            if axis in ("yaw", "pitch", "surge") and name in PIDGains.__dataclass_fields__:
                setattr(getattr(cfg, axis), name, float(v))
            elif k in cls.__dataclass_fields__ and k not in ("yaw", "pitch", "surge"):
                cur = getattr(cfg, k)
                setattr(cfg, k, tuple(float(x) for x in v) if isinstance(cur, tuple) else type(cur)(v))
            else:
                raise ValueError(f"unknown servo parameter {k!r}")
        if cfg.target_size <= 0 or cfg.lost_after < 1 or not 0 <= cfg.min_confidence <= 1:
            raise ValueError("target_size > 0, lost_after >= 1 and min_confidence in [0, 1] required")
        return cfg

    def flat(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for axis in ("yaw", "pitch", "surge"):
            for k, v in asdict(getattr(self, axis)).items():
                out[f"{axis}_{k}"] = v
        for k in ("surge_limits", "target_size", "min_confidence", "lost_after", "coast_decay", "search_yaw", "label"):
            v = getattr(self, k)
            out[k] = list(v) if isinstance(v, tuple) else v
        return out


def box_errors(
    box: list[float] | tuple[float, ...], width: int, height: int, target_size: float
) -> tuple[float, float, float]:
    """(e_yaw, e_pitch, e_surge) of an [x, y, w, h] box (see the module docstring for signs)."""
    x, y, w, h = (float(v) for v in box)
    cx, cy = x + w / 2, y + h / 2
    e_yaw = (cx - width / 2) / (width / 2)
    e_pitch = (height / 2 - cy) / (height / 2)
    size = float(np.sqrt(max(w, 0) * max(h, 0) / (width * height)))
    e_surge = (target_size - size) / target_size
    return float(e_yaw), float(e_pitch), float(e_surge)


def pick_target(boxes: list[dict[str, Any]] | Boxes | None, label: str) -> dict[str, Any] | None:
    """The highest-scoring box with `label` (any label when label is ''); `boxes` in the JSON format
    `[{"label", "score", "box": [x, y, w, h]}]` or as `Boxes`. Returns the JSON form of the winner."""
    if isinstance(boxes, Boxes):
        boxes = [dict(b) for b in boxes.to_json()]
    cands = [b for b in boxes or [] if not label or b.get("label") == label]
    return max(cands, key=lambda b: float(b.get("score", 1.0))) if cands else None


class ServoController:
    """Stateful follower: `step(target, width, height, t)` per frame → command dict."""

    def __init__(self, cfg: ServoConfig | None = None) -> None:
        self.cfg = cfg or ServoConfig()
        self.pids = {a: PID(getattr(self.cfg, a)) for a in ("yaw", "pitch", "surge")}
        self.reset()

    def reset(self) -> None:
        for p in self.pids.values():
            p.reset()
        self.state = "idle"
        self.low_run = 0
        self.last_t: float | None = None
        self.last_cmd = {"yaw": 0.0, "pitch": 0.0, "surge": 0.0}
        self.last_seen_side = 0.0
        self.frames = 0

    def _servo(self, box, width, height, dt) -> tuple[dict[str, float], tuple[float, float, float]]:
        c = self.cfg
        e = box_errors(box, width, height, c.target_size)
        cmd = {
            "yaw": self.pids["yaw"].step(e[0], dt),
            "pitch": self.pids["pitch"].step(e[1], dt),
            "surge": self.pids["surge"].step(e[2], dt),
        }
        cmd["surge"] = float(np.clip(cmd["surge"], c.surge_limits[0], c.surge_limits[1]))
        if abs(e[0]) > 1e-6:
            self.last_seen_side = float(np.sign(e[0]))
        return cmd, e

    def step(
        self, target: dict[str, Any] | None, width: int, height: int, t: float | None = None, dt: float | None = None
    ) -> dict[str, Any]:
        """One control step.

        Args:
            target: `{"box": [x, y, w, h], "score": s}` (pixels) or None (no detection).
            width, height: image size. t: frame time (s) — dt is derived from it; or pass `dt`.
        Returns:
            `{"yaw", "pitch", "surge", "state", "search", "error", "low_confidence_run", "target"}`.
        """
        c = self.cfg
        if dt is None:
            dt = 0.0 if t is None or self.last_t is None else max(0.0, float(t) - self.last_t)
            if t is not None:
                self.last_t = float(t)
        if dt == 0.0 and self.frames > 0:
            dt = 0.1
        self.frames += 1
        score = float(target.get("score", 1.0)) if target else 0.0
        good = target is not None and score >= c.min_confidence
        err = None
        search = None
        if good:
            assert target is not None  # (good implies a target)
            self.low_run = 0
            if self.state == "lost":
                for p in self.pids.values():
                    p.reset()
            cmd, err = self._servo(target["box"], width, height, dt)
            self.state = "tracking"
        else:
            self.low_run += 1
            if self.state == "idle":
                cmd = {"yaw": 0.0, "pitch": 0.0, "surge": 0.0}
                search = "hover"
            elif self.low_run >= c.lost_after:
                if self.state != "lost":
                    for p in self.pids.values():
                        p.reset()
                self.state = "lost"
                side = self.last_seen_side
                cmd = {"yaw": c.search_yaw * (side if side else 1.0), "pitch": 0.0, "surge": 0.0}
                search = "yaw-right" if side >= 0 else "yaw-left"
            else:
                self.state = "uncertain"
                if target is not None:
                    cmd, err = self._servo(target["box"], width, height, dt)
                else:
                    cmd = {k: v * c.coast_decay for k, v in self.last_cmd.items()}
        self.last_cmd = dict(cmd)
        return {
            "yaw": round(cmd["yaw"], 5),
            "pitch": round(cmd["pitch"], 5),
            "surge": round(cmd["surge"], 5),
            "state": self.state,
            "search": search,
            "error": None if err is None else [round(v, 5) for v in err],
            "low_confidence_run": self.low_run,
            "target": None
            if target is None
            else {"box": [float(v) for v in target["box"]], "score": score, "label": target.get("label")},
        }


def controller_state(ctrl: ServoController) -> dict[str, Any]:
    """JSON-able controller state (for stateless REST clients that carry it between calls)."""
    return {
        "state": ctrl.state,
        "low_run": ctrl.low_run,
        "last_t": ctrl.last_t,
        "last_cmd": dict(ctrl.last_cmd),
        "last_seen_side": ctrl.last_seen_side,
        "frames": ctrl.frames,
        "pid": {a: {"integral": p.integral, "prev": p.prev} for a, p in ctrl.pids.items()},
    }


def load_controller_state(ctrl: ServoController, st: dict[str, Any] | None) -> ServoController:
    if not st:
        return ctrl
    try:
        ctrl.state = str(st.get("state", "idle"))
        if ctrl.state not in ("idle", "tracking", "uncertain", "lost"):
            raise ValueError(ctrl.state)
        ctrl.low_run = int(st.get("low_run", 0))
        ctrl.last_t = None if st.get("last_t") is None else float(st["last_t"])
        ctrl.last_cmd = {k: float(st.get("last_cmd", {}).get(k, 0.0)) for k in ("yaw", "pitch", "surge")}
        ctrl.last_seen_side = float(st.get("last_seen_side", 0.0))
        ctrl.frames = int(st.get("frames", 0))
        for a, p in ctrl.pids.items():
            d = (st.get("pid") or {}).get(a) or {}
            p.integral = float(d.get("integral", 0.0))
            p.prev = None if d.get("prev") is None else float(d["prev"])
    except (TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"invalid controller state: {exc}") from None
    return ctrl
