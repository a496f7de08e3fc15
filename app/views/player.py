"""The player view (one per browser client): media + pipeline selection, play/pause, frame step,
seek slider, speed, fps readout, original / processed / side-by-side / split-slider views,
per-stage timings and the UIQM of original vs processed.

The frame is shown as the viewport background; all work runs in this client's player thread,
callbacks only change state (viser-examples style).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.frames import Frame
from app.media import open_media
from app.pipeline.outputs import IMAGE_KINDS
from app.render.compare import as_rgb, fit_to_aspect, label, side_by_side, split_view

VIEWS = ("split", "side-by-side", "processed", "original")
SPEEDS = ("0.25", "0.5", "1", "2", "4")
NONE = "(none)"


@dataclass
class PlayerState:
    media_id: str | None = None
    pipeline: str = NONE
    output: str | None = None
    view: str = "split"
    split: float = 0.5
    index: int = 0
    playing: bool = False
    speed: float = 1.0
    uiqm: bool = True
    dirty: bool = True
    stop: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)


def compose(original: np.ndarray, processed: np.ndarray | None, view: str, split: float,
            names: tuple[str, str] = ("original", "processed")) -> np.ndarray:
    """What the viewport shows for a view mode (pure; tested). Labels sit in the bottom corners,
    clear of the control panel and notifications."""
    h = original.shape[0]
    bottom = h - 10
    if processed is None or view == "original":
        return label(original, names[0], org=(8, bottom))
    if view == "processed":
        p = as_rgb(processed)
        return label(p, names[1], org=(8, p.shape[0] - 10))
    if view == "side-by-side":
        sbs = label(side_by_side(original, processed), names[0], org=(8, bottom))
        return label(sbs, names[1], org=(original.shape[1] + 12, bottom))
    out = label(split_view(original, processed, split), names[0], org=(8, bottom))
    return label(out, names[1], org=(max(8, out.shape[1] - 11 * len(names[1]) - 8), bottom))


def draw_roi(shown: np.ndarray, box: tuple[int, int, int, int], view: str, frame_w: int, gap: int = 4) -> np.ndarray:
    """Outline the zoomed RoI (frame pixels) on the shown image; both halves in side-by-side."""
    import cv2

    out = shown.copy()
    x, y, w, h = box
    offsets = [0, frame_w + gap] if view == "side-by-side" else [0]
    for dx in offsets:
        cv2.rectangle(out, (x + dx, y), (x + dx + w, y + h), (255, 220, 0), 2)
    return out


@dataclass(frozen=True)
class ViewGeometry:
    """How the shown frame maps onto the viewport (for pointer → frame-pixel mapping)."""

    framed_w: int
    framed_h: int
    x0: int
    y0: int
    view: str
    frame_w: int
    frame_h: int
    gap: int = 4

    def to_frame(self, u: float, v: float) -> tuple[float, float]:
        """Viewport position (0..1, OpenCV convention) → frame pixel (x, y), clipped to the frame."""
        x = u * self.framed_w - self.x0
        y = v * self.framed_h - self.y0
        if self.view == "side-by-side" and x >= self.frame_w + self.gap:
            x -= self.frame_w + self.gap  # the right half shows the same pixels, processed
        return float(np.clip(x, 0, self.frame_w)), float(np.clip(y, 0, self.frame_h))

    def box(self, a: tuple[float, float], b: tuple[float, float]) -> tuple[int, int, int, int]:
        """Viewport rectangle corners → `(x, y, w, h)` in frame pixels."""
        (x0, y0), (x1, y1) = self.to_frame(*a), self.to_frame(*b)
        xa, xb = sorted((x0, x1))
        ya, yb = sorted((y0, y1))
        return int(round(xa)), int(round(ya)), max(1, int(round(xb - xa))), max(1, int(round(yb - ya)))


class Player:
    def __init__(self, client, services, default_media: str | None) -> None:
        self.client = client
        self.svc = services
        self.state = PlayerState(media_id=default_media)
        self._src = None
        self._src_id: str | None = None
        self._run = None
        self._run_key: tuple | None = None
        self.last_shown: dict[str, Any] = {}
        self.geometry: ViewGeometry | None = None
        self.roi_box: tuple[int, int, int, int] | None = None
        self.current: tuple[int, np.ndarray] | None = None
        self.build()
        self._thread = threading.Thread(target=self._loop, name=f"player-{client.client_id}", daemon=True)
        self._thread.start()

    # -- GUI ---------------------------------------------------------------------------------
    def build(self) -> None:
        gui = self.client.gui
        st = self.state
        media = self.svc.media.list()
        media_opts = [f"{m.id} · {m.filename}" for m in media] or [NONE]
        initial = next((o for o in media_opts if o.startswith(str(st.media_id))), media_opts[0])
        st.media_id = initial.split(" · ")[0] if initial != NONE else None
        pipelines = [NONE] + [p for p in self.svc.pipelines.ids()]
        st.pipeline = "gw-clahe" if "gw-clahe" in pipelines else NONE

        with gui.add_folder("Player"):
            self.gui_media = gui.add_dropdown("Media", media_opts, initial_value=initial)
            self.gui_pipeline = gui.add_dropdown("Pipeline", pipelines, initial_value=st.pipeline,
                                                 hint="model or pipeline applied to each frame")
            self.gui_output = gui.add_dropdown("Output", ["(auto)"], initial_value="(auto)")
            self.gui_view = gui.add_dropdown("View", VIEWS, initial_value=st.view)
            self.gui_split = gui.add_slider("Split", 0.0, 1.0, 0.01, st.split)
            n = self._frame_count()
            self.gui_frame = gui.add_slider("Frame", 0, max(1, n - 1), 1, 0)
            self.gui_play = gui.add_button("Play", icon="player-play")
            self.gui_steps = gui.add_button_group("Step", ["First", "Prev", "Next", "Last"])
            self.gui_speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1")
            self.gui_uiqm = gui.add_checkbox("UIQM readout", st.uiqm)
            self.gui_status = gui.add_markdown("…")
            self.gui_timings = gui.add_markdown("")

        @self.gui_media.on_update
        def _(_e) -> None:
            with st.lock:
                st.media_id = None if self.gui_media.value == NONE else self.gui_media.value.split(" · ")[0]
                st.index, st.dirty = 0, True
            self.gui_frame.max = max(1, self._frame_count() - 1)
            self.gui_frame.value = 0

        @self.gui_pipeline.on_update
        def _(_e) -> None:
            with st.lock:
                st.pipeline, st.output, st.dirty = self.gui_pipeline.value, None, True

        @self.gui_output.on_update
        def _(_e) -> None:
            with st.lock:
                st.output = None if self.gui_output.value == "(auto)" else self.gui_output.value
                st.dirty = True

        @self.gui_view.on_update
        def _(_e) -> None:
            with st.lock:
                st.view, st.dirty = self.gui_view.value, True
            self.gui_split.visible = st.view == "split"

        @self.gui_split.on_update
        def _(_e) -> None:
            with st.lock:
                st.split, st.dirty = float(self.gui_split.value), True

        @self.gui_frame.on_update
        def _(_e) -> None:
            with st.lock:
                if int(self.gui_frame.value) != st.index:
                    st.index, st.dirty = int(self.gui_frame.value), True

        @self.gui_play.on_click
        def _(_e) -> None:
            with st.lock:
                st.playing = not st.playing
            self.gui_play.label = "Pause" if st.playing else "Play"
            self.gui_play.icon = "player-pause" if st.playing else "player-play"

        @self.gui_steps.on_click
        def _(_e) -> None:
            n = self._frame_count()
            with st.lock:
                st.playing = False
                st.index = {"First": 0, "Prev": st.index - 1, "Next": st.index + 1, "Last": n - 1}[self.gui_steps.value]
                st.index = int(np.clip(st.index, 0, max(0, n - 1)))
                st.dirty = True
            self.gui_play.label, self.gui_play.icon = "Play", "player-play"
            self.gui_frame.value = st.index

        @self.gui_speed.on_update
        def _(_e) -> None:
            with st.lock:
                st.speed = float(self.gui_speed.value)

        @self.gui_uiqm.on_update
        def _(_e) -> None:
            with st.lock:
                st.uiqm, st.dirty = bool(self.gui_uiqm.value), True

    def refresh_media(self) -> None:
        opts = [f"{m.id} · {m.filename}" for m in self.svc.media.list()] or [NONE]
        self.gui_media.options = opts
        if self.gui_media.value not in opts:
            self.gui_media.value = opts[0]

    # -- work --------------------------------------------------------------------------------
    def _source(self):
        mid = self.state.media_id
        if mid != self._src_id:
            if self._src is not None:
                self._src.close()
            self._src, self._src_id = None, mid
            row = self.svc.media.get(mid) if mid else None
            if row is not None:
                self._src = open_media(row.path)
        return self._src

    def _frame_count(self) -> int:
        row = self.svc.media.get(self.state.media_id) if self.state.media_id else None
        return row.frame_count if row else 1

    def _pipeline_run(self):
        key = (self.state.pipeline,)
        if key != self._run_key:
            self._run_key = key
            self._run = None if self.state.pipeline == NONE else self.svc.pipelines.build(self.state.pipeline)
            names = [n for n, s in (self._run.specs.items() if self._run else []) if s.kind in IMAGE_KINDS]
            self.gui_output.options = ["(auto)"] + names
            self.gui_output.value = "(auto)"
        return self._run

    def render_once(self) -> dict[str, Any]:
        """Decode, process and show the current frame; returns what was shown (for tests/HUD)."""
        st = self.state
        src = self._source()
        if src is None:
            self.gui_status.content = "No media — upload a video or image in the **Media** tab."
            return {}
        idx = int(np.clip(st.index, 0, len(src) - 1))
        t0 = time.perf_counter()
        image = src.read(idx)
        decode_ms = (time.perf_counter() - t0) * 1000
        run = self._pipeline_run()
        processed, pname, timings, uiqm, scalars = None, "processed", {}, {}, {}
        if run is not None:
            res = run.process(Frame(image, idx, src.timestamp(idx), st.media_id or "", src.info.fps))
            timings = res.timings_ms
            images = {n: v for n, v in res.outputs.items() if n in res.specs and res.specs[n].kind in IMAGE_KINDS}
            pname = st.output if st.output in images else next(iter(images), None)
            processed = images.get(pname) if pname else None
            scalars = {k: float(v) for k, v in res.outputs.items()
                       if isinstance(v, (int, float)) and not isinstance(v, bool)}
        if st.uiqm:
            q = self.svc.registry.get("uiqm")
            uiqm["original"] = q.predict(image)["uiqm"]
            if processed is not None and processed.ndim == 3:
                uiqm["processed"] = q.predict(as_rgb(processed))["uiqm"]
        shown = compose(image, processed, st.view, st.split, ("original", pname or "processed"))
        if self.roi_box is not None:
            shown = draw_roi(shown, self.roi_box, st.view, image.shape[1])
        try:
            aspect = float(self.client.camera.aspect)
        except Exception:  # camera state not received yet
            aspect = shown.shape[1] / shown.shape[0]
        framed, self.offset = fit_to_aspect(shown, aspect)
        self.geometry = ViewGeometry(framed.shape[1], framed.shape[0], self.offset[0], self.offset[1],
                                     st.view, image.shape[1], image.shape[0])
        self.current = (idx, image)
        self.client.scene.set_background_image(framed, format="jpeg", jpeg_quality=85)
        self.last_shown = {"index": idx, "image": shown, "timings": timings, "uiqm": uiqm, "decode_ms": decode_ms}
        self._hud(idx, len(src), src, timings, uiqm, decode_ms, scalars)
        return self.last_shown

    def _hud(self, idx: int, n: int, src, timings: dict, uiqm: dict, decode_ms: float, scalars: dict) -> None:
        info = src.info
        fps = getattr(self, "_measured_fps", 0.0)
        self.gui_status.content = (
            f"**Frame** {idx + 1}/{n} · t = {src.timestamp(idx):.2f} s · {info.width}×{info.height} "
            f"· source {info.fps:.2f} fps · shown **{fps:.1f} fps**"
        )
        rows = [f"| decode | {decode_ms:.1f} ms |"] + [f"| {k} | {v:.1f} ms |" for k, v in timings.items()]
        if uiqm:
            rows += [f"| UIQM original | {uiqm.get('original', float('nan')):.3f} |"]
            if "processed" in uiqm:
                rows += [f"| UIQM processed | {uiqm['processed']:.3f} |"]
        rows += [f"| {k} | {v:.4g} |" for k, v in scalars.items()]
        self.gui_timings.content = "| stage | value |\n|---|---|\n" + "\n".join(rows)

    def _loop(self) -> None:
        st = self.state
        last_tick = time.perf_counter()
        shown_times: list[float] = []
        while not st.stop:
            try:
                if st.playing:
                    src = self._source()
                    if src is not None:
                        with st.lock:
                            st.index = (st.index + 1) % len(src)
                        self.gui_frame.value = st.index
                        self.render_once()
                        now = time.perf_counter()
                        shown_times = [t for t in shown_times if now - t < 2.0] + [now]
                        self._measured_fps = (len(shown_times) - 1) / max(1e-6, now - shown_times[0]) if len(shown_times) > 1 else 0.0
                        fps = (src.info.fps or 15.0) * st.speed
                        wait = 1.0 / fps - (now - last_tick)
                        if wait > 0:
                            time.sleep(wait)
                        last_tick = time.perf_counter()
                        continue
                if st.dirty:
                    with st.lock:
                        st.dirty = False
                    self._measured_fps = 0.0
                    self.render_once()
                time.sleep(0.03)
            except Exception as exc:  # show, don't die
                self.gui_status.content = f"⚠️ {type(exc).__name__}: {exc}"
                with st.lock:
                    st.playing = False
                time.sleep(0.5)

    def close(self) -> None:
        self.state.stop = True
        if self._src is not None:
            self._src.close()
