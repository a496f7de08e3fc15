"""The player view (one per browser client): media + pipeline selection, play/pause, frame step,
seek slider, speed, fps readout, original / processed / side-by-side / split-slider views,
per-stage timings and the UIQM of original vs processed.

The frame is shown as the viewport background; all work (decoding, pipeline runs, UIQM, pacing)
runs in this client's `app.pipeline.player_loop.PlayerLoop` thread, callbacks only change state
(viser-examples style). The default pipeline is the default live look
(`app.pipeline.live_look.choose`: the best real-dev-measured enhancer within the live budget), named
in the panel and on the frame; a mask output gets one checkbox per SUIM class (unchecked: not drawn).
Every result type of the pipeline is drawn on the frame through `app.render.overlay.annotate_results`
(boxes, masks with a legend, saliency, gesture tokens, servo commands); results belong to the frame and
pipeline they came from, so a pipeline change clears the stage table and the panels that follow results
(`on_reset`). A model's first use (backend selection) is shown as its own state with the elapsed
time, never as inference.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from app.metrics.segmentation import SUIM_CLASSES
from app.pipeline.live_look import LiveLook, choose
from app.pipeline.player_controls import (
    LIVE,  # noqa: F401 - re-exported: it lived here
    STEPS,
    cancel_target,
    parse_source,
    source_hint,
    source_options,
    step_index,
)
from app.pipeline.player_loop import BUSY_AFTER_S, NONE, FrameResult, PlayerLoop, PlayerState, results_for_media  # noqa: F401 - re-exported: the loop lived here
from app.render.attention import legend_html
from app.render.compare import fit_to_aspect, label
from app.render.hud import (
    banner,
    class_shares,
    frame_status,
    live_info,
    live_status,
    live_table,
    preparing_banner,
    preparing_status,
    timing_table,
)
from app.render.processed import processed_view
from app.render.viewport import VIEWS, ViewGeometry, compose, draw_roi  # (these lived here)
from app.views import timeline as timeline_view

SPEEDS = ("0.25", "0.5", "1", "2", "4")


class Player:
    """The player's widgets and short callbacks; the work runs in its `PlayerLoop` (app.pipeline)."""

    def __init__(self, client, services, default_media: str | None) -> None:
        self.client = client
        self.svc = services
        self.state = PlayerState(media_id=default_media)
        self.loop = PlayerLoop(services, self.state, self, name=f"player-{client.client_id}")
        self.last_shown: dict[str, Any] = {}
        self.geometry: ViewGeometry | None = None
        self.roi_box: tuple[int, int, int, int] | None = None
        self.current: tuple[int, np.ndarray] | None = None
        self.on_result: list = []  # callbacks(outputs) for panels that follow per-frame results
        self.on_reset: list = []  # callbacks() when the pipeline or source changes: drop shown results
        self._previous = NONE  # the pipeline before the current one (where Cancel goes back to)
        self._aspect: float | None = None
        self._show_lock = threading.Lock()  # the player thread and a pipeline switch both send frames
        self._legend = ""
        self.overlays: list = []  # callables(idx, image, processed, pname) -> same, drawn before composing
        self.look: LiveLook | None = None  # the default live look (best measured enhancer in the budget)
        self.build()
        self.load_timeline()
        self.loop.start()

    # the loop's state, under the names the panels and tests use
    @property
    def gates(self) -> list:
        return self.loop.gates

    @property
    def prep_times(self) -> dict[str, float]:
        return self.loop.prep_times

    @property
    def preparing(self) -> dict[str, Any] | None:
        return self.loop.preparing

    @property
    def max_display_fps(self) -> float:
        return self.loop.max_display_fps

    @max_display_fps.setter
    def max_display_fps(self, v: float) -> None:
        self.loop.max_display_fps = v

    # -- GUI: the named handles --------------------------------------------------------------
    def build(self) -> None:
        """Add the Player and Live folders and the timeline, and wire their callbacks."""
        st = self.state
        media_opts = self._source_options()
        initial = next((o for o in media_opts if o.startswith(str(st.media_id))), media_opts[0])
        self._select(initial)
        pipelines = [NONE] + [p for p in self.svc.pipelines.ids()]
        self.look = choose(self.svc.registry, pipelines)
        st.pipeline = self.look.pipeline if self.look is not None else NONE
        self._add_handles(media_opts, initial, pipelines)
        self._wire()

    def _add_handles(self, media_opts: list[str], initial: str, pipelines: list[str]) -> None:
        gui, st = self.client.gui, self.state
        with gui.add_folder("Player"):
            self.gui_media = gui.add_dropdown(
                "Source", media_opts, initial_value=initial, hint=self._source_hint(initial)
            )
            self.gui_pipeline = gui.add_dropdown(
                "Pipeline", pipelines, initial_value=st.pipeline, hint="model or pipeline applied to each frame"
            )
            self.gui_look = gui.add_markdown(
                self.look.markdown()
                if self.look is not None
                else "_No enhancer card carries a real-dev measurement: no default look._"
            )
            self.gui_output = gui.add_dropdown("Output", ["(auto)"], initial_value="(auto)")
            self.gui_view = gui.add_dropdown("View", VIEWS, initial_value=st.view)
            self.gui_split = gui.add_slider("Split", 0.0, 1.0, 0.01, st.split)
            n = self._frame_count()
            self.gui_frame = gui.add_slider("Frame", 0, max(1, n - 1), 1, 0)
            self.gui_play = gui.add_button("Play", icon="player-play")
            self.gui_steps = gui.add_button_group("Step", list(STEPS))
            self.gui_speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1")
            self.gui_uiqm = gui.add_checkbox("UIQM readout", st.uiqm)
            self.gui_status = gui.add_markdown("…")
            self.gui_cancel = gui.add_button(
                "Cancel model preparation",
                icon="x",
                color="gray",
                visible=False,
                hint="go back to the previous pipeline; the preparation finishes "
                "in the background and the model is ready next time",
            )
            self.gui_timings = gui.add_markdown("")
            with gui.add_folder("Mask classes", visible=False) as self.gui_mask_folder:
                self.gui_mask_legend = gui.add_html(legend_html({}, [c.code for c in SUIM_CLASSES]))
                self.gui_classes = {
                    c.code: gui.add_checkbox(f"{c.code} {c.name}", True, hint=f"draw {c.name}") for c in SUIM_CLASSES
                }

        with gui.add_folder("Live", expand_by_default=False):
            self.gui_url = gui.add_text("Stream URL", "", hint="rtsp://…, udp://@:5600, http://…/mjpeg, /dev/video0")
            self.gui_add = gui.add_button("Add stream (uses the selected pipeline)", icon="plus")
            with gui.add_folder("Capture", expand_by_default=True):
                self.gui_snapshot = gui.add_button("Snapshot", icon="camera")
                self.gui_record = gui.add_button("Record", icon="player-record", color="red")
            self.gui_fps_cap = gui.add_slider(
                "Display fps cap",
                2,
                30,
                1,
                10,
                hint="frames sent to this browser per second (processing is not affected)",
            )
            self.gui_live = gui.add_markdown("_Select a ● live source to see its state and latency._")
        self.timeline = timeline_view.build(gui, self.seek)

    def _wire(self) -> None:
        """Callbacks only change the loop's state (under its lock) or call a method below."""
        st = self.state

        def locked(**changes) -> None:
            with st.lock:
                for k, v in changes.items():
                    setattr(st, k, v)

        self.gui_media.on_update(lambda _e: self.set_source(self.gui_media.value))
        self.gui_fps_cap.on_update(lambda _e: setattr(self, "max_display_fps", float(self.gui_fps_cap.value)))
        self.gui_add.on_click(lambda _e: self.add_stream(self.gui_url.value.strip()))
        self.gui_snapshot.on_click(lambda event: self.snapshot(event.client))
        self.gui_record.on_click(lambda _e: self.toggle_recording())
        self.gui_pipeline.on_update(lambda _e: self.set_pipeline(self.gui_pipeline.value))
        self.gui_cancel.on_click(lambda _e: self.cancel_preparation())
        try:
            self.client.camera.on_update(lambda cam: self._refit(float(cam.aspect)))
        except AttributeError:  # a test double without a camera
            pass
        self.gui_output.on_update(
            lambda _e: locked(output=None if self.gui_output.value == "(auto)" else self.gui_output.value, dirty=True)
        )

        @self.gui_view.on_update
        def _(_e) -> None:
            locked(view=self.gui_view.value, dirty=True)
            self.gui_split.visible = st.view == "split"

        self.gui_split.on_update(lambda _e: locked(split=float(self.gui_split.value), dirty=True))
        self.gui_frame.on_update(lambda _e: self.set_index(int(self.gui_frame.value)))
        self.gui_play.on_click(lambda _e: self.toggle_play())
        self.gui_steps.on_click(lambda _e: self.step(self.gui_steps.value))
        self.gui_speed.on_update(lambda _e: locked(speed=float(self.gui_speed.value)))
        self.gui_uiqm.on_update(lambda _e: locked(uiqm=bool(self.gui_uiqm.value), dirty=True))
        for box in self.gui_classes.values():
            box.on_update(lambda _e: self.set_hidden_classes())

    # -- callbacks ---------------------------------------------------------------------------
    def set_source(self, option: str) -> None:
        """Another source chosen: select it, drop the previous one's results, reset the transport."""
        self._select(option)
        self.gui_media.hint = self._source_hint(option)
        self.roi_box = None  # the zoomed RoI belongs to the previous source's frame
        self.reset_results()
        self.gui_frame.max = max(1, self._frame_count() - 1)
        self.gui_frame.value = 0
        for h in (self.gui_frame, self.gui_play, self.gui_steps, self.gui_speed):
            h.visible = self.state.live_id is None  # a live source has no seekable timeline
        self.load_timeline()

    def add_stream(self, url: str) -> None:
        """Open a live stream with the selected pipeline and switch to it."""
        try:
            if self.state.pipeline == NONE:
                raise ValueError("choose a pipeline first")
            stream = self.svc.streams.create(url, self.state.pipeline, {})
        except (ValueError, KeyError) as exc:
            self.gui_live.content = f"⚠️ {exc}"
            return
        self.refresh_media()
        self.gui_media.value = next(o for o in self.gui_media.options if stream.id in o)

    def snapshot(self, client) -> None:
        """Send the shown image to `client` as a PNG download."""
        shown = self.last_shown.get("image")
        if shown is None:
            return
        from app.media import encode_png

        client.send_file_download(f"seascope-{self.last_shown.get('index', 0):06d}.png", encode_png(shown))

    def toggle_recording(self) -> None:
        """Start / stop recording the live source (the recording becomes media)."""
        sid = self.state.live_id
        if sid is None:
            self.gui_live.content = "⚠️ recording needs a ● live source"
            return
        if sid in self.svc.recorders:
            out = self.svc.stop_recording(sid)
            self.gui_record.label = "Record"
            self.gui_live.content = (
                f"Saved recording `{out['id']}` ({out['frames']} frames) as media `{out['media_id']}`."
            )
            self.refresh_media()
        else:
            self.gui_record.label = f"Stop recording {self.svc.start_recording(sid).id}"

    def set_pipeline(self, pid: str) -> None:
        """Another pipeline chosen: nothing of the previous one stays on screen."""
        st = self.state
        with st.lock:
            self._previous = st.pipeline
            st.pipeline, st.output, st.dirty = pid, None, True
        self.reset_results()
        self._announce_preparation(st.pipeline)
        cur = self.current
        if cur is not None and st.live_id is None:  # at once: no picture of the previous pipeline's results
            self._show(cur[0], banner(cur[1], f"switching to {st.pipeline}..."), None, None, overlays=False, raw=cur[1])

    def cancel_preparation(self) -> None:
        self.loop.cancel.set()
        self.gui_pipeline.value = cancel_target(self._previous, self.state.pipeline, self.gui_pipeline.options)

    def _refit(self, aspect: float) -> None:
        """The panel was collapsed / resized: refit the frame to the new viewport."""
        if self._aspect is None or abs(aspect - self._aspect) > 0.01:
            with self.state.lock:
                self.state.dirty = True

    def set_index(self, index: int) -> None:
        with self.state.lock:
            if index != self.state.index:
                self.state.index, self.state.dirty = index, True

    def toggle_play(self) -> None:
        with self.state.lock:
            self.state.playing = not self.state.playing
        self.gui_play.label = "Pause" if self.state.playing else "Play"
        self.gui_play.icon = "player-pause" if self.state.playing else "player-play"

    def step(self, which: str) -> None:
        """A step button: pause and go to the first / previous / next / last frame."""
        n = self._frame_count()
        with self.state.lock:
            self.state.playing = False
            self.state.index, self.state.dirty = step_index(which, self.state.index, n), True
        self.gui_play.label, self.gui_play.icon = "Play", "player-play"
        self.gui_frame.value = self.state.index

    def set_hidden_classes(self) -> None:
        """A mask class checkbox changed: unchecked classes are not drawn (redraw the frame)."""
        hidden = frozenset(code for code, box in self.gui_classes.items() if not box.value)
        with self.state.lock:
            self.state.hidden, self.state.dirty = hidden, True
        self._update_legend(self.last_shown.get("shares", {}))

    def _update_legend(self, shares: dict[str, float]) -> None:
        html = legend_html(shares, [c for c in self.gui_classes if c not in self.state.hidden])
        if html != self._legend:
            self._legend = html
            self.gui_mask_legend.content = html

    def _announce_preparation(self, pid: str) -> None:
        """Say 'preparing' the moment a pipeline whose models need it is chosen (the player thread
        then takes over with the elapsed time)."""
        if pid == NONE:
            return
        try:
            todo = self.loop.unprepared_models(pid)
        except Exception:  # noqa: BLE001 - an unknown pipeline is reported by the player thread
            return
        if todo:
            self.gui_status.content = preparing_status(todo)

    def reset_results(self) -> None:
        """The pipeline or source changed: nothing shown may belong to the previous one."""
        self.last_shown = {}
        self.loop.prep_times.clear()
        what = self.state.pipeline
        self.gui_timings.content = f"_waiting for the first frame of `{what}`…_" if what != NONE else ""
        for fn in list(self.on_reset):
            try:
                fn()
            except Exception:  # noqa: BLE001 - a panel must not stop the player
                pass

    def _source_options(self) -> list[str]:
        return source_options(self.svc.streams, self.svc.media)

    def _source_hint(self, option: str) -> str:
        return source_hint(option, self.svc.streams, self.svc.media)

    def _select(self, option: str) -> None:
        st = self.state
        with st.lock:
            st.live_id, st.media_id = parse_source(option)
            st.index, st.dirty = 0, True

    def refresh_media_if_changed(self) -> None:
        """Offer new uploads, recordings and streams (only when the list of sources changed)."""
        if self.gui_media.options != tuple(self._source_options()):
            self.refresh_media()

    def refresh_media(self) -> None:
        opts = self._source_options()
        self.gui_media.options = opts
        if self.gui_media.value not in opts:
            self.gui_media.value = opts[0]

    def seek(self, index: int) -> None:
        with self.state.lock:
            self.state.playing = False
            self.state.index, self.state.dirty = int(index), True
        self.gui_frame.value = int(index)

    def load_timeline(self) -> None:
        """Per-frame results for the current media: its recording sidecar, else its latest finished job."""
        mid = self.state.media_id
        records, source = results_for_media(self.svc, mid) if mid else ([], "")
        ev = self.timeline.set_records(records, self._frame_count(), source)
        self.gui_frame.marks = tuple((f, t.split(": ", 1)[-1][:10]) for t, f in ev[:12]) or None

    def _frame_count(self) -> int:
        return self.loop.frame_count()

    def render_once(self) -> dict[str, Any]:
        """Decode, process and show the current frame (in the loop); returns what was shown."""
        return self.last_shown if self.loop.render_once() is not None else {}

    # -- what the loop reports (`app.pipeline.player_loop.PlayerView`) ------------------------
    def status(self, text: str) -> None:
        self.gui_status.content = text

    def show_preparing(
        self, models: list[str], elapsed: float, index: int, count: int, image: np.ndarray, frame_too: bool
    ) -> None:
        if not self.gui_cancel.visible:
            self.gui_cancel.visible = True
            self.gui_timings.content = ""
        self.gui_status.content = preparing_status(models, elapsed, index, count)
        if frame_too:  # the frame itself says so too (the panel may be collapsed)
            self._show(index, banner(image, preparing_banner(models, elapsed)), None, None, raw=image)

    def preparing_done(self) -> None:
        self.gui_cancel.visible = False

    def outputs_changed(self, kinds: dict[str, str]) -> None:
        from app.pipeline.outputs import IMAGE_KINDS

        self.gui_output.options = ["(auto)"] + [n for n, k in kinds.items() if k in IMAGE_KINDS]
        self.gui_output.value = "(auto)"
        self.gui_mask_folder.visible = "mask" in kinds.values()  # the per-class toggles of a mask output

    def set_frame(self, index: int) -> None:
        self.gui_frame.value = index

    def show_result(self, r: FrameResult) -> None:
        if r.outputs is not None:
            self._notify(r.outputs)
        shown = self._show(r.index, r.image, r.processed, r.pname, tag=r.pipeline)
        shares = class_shares(r.outputs)
        self.last_shown = {
            "index": r.index,
            "image": shown,
            "timings": r.timings,
            "uiqm": r.uiqm,
            "decode_ms": r.decode_ms,
            "pipeline": r.pipeline,
            "processed_name": r.pname if r.processed is not None else None,
            "first_use": r.first_use,
            "shares": shares,
        }
        if self.gui_mask_folder.visible:
            self._update_legend(shares)
        self._hud(r)
        self.timeline.set_playhead(r.index)

    def _show(
        self,
        idx: int,
        image: np.ndarray,
        processed: np.ndarray | None,
        pname: str | None,
        overlays: bool = True,
        raw: np.ndarray | None = None,
        tag: str | None = None,
    ) -> np.ndarray:
        """Compose, outline the zoomed RoI, letterbox to the viewport and send; remember the geometry.
        `tag` (the pipeline) prefixes the processed side's label, so the look's name is on the frame."""
        with self._show_lock:
            return self._show_locked(idx, image, processed, pname, overlays, raw, tag)

    def _show_locked(self, idx, image, processed, pname, overlays, raw, tag) -> np.ndarray:
        st = self.state
        raw = image if raw is None else raw
        for fn in self.overlays if overlays else ():  # attention overlays (saliency, SUIM, RoIs)
            image, processed, pname = fn(idx, image, processed, pname)
        name = pname or "processed"
        shown = compose(image, processed, st.view, st.split, ("original", f"{tag}: {name}" if tag else name))
        if self.roi_box is not None:
            shown = draw_roi(shown, self.roi_box, st.view, image.shape[1])
        try:
            aspect = float(self.client.camera.aspect)
        except Exception:  # noqa: BLE001 - camera state not received yet
            aspect = shown.shape[1] / shown.shape[0]
        self._aspect = aspect
        framed, offset = fit_to_aspect(shown, aspect)
        self.geometry = ViewGeometry(
            framed.shape[1], framed.shape[0], offset[0], offset[1], st.view, image.shape[1], image.shape[0]
        )
        self.current = (idx, raw)
        self.client.scene.set_background_image(framed, format="jpeg", jpeg_quality=85)
        return shown

    def _notify(self, outputs: dict) -> None:
        for fn in list(self.on_result):
            try:
                fn(outputs)
            except Exception:  # noqa: BLE001 - a panel must not stop the player
                pass

    def show_live(self, p, stream) -> None:
        """Show the newest processed frame of a live stream with its latency HUD."""
        self._notify(p.result.outputs)
        raw = p.raw
        if stream.state != "running":  # say so on the last good frame instead of a black screen
            raw = label(raw, f"{stream.state.upper()}...", org=(8, 28), scale=0.9)
        processed, pname, _ = processed_view(
            p.raw, p.result.outputs, p.result.specs, self.state.output, self.state.hidden
        )
        if processed is None:
            processed, pname = p.display, p.display_name
        shown = self._show(p.seq, raw, processed, pname)
        self.last_shown = {"index": p.seq, "image": shown, "timings": p.result.timings_ms, "live": True}
        s = stream.status()
        rec = self.svc.recorders.get(stream.id)
        self.gui_status.content = live_status(s, len(rec.entries) if rec else None)
        self.gui_timings.content = live_table(s["latency_ms"], p.result.timings_ms, p.data)
        self.gui_live.content = live_info(s)

    render_live = show_live

    def _hud(self, r: FrameResult) -> None:
        info = r.info
        self.gui_status.content = frame_status(
            r.index,
            r.count,
            r.timestamp,
            info.width,
            info.height,
            info.fps,
            self.loop.measured_fps if self.state.playing else None,
        )
        self.gui_timings.content = timing_table(
            r.timings, r.uiqm, r.decode_ms, r.scalars, self.loop.prep_times, r.first_use
        )

    def close(self) -> None:
        self.loop.close()


def build(client, services, default_media: str | None) -> Player:
    """Add the player (its folders, the timeline) to `client`'s GUI and start its loop."""
    return Player(client, services, default_media)
