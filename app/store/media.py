"""Uploaded media: streamed to disk under a size limit, sniffed by content, probed, registered.

Nothing partial is ever left behind: the upload is written to `data_dir/tmp/`, validated, then
moved into `data_dir/media/<id>/` with one `os.replace`; any failure deletes the temp file.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import AsyncIterator, Callable, Iterator
from pathlib import Path
from typing import Any

from sqlalchemy import select

from app.media import MediaError, open_media, sniff
from app.store.db import Database, MediaRow
from app.store.files import UploadTooLarge, new_id, safe_filename

ACCEPTED = ("jpeg", "png", "bmp", "tiff", "webp", "mp4", "mkv", "avi", "zip")
_EXT = {
    "jpeg": ".jpg",
    "png": ".png",
    "bmp": ".bmp",
    "tiff": ".tif",
    "webp": ".webp",
    "mp4": ".mp4",
    "mkv": ".mkv",
    "avi": ".avi",
    "zip": ".zip",
}


class MediaStore:
    def __init__(self, db: Database, data_dir: Path, max_bytes: int) -> None:
        self.db = db
        self.root = Path(data_dir) / "media"
        self.tmp = Path(data_dir) / "tmp"
        self.max_bytes = max_bytes
        self.root.mkdir(parents=True, exist_ok=True)
        self.tmp.mkdir(parents=True, exist_ok=True)

    # -- ingest ----------------------------------------------------------------------------
    async def ingest_stream(
        self,
        chunks: AsyncIterator[bytes],
        filename: str | Callable[[], str | None] | None,
        run: Callable[..., Any] | None = None,
    ) -> MediaRow:
        """Stream `chunks` to a temp file (limit enforced as they arrive), then validate and register.

        `filename` may be a callable, read after the stream ends (multipart names arrive with the part).
        `run`, when given, is an async runner (e.g. the API's bounded worker pool, ``HeavyPool.run``) that
        the blocking validation + probing + registration is handed to, off the event loop.
        """
        fd, tmp = tempfile.mkstemp(dir=self.tmp, suffix=".upload")
        h = hashlib.sha256()
        size = 0
        try:
            with os.fdopen(fd, "wb") as fh:
                async for chunk in chunks:
                    size += len(chunk)
                    if size > self.max_bytes:
                        raise UploadTooLarge(self.max_bytes)
                    h.update(chunk)
                    fh.write(chunk)
            name = filename() if callable(filename) else filename
            if run is not None:
                return await run(self._register, Path(tmp), name, size, h.hexdigest())
            return self._register(Path(tmp), name, size, h.hexdigest())
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def ingest_file(self, path: Path, filename: str | None = None, copy: bool = True) -> MediaRow:
        """Register a local file (CLI, sample footage). The original is copied, never moved."""
        path = Path(path)
        size = path.stat().st_size
        if size > self.max_bytes:
            raise UploadTooLarge(self.max_bytes)
        fd, tmp = tempfile.mkstemp(dir=self.tmp, suffix=".upload")
        os.close(fd)
        try:
            shutil.copyfile(path, tmp)
            h = hashlib.sha256(Path(tmp).read_bytes()).hexdigest()
            return self._register(Path(tmp), filename or path.name, size, h)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def _register(self, tmp: Path, filename: str | None, size: int, digest: str) -> MediaRow:
        if size == 0:
            raise MediaError("empty upload (0 bytes)", status=415)
        with open(tmp, "rb") as fh:
            fmt = sniff(fh.read(64))
        if fmt not in ACCEPTED:
            raise MediaError(
                "unsupported media: content is not JPEG, PNG, BMP, TIFF, WebP, MP4/MOV, MKV, AVI or ZIP", status=415
            )
        name = safe_filename(filename, default="upload")
        stem = Path(name).stem or "upload"
        final_name = stem + _EXT[fmt]
        with open_media(tmp) as src:  # raises MediaError(415) when undecodable / truncated
            info = src.info
        mid = new_id()
        folder = self.root / mid
        folder.mkdir(parents=True)
        final = folder / final_name
        os.replace(tmp, final)
        row = MediaRow(
            id=mid,
            filename=name,
            path=str(final),
            kind=info.kind,
            container=info.container,
            codec=info.codec,
            width=info.width,
            height=info.height,
            fps=info.fps,
            frame_count=info.frame_count,
            duration_s=info.duration_s,
            size_bytes=size,
            sha256=digest,
        )
        try:
            with self.db.session() as s:
                s.add(row)
        except Exception:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        return row

    # -- queries ---------------------------------------------------------------------------
    def get(self, media_id: str) -> MediaRow | None:
        with self.db.session() as s:
            return s.get(MediaRow, media_id)

    def list(self) -> list[MediaRow]:
        with self.db.session() as s:
            return list(s.scalars(select(MediaRow).order_by(MediaRow.created_at.desc())))

    def find_by_sha(self, digest: str) -> MediaRow | None:
        with self.db.session() as s:
            return s.scalars(select(MediaRow).where(MediaRow.sha256 == digest)).first()

    def delete(self, media_id: str) -> bool:
        with self.db.session() as s:
            row = s.get(MediaRow, media_id)
            if row is None:
                return False
            s.delete(row)
        shutil.rmtree(self.root / media_id, ignore_errors=True)
        return True

    def iter_rows(self) -> Iterator[MediaRow]:
        yield from self.list()
