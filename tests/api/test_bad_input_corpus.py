"""A corpus of hostile uploads (truncated, pixel and zip bombs, traversal names, lying headers) sent to the
upload routes: each gets its 4xx, the process's peak memory barely moves, and nothing is left on disk."""

from __future__ import annotations

import io
import struct
import zipfile
import zlib
from pathlib import Path

import cv2
import pytest
from conftest import jpeg_bytes, underwater_image
from fastapi.testclient import TestClient

HWM = Path("/proc/self/status")
CLEAR_REFS = Path("/proc/self/clear_refs")


def _peak_mb() -> int:
    for line in HWM.read_text().splitlines():
        if line.startswith("VmHWM"):
            return int(line.split()[1]) // 1024
    raise RuntimeError("no VmHWM")


def _rss_mb() -> int:
    for line in HWM.read_text().splitlines():
        if line.startswith("VmRSS"):
            return int(line.split()[1]) // 1024
    raise RuntimeError("no VmRSS")


def _reset_peak() -> bool:
    try:
        CLEAR_REFS.write_text("5")
        return True
    except OSError:
        return False


def _png_header_only(w: int, h: int) -> bytes:
    """A valid PNG whose header claims w×h but whose data is one tiny compressed row (a pixel bomb)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


JPEG = jpeg_bytes(underwater_image(96, 72))
PNG = cv2.imencode(".png", underwater_image(96, 72))[1].tobytes()
CORPUS = {
    "empty": (b"", (415,)),
    "truncated jpeg": (JPEG[: len(JPEG) // 2], (415,)),
    "truncated png": (PNG[: len(PNG) - 20], (415,)),
    "text named .png": (b"GIF? no, just text\n" * 50, (415,)),
    "png claiming 9000x9000": (_png_header_only(9000, 9000), (413,)),
    "png claiming 60000x60000": (_png_header_only(60000, 60000), (413,)),
    "zip of a 9000x9000 png": (_zip({"a.png": _png_header_only(9000, 9000)}), (413, 415)),
    "zip with traversal names": (_zip({"../../evil.png": PNG, "/abs/evil.png": PNG}), None),
    "zip bomb (text)": (_zip({"a.png": b"\0" * (64 * 1024 * 1024)}), (415,)),
}


@pytest.fixture(scope="module")
def corpus_client(tmp_path_factory):
    from app.core.config import Settings
    from app.main import create_app

    data = tmp_path_factory.mktemp("corpus") / "data"
    with TestClient(create_app(Settings(data_dir=data, dashboard=False, max_upload_mb=8.0, intra_op_threads=1))) as c:
        c.data_dir = data
        yield c


@pytest.mark.parametrize("name", list(CORPUS))
@pytest.mark.parametrize("route", ["/v1/media", "/v1/infer/gw-clahe?images=false"])
def test_hostile_upload(corpus_client, name, route):
    c = corpus_client
    payload, statuses = CORPUS[name]
    if route.startswith("/v1/infer") and name.startswith("zip"):
        statuses = (415,)  # a zip is no image
    before = {p for p in c.data_dir.rglob("*") if p.is_file() and "seascope.db" not in p.name}
    media_before = c.get("/v1/media").json()["count"]
    tracked = _reset_peak()
    base = _rss_mb()
    r = c.post(route, files={"file": ("../../../etc/x.png", payload, "application/octet-stream")})
    grew = _peak_mb() - base if tracked else 0
    if statuses is None:  # traversal names inside a zip: accepted as media, but nothing written outside
        assert r.status_code in (201, 415), r.text
        assert not (c.data_dir.parent / "evil.png").exists() and not Path("/abs/evil.png").exists()
    else:
        assert r.status_code in statuses, (name, route, r.status_code, r.text[:200])
        assert r.headers["content-type"] == "application/problem+json" and r.json()["detail"]
        assert c.get("/v1/media").json()["count"] == media_before
        after = {p for p in c.data_dir.rglob("*") if p.is_file() and "seascope.db" not in p.name}
        assert after <= before, sorted(map(str, after - before))
    assert grew < 300, f"{name} on {route}: peak memory grew {grew} MB"
    assert "/etc/x.png" not in r.text and str(c.data_dir) not in r.text
