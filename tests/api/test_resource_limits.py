"""Pixel limit (from the header, before decoding) and dataset-import zip limits, with clear 4xx errors."""

from __future__ import annotations

import io
import zipfile

import cv2
import numpy as np
import pytest
from conftest import index_clip, underwater_image
from fastapi.testclient import TestClient


@pytest.fixture(autouse=True)
def _restore_pixel_limit():
    from app.media.images import max_pixels, set_max_pixels

    before = max_pixels()
    yield
    set_max_pixels(before)


def _client(tmp_path, **kw):
    from app.core.config import Settings
    from app.main import create_app

    kw = {"max_upload_mb": 4.0, **kw}
    return TestClient(create_app(Settings(data_dir=tmp_path / "data", dashboard=False, intra_op_threads=1, **kw)))


def _png(img) -> bytes:
    return cv2.imencode(".png", img)[1].tobytes()


@pytest.fixture(scope="module")
def huge_png() -> bytes:
    """A 9000×9000 PNG of one colour: 81 MP, a few hundred kB on disk."""
    data = _png(np.zeros((9000, 9000), np.uint8))
    assert len(data) < 1024 * 1024
    return data


def test_9000_square_png_is_413_before_decoding(tmp_path, huge_png):
    from app.media import MediaError, decode_image

    with pytest.raises(MediaError) as e:
        decode_image(huge_png)
    assert e.value.status == 413 and "9000x9000" in str(e.value)
    with _client(tmp_path) as c:
        for path, field in (
            ("/v1/infer/gw-clahe", "file"),
            ("/v1/media", "file"),
            ("/v1/metrics/uiqm", "file"),
            ("/v1/gestures/recognize?model=robochatgest-classical", "file"),
        ):
            r = c.post(path, files={field: ("huge.png", huge_png, "image/png")})
            assert r.status_code == 413, (path, r.status_code, r.text[:200])
            assert r.headers["content-type"] == "application/problem+json"
            assert "SEASCOPE_MAX_IMAGE_PIXELS" in r.json()["detail"]
        assert c.get("/v1/media").json()["count"] == 0
        assert not list((tmp_path / "data" / "tmp").iterdir())


def test_stored_media_frames_over_the_limit_are_413(tmp_path):
    big_img = _png(underwater_image(1200, 1000))  # 1.2 MP
    clip = index_clip(tmp_path / "wide.mp4", n=3, size=(1280, 800))  # 1.02 MP frames
    with _client(tmp_path) as c:
        img_id = c.post("/v1/media", files={"file": ("a.png", big_img, "image/png")}).json()["id"]
        with open(clip, "rb") as fh:
            vid_id = c.post("/v1/media", files={"file": ("wide.mp4", fh, "video/mp4")}).json()["id"]
        assert c.get(f"/v1/media/{img_id}/frames/0").status_code == 200
    with _client(tmp_path, max_image_pixels=1_000_000) as c:  # the operator lowers the limit and restarts
        for mid in (img_id, vid_id):
            for url in (f"/v1/media/{mid}/frames/0", f"/v1/media/{mid}/frame?t=0"):
                r = c.get(url)
                assert r.status_code == 413, (url, r.text)
                assert "MP" in r.json()["detail"]
        small = _png(underwater_image(160, 120))
        r = c.post("/v1/infer/gw-clahe?images=false", files={"file": ("s.png", small, "image/png")})
        assert r.status_code == 200


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def _import(c, data: bytes, fmt: str = "suim"):
    return c.post(
        "/v1/datasets/import", files={"file": ("d.zip", data, "application/zip")}, data={"format": fmt, "name": "imp"}
    )


def test_zip_bomb_refused_before_extraction(tmp_path):
    bomb = _zip({f"images/{i}.png": b"\0" * (8 * 1024 * 1024) for i in range(4)})  # 32 MiB from ~32 kB
    assert len(bomb) < 200 * 1024
    with _client(tmp_path, max_zip_extract_mb=16.0) as c:
        r = _import(c, bomb)
        assert r.status_code == 413, r.text
        assert "SEASCOPE_MAX_ZIP_EXTRACT_MB" in r.json()["detail"]
        assert c.get("/v1/datasets").json()["count"] == 0
        assert not list((tmp_path / "data" / "tmp").iterdir())


def test_high_ratio_zip_bomb_refused_under_default_limits(tmp_path):
    """Under the default 4 GiB extraction limit, a bomb is still refused up front by its expansion ratio."""
    bomb = _zip({f"images/{i}.png": b"\0" * (40 * 1024 * 1024) for i in range(2)})  # 80 MiB from ~80 kB
    with _client(tmp_path) as c:
        r = _import(c, bomb)
        assert r.status_code == 413, r.text
        assert "SEASCOPE_MAX_ZIP_RATIO" in r.json()["detail"]
        assert not list((tmp_path / "data" / "tmp").iterdir())


def test_zip_member_count_limit(tmp_path):
    many = _zip({f"images/{i}.txt": b"x" for i in range(30)})
    with _client(tmp_path, max_zip_members=20) as c:
        r = _import(c, many)
        assert r.status_code == 413 and "SEASCOPE_MAX_ZIP_MEMBERS" in r.json()["detail"]


def test_extract_zip_streams_and_stops_at_the_limit(tmp_path, monkeypatch):
    from app.annotation import interop

    z = tmp_path / "a.zip"
    z.write_bytes(_zip({"a.bin": b"\1" * 300_000, "b.bin": b"\2" * 300_000}))
    reads: list[int] = []
    real_open = zipfile.ZipFile.open

    def spy_open(self, *a, **kw):
        fh = real_open(self, *a, **kw)
        real_read = fh.read
        fh.read = lambda n=-1: (reads.append(n), real_read(n))[1]
        return fh

    monkeypatch.setattr(zipfile.ZipFile, "open", spy_open)
    out = interop.extract_zip(z, tmp_path / "x", 10, 10_000_000, chunk=65536)
    assert (out / "a.bin").read_bytes() == b"\1" * 300_000 and (out / "b.bin").stat().st_size == 300_000
    assert reads and all(0 < n <= 65536 for n in reads)  # bounded reads, never a whole member
    with pytest.raises(interop.ArchiveTooLarge):
        interop.extract_zip(z, tmp_path / "y", 10, 500_000)
    with pytest.raises(ValueError, match="escapes"):
        bad = tmp_path / "bad.zip"
        bad.write_bytes(_zip({"../evil.txt": b"x"}))
        interop.extract_zip(bad, tmp_path / "z", 10, 1000)
    assert not (tmp_path / "evil.txt").exists()


def test_undecodable_images_in_an_import_are_a_clear_4xx(tmp_path):
    good = _png(underwater_image(32, 24))
    cases = {
        "bad mask": {"images/a.png": good, "masks/a.bmp": b"not a bitmap at all"},
        "bad image": {
            "images/a.png": b"\x89PNG garbage",
            "masks/a.bmp": cv2.imencode(".bmp", np.zeros((24, 32, 3), np.uint8))[1].tobytes(),
        },
    }
    with _client(tmp_path) as c:
        for name, members in cases.items():
            r = _import(c, _zip(members))
            assert r.status_code == 422, (name, r.status_code, r.text[:300])
            detail = r.json()["detail"]
            assert "a." in detail and str(tmp_path) not in detail and "/tmp" not in detail, detail
        assert c.get("/v1/datasets").json()["count"] == 0  # nothing half-imported
        huge = _png(np.zeros((9000, 9000), np.uint8))
        r = _import(c, _zip({"images/a.png": huge}), fmt="png")
        assert r.status_code == 413 and "MP" in r.json()["detail"]
        r = c.post(
            "/v1/datasets/import",
            files={"file": ("d.zip", b"PK\x03\x04broken", "application/zip")},
            data={"format": "suim", "name": "x"},
        )
        assert r.status_code == 415
