"""Media upload for the API: the bytes stream to a temp file under the data dir on the event loop,
and the validation and probing (a full decode for images, an index for videos) run on a heavy worker.

Same contract as `MediaStore.ingest_stream`: the limit is enforced as bytes arrive and nothing partial
is left behind.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import AsyncIterator, Callable
from pathlib import Path

from app.api.heavy import HeavyPool
from app.store.files import UploadTooLarge
from app.store.media import MediaStore


async def ingest_upload(store: MediaStore, heavy: HeavyPool, chunks: AsyncIterator[bytes],
                        filename: Callable[[], str | None]):
    fd, tmp = tempfile.mkstemp(dir=store.tmp, suffix=".upload")
    h = hashlib.sha256()
    size = 0
    try:
        with os.fdopen(fd, "wb") as fh:
            async for chunk in chunks:
                size += len(chunk)
                if size > store.max_bytes:
                    raise UploadTooLarge(store.max_bytes)
                h.update(chunk)
                fh.write(chunk)
        return await heavy.run(store._register, Path(tmp), filename(), size, h.hexdigest())
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
