"""Annotate tab: browse datasets, pick an item, annotate it in the embedded canvas editor
(`static/annotate/`, an iframe: viser has no 2D canvas), review (set states), stats and agreement.

- `gui.add_dropdown` for dataset / state filter / item / task, `gui.add_html` for the editor
  iframe and the task list, `gui.add_button` for review actions, `gui.add_markdown` for stats.
- Callbacks only call `app.annotation` service functions and refresh the handles.
"""

from __future__ import annotations

import html

from app.store.annotations_db import ITEM_STATES

EDITOR_HEIGHT = 760


def editor_iframe(api_base: str, item_id: str | None, dataset_id: str | None = None) -> str:
    q = f"item={item_id}" if item_id else (f"dataset={dataset_id}" if dataset_id else "")
    src = f"{api_base.rstrip('/')}/static/annotate/index.html?{q}"
    return (
        f'<iframe src="{html.escape(src)}" style="width:100%;height:{EDITOR_HEIGHT}px;border:0;'
        f'border-radius:6px;background:#0f1720" allow="clipboard-write"></iframe>'
        f'<div style="font-size:11px;opacity:.7"><a href="{html.escape(src)}" target="_blank">'
        "open the editor in its own tab</a></div>"
    )


def items_table(items, api_base: str, limit: int = 40) -> str:
    rows = "".join(
        f"<tr><td>{it.seq}</td><td><a href='{html.escape(api_base.rstrip('/'))}/static/annotate/index.html?item={it.id}' "
        f"target='_blank'>{html.escape(it.name)}</a></td><td>{it.state}</td><td>v{it.head_version}</td>"
        f"<td>{html.escape(it.assignee or '')}</td></tr>"
        for it in items[:limit]
    )
    more = f"<div>… {len(items) - limit} more</div>" if len(items) > limit else ""
    return (
        "<table style='font-size:11px;width:100%'><tr><th>#</th><th>item</th><th>state</th><th>ver</th>"
        f"<th>who</th></tr>{rows}</table>{more}"
    )


def stats_markdown(stats: dict) -> str:
    st = " · ".join(f"{k.replace('_', ' ')} **{v}**" for k, v in stats["states"].items())
    who = ", ".join(f"{a} ({n})" for a, n in stats["authors"].items()) or "—"
    return f"{stats['items']} items: {st}  \n{stats['versions']} versions by {who}"


class AnnotateView:
    def __init__(self, client, services, api_base: str) -> None:
        self.client, self.svc, self.api_base = client, services, api_base
        self.ann = services.annotations
        gui = client.gui
        with gui.add_folder("Datasets"):
            self.gui_dataset = gui.add_dropdown("Dataset", options=("(none)",))
            self.gui_state = gui.add_dropdown("Show", options=("all", *ITEM_STATES))
            self.gui_item = gui.add_dropdown("Item", options=("(none)",))
            self.gui_refresh = gui.add_button("Refresh", icon="refresh")
            self.gui_stats = gui.add_markdown("")
        with gui.add_folder("Editor"):
            self.gui_editor = gui.add_html(editor_iframe(api_base, None))
        with gui.add_folder("Review"):
            self.gui_done = gui.add_button("Mark done", icon="check")
            self.gui_reviewed = gui.add_button("Accept (reviewed)", icon="circle-check", color="green")
            self.gui_rejected = gui.add_button("Reject", icon="x", color="red")
            self.gui_comment = gui.add_text("Comment", initial_value="")
            self.gui_send = gui.add_button("Add comment")
            self.gui_review_msg = gui.add_markdown("")
        with gui.add_folder("Task list", expand_by_default=False):
            self.gui_table = gui.add_html("")
        with gui.add_folder("New dataset", expand_by_default=False):
            self.gui_name = gui.add_text("Name", initial_value="new dataset")
            self.gui_task = gui.add_dropdown("Task", options=("suim", "suim5", "saliency", "saliency-soft"))
            self.gui_media = gui.add_dropdown("From media", options=("(empty)",))
            self.gui_step = gui.add_number("Every n-th frame", initial_value=10, min=1, step=1)
            self.gui_create = gui.add_button("Create")
            self.gui_create_msg = gui.add_markdown("")
        with gui.add_folder("Agreement", expand_by_default=False):
            self.gui_a = gui.add_text("Annotator A", initial_value="")
            self.gui_b = gui.add_text("Annotator B (reference)", initial_value="")
            self.gui_model = gui.add_dropdown("or model", options=("(none)",))
            self.gui_agree = gui.add_button("Compute")
            self.gui_agree_out = gui.add_markdown("")
        self._wire()
        self.refresh_datasets()

    # -- wiring ------------------------------------------------------------------------------
    def _wire(self) -> None:
        @self.gui_dataset.on_update
        def _(_e) -> None:
            self.refresh_items()

        @self.gui_state.on_update
        def _(_e) -> None:
            self.refresh_items()

        @self.gui_item.on_update
        def _(_e) -> None:
            self.gui_editor.content = editor_iframe(self.api_base, self._item_id(), self._dataset_id())

        @self.gui_refresh.on_click
        def _(_e) -> None:
            self.refresh_datasets()

        for button, state in (
            (self.gui_done, "done"),
            (self.gui_reviewed, "reviewed"),
            (self.gui_rejected, "rejected"),
        ):
            button.on_click(lambda _e, s=state: self.set_state(s))

        @self.gui_send.on_click
        def _(_e) -> None:
            if self._item_id() and self.gui_comment.value.strip():
                self.ann.add_comment(self._item_id(), "reviewer", self.gui_comment.value.strip())
                self.gui_comment.value = ""
                self.gui_review_msg.content = "comment added"

        @self.gui_create.on_click
        def _(_e) -> None:
            self.create_dataset()

        @self.gui_agree.on_click
        def _(_e) -> None:
            self.compute_agreement()

    # -- actions -----------------------------------------------------------------------------
    def _dataset_id(self) -> str | None:
        v = self.gui_dataset.value
        return v.split(" · ")[0] if v and v != "(none)" else None

    def _item_id(self) -> str | None:
        v = self.gui_item.value
        return v.split(" · ")[0] if v and v != "(none)" else None

    def refresh_datasets(self) -> None:
        ds = self.ann.datasets()
        opts = tuple(f"{d.id} · {d.name} ({d.task})" for d in ds) or ("(none)",)
        keep = self.gui_dataset.value
        self.gui_dataset.options = opts
        self.gui_dataset.value = keep if keep in opts else opts[-1]
        media = self.svc.media.list() if getattr(self.svc, "media", None) else []
        self.gui_media.options = ("(empty)", *(f"{m.id} · {m.filename}" for m in media))
        models = (
            [c.id for t in ("saliency", "segment") for c in self.svc.registry.cards(t)] if self.svc.registry else []
        )
        self.gui_model.options = ("(none)", *models)
        self.refresh_items()

    def refresh_items(self) -> None:
        ds_id = self._dataset_id()
        if ds_id is None:
            self.gui_item.options, self.gui_stats.content, self.gui_table.content = ("(none)",), "no datasets yet", ""
            return
        state = None if self.gui_state.value == "all" else self.gui_state.value
        items = self.ann.items(ds_id, state)
        opts = tuple(f"{it.id} · {it.name} [{it.state}]" for it in items) or ("(none)",)
        keep = self._item_id()
        self.gui_item.options = opts
        self.gui_item.value = next((o for o in opts if keep and o.startswith(keep)), opts[0])
        self.gui_stats.content = stats_markdown(self.ann.stats(ds_id))
        self.gui_table.content = items_table(items, self.api_base)
        self.gui_editor.content = editor_iframe(self.api_base, self._item_id(), ds_id)

    def set_state(self, state: str) -> None:
        item_id = self._item_id()
        if item_id is None:
            return
        self.ann.update_item(item_id, state=state)
        self.gui_review_msg.content = f"item → **{state}**"
        self.refresh_items()

    def create_dataset(self) -> None:
        from app.annotation import interop

        name, task, media = self.gui_name.value.strip() or "dataset", self.gui_task.value, self.gui_media.value
        try:
            if media == "(empty)":
                ds_id = self.ann.create_dataset(name, task).id
            else:
                ds_id = interop.dataset_from_media(
                    self.ann, media.split(" · ")[0], name, task, step=int(self.gui_step.value)
                )
        except Exception as exc:  # noqa: BLE001 — shown to the user
            self.gui_create_msg.content = f"⚠️ {exc}"
            return
        self.gui_create_msg.content = f"created `{ds_id}`"
        self.refresh_datasets()
        self.gui_dataset.value = next(o for o in self.gui_dataset.options if o.startswith(ds_id))

    def compute_agreement(self) -> None:
        from app.annotation import agreement

        ds_id = self._dataset_id()
        if ds_id is None:
            return
        try:
            if self.gui_model.value != "(none)":
                res = agreement.model_vs_annotations(self.ann, ds_id, self.gui_model.value)
            else:
                res = agreement.annotator_agreement(self.ann, ds_id, self.gui_a.value.strip(), self.gui_b.value.strip())
        except Exception as exc:  # noqa: BLE001 - shown to the user
            self.gui_agree_out.content = f"⚠️ {exc}"
            return
        keys = [
            k for k in ("items", "miou", "mean_f", "pixel_accuracy", "iou", "f_beta", "max_f_beta", "mae") if k in res
        ]
        self.gui_agree_out.content = " · ".join(
            f"{k} **{res[k]:.3f}**" if isinstance(res[k], float) else f"{k} **{res[k]}**" for k in keys
        )


def build(client, services, api_base: str) -> AnnotateView:
    """Add the Annotate controls + editor iframe to ``client.gui`` (call inside the tab)."""
    return AnnotateView(client, services, api_base)
