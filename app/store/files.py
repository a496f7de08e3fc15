"""Files under the data directory: atomic writes, safe names, streamed uploads with a size limit."""

from __future__ import annotations

import hashlib
import json
import re
import unicodedata
import uuid
from pathlib import Path
from typing import Any

from app.media.images import atomic_write_bytes  # one implementation: temp file + fsync + os.replace

_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def new_id() -> str:
    return uuid.uuid4().hex[:16]


def safe_filename(name: str | None, default: str = "upload") -> str:
    """Strip directories and unsafe characters from a client-supplied file name.

    `../../etc/passwd` → `passwd`; `C:\\x\\y.mp4` → `y.mp4`; empty or dot-only names → `default`.
    """
    name = unicodedata.normalize("NFKC", name or "")
    name = name.replace("\\", "/").split("/")[-1]
    name = _SAFE.sub("_", name).strip("._")
    return name[:200] or default


def atomic_write_json(path: Path, obj: Any) -> Path:
    return atomic_write_bytes(path, json.dumps(obj, indent=2, default=str).encode())


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


class UploadTooLarge(Exception):
    def __init__(self, limit: int) -> None:
        super().__init__(f"upload exceeds the configured limit of {limit} bytes")
        self.limit = limit
