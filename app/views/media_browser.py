"""Media tab: list, upload (small files through viser; large ones through FastAPI's upload page),
delete. Upload and delete go through the same `MediaStore` as `POST /v1/media`."""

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

        @self.gui_upload.on_upload
        def _(_e) -> None:
            f = self.gui_upload.value
            try:
                row = asyncio.run(self.svc.media.ingest_stream(_aiter([f.content]), f.name))
                self.gui_msg.content = f"Uploaded `{row.id}` ({row.filename}, {row.frame_count} frames)."
            except UploadTooLarge as exc:
                self.gui_msg.content = f"⚠️ {exc}"
            except ValueError as exc:
                self.gui_msg.content = f"⚠️ {exc}"
            self.refresh()

        @self.gui_delete.on_click
        def _(_e) -> None:
            mid = self.gui_delete_id.value.strip()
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


async def _aiter(chunks):
    for c in chunks:
        yield c
