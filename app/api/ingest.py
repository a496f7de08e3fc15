"""Media upload for the API: the bytes stream to a temp file under the data dir on the event loop,
and the validation and probing (a full decode for images, an index for videos) run on a heavy worker.

Same contract as `MediaStore.ingest_stream`: the limit is enforced as bytes arrive and nothing partial
is left behind.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable

from app.api.heavy import HeavyPool
from app.store.media import MediaStore


async def ingest_upload(
    store: MediaStore, heavy: HeavyPool, chunks: AsyncIterator[bytes], filename: Callable[[], str | None]
):
    return await store.ingest_stream(chunks, filename, run=heavy.run)
