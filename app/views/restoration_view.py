"""Restoration panel of the player: FUnIE-GAN vs a classical enhancer side by side (Ch. 5), the
comparison of every enhancer on the current frame (the input, the five classical methods and the
learned enhancers with UIQM, + PSNR/SSIM when the frame has a paired reference; the same table as
`seascope eval-restoration enhance`) and the SESR view (Ch. 6: LR-enhanced image, 2×/3×/4× SESR
output and the AAN saliency map of Deep SESR).

All run on demand on the player's current raw frame; the work is GUI-free in
`app.pipeline.restoration_compare` (`compare_enhancers`, `compare_all`, `sesr_outputs`, …, re-exported
here), the panel's callbacks start it and show the result. `build(client, services, player,
results)` adds the panel and returns a `RestorationPanel` (its named handles `gui_a`, `gui_cmp`, …).
"""

from __future__ import annotations

import threading
from contextlib import nullcontext

import numpy as np

from app.pipeline.restoration_compare import (  # noqa: F401 - re-exported: they lived here
    CLASSICAL_ENHANCERS,
    LEARNED_ENHANCERS,
    REFERENCE_LAYOUTS,
    compare_all,
    compare_all_summary,
    compare_enhancers,
    compare_summary,
    enhancers,
    reference_for,
    saliency_heat,
    sesr_models,
    sesr_outputs,
    sesr_summary,
)


class RestorationPanel:
    """GUI folder 'Restoration': enhancer comparison and the SESR view."""

    def __init__(self, client, services, player, results=None) -> None:
        self.client, self.svc, self.player = client, services, player
        self.results = results  # the results dock (images go next to the frame) or None
        self._lock = threading.Lock()
        self.last: dict = {}
        gui = client.gui
        learned, classical = enhancers(self.svc.registry)
        with gui.add_folder("Restoration (FUnIE-GAN vs classical, SESR)", expand_by_default=False):
            both = learned + classical
            self.gui_a = gui.add_dropdown(
                "enhancer A", both or ["(none)"], initial_value=(learned or both or ["(none)"])[0]
            )
            self.gui_b = gui.add_dropdown(
                "enhancer B", both or ["(none)"], initial_value=(classical or both or ["(none)"])[0]
            )
            self.gui_cmp = gui.add_button("Compare on current frame", disabled=not both)
            self.gui_cmp_info = gui.add_markdown("")
            with self._dock():
                self.gui_cmp_img = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="A | B", visible=False)
            self.gui_all_sesr = gui.add_checkbox("include Deep SESR (slow)", initial_value=False)
            self.gui_all = gui.add_button("Compare all enhancers on current frame", disabled=not both)
            self.gui_all_info = gui.add_markdown("")
            with self._dock():
                self.gui_all_img = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="all enhancers", visible=False)
            sesr = sesr_models(self.svc.registry)
            self.gui_sesr_model = gui.add_dropdown(
                "SESR model",
                sesr or ["(no Deep SESR installed)"],
                initial_value=(sesr or ["(no Deep SESR installed)"])[0],
            )
            self.gui_sesr = gui.add_button("SESR current frame", disabled=not sesr)
            self.gui_sesr_info = gui.add_markdown("" if sesr else "_No Deep SESR model is registered._")
            with self._dock():
                self.gui_lr = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="LR-enhanced", visible=False)
                self.gui_hr = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="SESR", visible=False)
                self.gui_sal = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="saliency (AAN)", visible=False)

        for button, work in (
            (self.gui_cmp, self.compare),
            (self.gui_all, self.compare_all),
            (self.gui_sesr, self.sesr),
        ):
            button.on_click(lambda _e, work=work: threading.Thread(target=work, daemon=True).start())

    def _dock(self):
        return self.results.container() if self.results is not None else nullcontext()

    def _reveal(self) -> None:
        if getattr(self, "results", None) is not None:
            self.results.show()

    def _run_on_current(self, info, compute) -> tuple[int, dict] | None:
        """`compute(frame, idx)` on the player's current frame under the panel lock; problems (no
        media, a model error) are shown in the `info` markdown and give None."""
        cur = self.player.current
        if cur is None:
            info.content = "_Open a media item first._"
            return None
        idx, frame = cur
        try:
            return idx, compute(frame, idx)
        except Exception as exc:  # noqa: BLE001 - shown to the user, the player keeps running
            info.content = f"⚠️ {exc}"
            return None

    def compare(self) -> dict | None:
        with self._lock:
            got = self._run_on_current(
                self.gui_cmp_info,
                lambda frame, idx: compare_enhancers(
                    self.svc.pipelines, frame, self.gui_a.value, self.gui_b.value, idx
                ),
            )
            if got is None:
                return None
            idx, r = got
            self.gui_cmp_img.image = r["image"]
            self.gui_cmp_img.visible = True
            self._reveal()
            self.gui_cmp_info.content = compare_summary(idx, r)
            self.last["compare"] = r
        return r

    def _reference(self) -> np.ndarray | None:
        """The current media's paired reference image (EUVP / UFO-120 folder layout), if any."""
        try:
            mid = self.player.state.media_id
            row = self.svc.media.get(mid) if mid else None
            ref = reference_for(getattr(row, "path", None))
        except AttributeError:  # a player / services double without media
            return None
        if ref is None:
            return None
        from app.metrics.folders import read_rgb

        return read_rgb(ref)

    def compare_all(self) -> dict | None:
        with self._lock:
            got = self._run_on_current(
                self.gui_all_info,
                lambda frame, idx: compare_all(
                    self.svc.pipelines, frame, self._reference(), bool(self.gui_all_sesr.value), idx
                ),
            )
            if got is None:
                return None
            idx, r = got
            self.gui_all_img.image = r["image"]
            self.gui_all_img.visible = True
            self._reveal()
            self.gui_all_info.content = compare_all_summary(idx, r)
            self.last["compare_all"] = r
        return r

    def sesr(self) -> dict | None:
        with self._lock:
            got = self._run_on_current(
                self.gui_sesr_info,
                lambda frame, idx: sesr_outputs(self.svc.pipelines, frame, self.gui_sesr_model.value, idx),
            )
            if got is None:
                return None
            idx, r = got
            self.gui_lr.image, self.gui_hr.image, self.gui_sal.image = r["enhanced_lr"], r["sesr"], r["saliency"]
            for g in (self.gui_lr, self.gui_hr, self.gui_sal):
                g.visible = True
            self._reveal()
            self.gui_sesr_info.content = sesr_summary(idx, self.gui_sesr_model.value, r)
            self.last["sesr"] = r
        return r


def build(client, services, player, results=None) -> RestorationPanel:
    """Add the Restoration folder to `client`'s GUI (inside the current tab); images go to `results`."""
    return RestorationPanel(client, services, player, results)
