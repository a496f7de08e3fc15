"""Jobs tab: start a job for the player's media + pipeline, and live progress bars of recent jobs."""

from __future__ import annotations

from app.pipeline.jobs import JobError


class JobsPanel:
    MAX_BARS = 6

    def __init__(self, client, services, player) -> None:
        self.client, self.svc, self.player = client, services, player
        gui = client.gui
        self.gui_start = gui.add_button("Process whole media with the selected pipeline", icon="player-play")
        self.gui_msg = gui.add_markdown("")
        self.bars = []
        for _ in range(self.MAX_BARS):
            md = gui.add_markdown("", visible=False)
            bar = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.bars.append((md, bar))

        @self.gui_start.on_click
        def _(_e) -> None:
            st = player.state
            try:
                if not st.media_id or st.pipeline == "(none)":
                    raise JobError("choose media and a pipeline in the Player tab first")
                row = self.svc.jobs.create(st.media_id, st.pipeline, {})
                self.gui_msg.content = f"Started job `{row.id}`."
            except (JobError, ValueError, KeyError) as exc:
                self.gui_msg.content = f"⚠️ {exc}"
            self.refresh()

    def refresh(self) -> None:
        jobs = self.svc.jobs.list(self.MAX_BARS)
        for i, (md, bar) in enumerate(self.bars):
            if i >= len(jobs):
                md.visible = bar.visible = False
                continue
            j = jobs[i]
            p = 1.0 if j.status == "done" else (j.frames_done / j.frames_total if j.frames_total else 0.0)
            eta = self.svc.jobs.eta_s(j)
            md.content = (f"`{j.id}` **{j.pipeline}** — {j.status} {j.frames_done}/{j.frames_total}"
                          + (f" · ETA {eta:.0f} s" if eta is not None else "")
                          + (f" · ⚠️ {j.error}" if j.error else ""))
            bar.value = round(100.0 * p, 1)
            bar.animated = j.status == "running"
            bar.color = {"done": "green", "failed": "red", "cancelled": "gray"}.get(j.status, "blue")
            md.visible = bar.visible = True
