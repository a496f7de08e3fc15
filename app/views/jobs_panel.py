"""Jobs tab: start a job for the player's media + pipeline, and live progress bars of recent jobs.

`build(client, services, player)` adds the tab's controls and returns a `JobsPanel` (named handles
`gui_start`, `gui_msg`, `bars`); the dashboard calls its `refresh()` once a second."""

from __future__ import annotations

from app.pipeline.jobs import JobError


def describe_job(j, jobs) -> tuple[str, float]:
    """(markdown line, bar progress in [0, 1]) of one job: while running, its phase ('processing
    frames', 'assembling video') with that phase's own progress, so a job whose frames are all done
    but whose MP4 is still being written does not read as finished."""
    phase, phase_p = jobs.phase(j) if hasattr(jobs, "phase") else (None, None)
    frames = j.frames_done / j.frames_total if j.frames_total else 0.0
    eta = jobs.eta_s(j)
    text = f"`{j.id}` **{j.pipeline}** — {j.status}"
    if phase and phase != "processing frames":
        text += f" · **{phase}**" + (f" {100 * phase_p:.0f}%" if phase_p is not None else "")
        text += f" (frames {j.frames_done}/{j.frames_total} done)"
        p = phase_p if phase_p is not None else frames
    else:
        text += f" · frames {j.frames_done}/{j.frames_total}" + (f" · ETA {eta:.0f} s" if eta is not None else "")
        p = 1.0 if j.status == "done" else frames
    return text + (f" · ⚠️ {j.error}" if j.error else ""), p


def describe_inputs(j, limit: int = 8) -> str:
    """Archive jobs (`"executor": "ray"`): one markdown line per input with its frames and, when
    it failed, the reason; '' for ordinary jobs."""
    inputs = (j.options or {}).get("inputs") or []
    icon = {"done": "✅", "failed": "❌"}
    lines = [
        f"- {icon.get(i.get('status'), '⏳')} `{i.get('label')}` {i.get('frames_done', 0)}/{i.get('frames_total', 0)}"
        + (f" — {i['error']}" if i.get("error") else "")
        for i in inputs[:limit]
    ]
    if len(inputs) > limit:
        lines.append(f"- … {len(inputs) - limit} more inputs")
    return ("\n" + "\n".join(lines)) if lines else ""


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

        self.gui_start.on_click(lambda _e: self.start())

    def start(self) -> None:
        """Start a job for the player's media and pipeline (or say why not)."""
        st = self.player.state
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
            md.content, p = describe_job(j, self.svc.jobs)
            md.content += describe_inputs(j)
            bar.value = round(100.0 * p, 1)
            bar.animated = j.status == "running"
            bar.color = {"done": "green", "failed": "red", "cancelled": "gray"}.get(j.status, "blue")
            md.visible = bar.visible = True


def build(client, services, player) -> JobsPanel:
    """Add the Jobs controls to `client`'s GUI (inside the current tab)."""
    return JobsPanel(client, services, player)
