"""Media tab: list, upload (small files through viser; large ones through FastAPI's upload page),
delete. Upload and delete go through the same `MediaStore` as `POST /v1/media`. `build(client,
services, api_base, on_change)` adds the tab's controls and returns a `MediaBrowser` (named handles
`gui_table`, `gui_upload`, `gui_delete_id`, `gui_delete`, `gui_msg`)."""

from __future__ import annotations

import asyncio

from app.store.files import UploadTooLarge


def media_table(rows) -> str:
    if not rows:
        return "_No media yet._"
    lines = ["| id | file | kind | size | frames | fps |", "|---|---|---|---|---|---|"]
    for m in rows:
        lines.append(f"| `{m.id}` | {m.filename} | {m.kind} | {m.width}×{m.height} | {m.frame_count} | {m.fps:.2f} |")
    return "\n".join(lines)


class MediaBrowser:
    def __init__(self, client, services, api_base: str, on_change) -> None:
        self.client, self.svc, self.on_change = client, services, on_change
        gui = client.gui
        self.gui_table = gui.add_markdown(media_table(services.media.list()))
        self.gui_upload = gui.add_upload_button(
            "Upload", icon="upload", hint="small files; use the upload page for large videos"
        )
        gui.add_markdown(f"Large files: [upload page]({api_base}/static/upload.html) · [API docs]({api_base}/docs)")
        self.gui_delete_id = gui.add_text("Media id", "")
        self.gui_delete = gui.add_button("Delete media", color="red", icon="trash")
        self.gui_msg = gui.add_markdown("")

        self.gui_upload.on_upload(lambda _e: self.upload(self.gui_upload.value.name, self.gui_upload.value.content))
        self.gui_delete.on_click(lambda _e: self.delete(self.gui_delete_id.value.strip()))

    def upload(self, name: str, content: bytes) -> None:
        """Ingest an uploaded file through the same `MediaStore` path as `POST /v1/media`."""
        try:
            row = asyncio.run(self.svc.media.ingest_stream(_aiter([content]), name))
            self.gui_msg.content = f"Uploaded `{row.id}` ({row.filename}, {row.frame_count} frames)."
        except (UploadTooLarge, ValueError) as exc:
            self.gui_msg.content = f"⚠️ {exc}"
        self.refresh()

    def delete(self, mid: str) -> None:
        """Delete media `mid` unless a job uses it."""
        from app.pipeline.jobs import JobError

        try:
            if any(j.media_id == mid for j in self.svc.jobs.list(1000)):
                raise JobError("media is used by jobs; delete them first", 409)
            ok = self.svc.media.delete(mid)
            self.gui_msg.content = f"Deleted `{mid}`." if ok else f"⚠️ no media `{mid}`"
        except JobError as exc:
            self.gui_msg.content = f"⚠️ {exc}"
        self.refresh()

    def refresh(self) -> None:
        self.gui_table.content = media_table(self.svc.media.list())
        self.on_change()


def build(client, services, api_base: str, on_change) -> MediaBrowser:
    """Add the Media controls to `client`'s GUI (inside the current tab); `on_change()` after a change."""
    return MediaBrowser(client, services, api_base, on_change)


async def _aiter(chunks):
    for c in chunks:
        yield c
