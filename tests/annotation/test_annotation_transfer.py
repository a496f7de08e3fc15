"""The annotation service's wire boundary (app.annotation.transfer): save bodies, zip import / export,
and the REST mapping of its errors (one 409 handler for every stale save)."""

from __future__ import annotations

import base64
import io
import json
import zipfile

import cv2
import numpy as np
import pytest

from app.annotation import transfer
from app.annotation.masks import MaskError, encode_png, rle_encode
from app.annotation.service import AnnotationService, Conflict, NotFound
from app.store.db import Database


@pytest.fixture()
def svc(tmp_path):
    db = Database(f"sqlite:///{tmp_path / 'ann.db'}")
    yield AnnotationService(db, tmp_path / "data")
    db.dispose()


def _image(w=40, h=30, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)


def _mask(w=40, h=30, value=3) -> np.ndarray:
    m = np.zeros((h, w), np.uint8)
    m[5:15, 10:30] = value
    return m


def test_save_bodies_png_json_and_deltas(svc):
    ds = svc.create_dataset("b", "suim")
    it = svc.add_item(ds.id, _image())
    full = _mask()
    r1 = transfer.save_body(svc, it, encode_png(full), "image/png", 0, "ann", "brush")
    assert (r1.version.number, r1.version.tool, r1.version.labelled_px) == (1, "brush", 200)
    assert np.array_equal(svc.mask(it.id), full)
    # a JSON RLE delta applies on the If-Match version; the body's tool counts when the query gives none
    it = svc.item(it.id)
    patch = np.full((2, 3), 6, np.uint8)
    body = json.dumps({"rect": [0, 0, 3, 2], "rle": rle_encode(patch), "tool": "poly"}).encode()
    r2 = transfer.save_body(svc, it, body, "application/json; charset=utf-8", 1, "bob")
    want = full.copy()
    want[0:2, 0:3] = 6
    assert r2.version.tool == "poly" and np.array_equal(svc.mask(it.id), want)
    # a full {png} body replaces everything; the query tool wins over the body's
    it = svc.item(it.id)
    body = json.dumps({"png": base64.b64encode(encode_png(_mask(value=1))).decode(), "tool": "x"}).encode()
    r3 = transfer.save_body(svc, it, body, "", 2, "bob", "fill")
    assert r3.version.tool == "fill" and np.array_equal(svc.mask(it.id), _mask(value=1))


def test_save_body_errors(svc):
    ds = svc.create_dataset("e", "suim")
    it = svc.add_item(ds.id, _image())
    with pytest.raises(MaskError, match="not JSON"):
        transfer.decode_save_body(svc, it, b"{nope", "application/json", 0)
    with pytest.raises(MaskError, match="JSON object"):
        transfer.decode_save_body(svc, it, b"[1]", "application/json", 0)
    with pytest.raises(transfer.UnsupportedMediaType):
        transfer.decode_save_body(svc, it, b"x", "text/plain", 0)
    with pytest.raises(MaskError, match="RLE covers 7"):
        transfer.decode_save_body(svc, it, json.dumps({"rect": [0, 0, 4, 2], "rle": [6, 7]}).encode(), "", 0)
    transfer.save_body(svc, it, encode_png(_mask()), "image/png", 0, "ann")
    with pytest.raises(Conflict) as err:  # `it` was read at v0; the item is at v1 now
        transfer.save_body(svc, it, encode_png(_mask()), "image/png", 0, "bob")
    assert (err.value.expected, err.value.current, err.value.author) == (0, 1, "ann")
    assert svc.item(it.id).head_version == 1


def test_zip_export_import_round_trip(svc, tmp_path):
    ds = svc.create_dataset("zipped", "suim")
    masks = []
    for k in range(2):
        it = svc.add_item(ds.id, _image(seed=k), f"f{k}")
        masks.append(_mask(value=k + 1))
        svc.save_mask(it.id, masks[-1], 0, "ann")
    (tmp_path / "tmp").mkdir()
    z = transfer.export_zip(svc, ds.id, "png", tmp_path / "tmp")
    assert z.filename == "zipped-png.zip" and z.path.parent == z.folder
    names = zipfile.ZipFile(z.path).namelist()
    assert sorted(names) == [
        "images/f0.png",
        "images/f1.png",
        "labelmap.json",
        "manifest.csv",
        "manifest.json",
        "masks/f0.png",
        "masks/f1.png",
    ]
    new_id = transfer.import_zip(svc, z.path, "png", "back", None, max_members=100, max_bytes=10 << 20)
    back = {it.name: svc.mask(it.id) for it in svc.items(new_id)}
    assert sorted(back) == ["f0", "f1"]
    assert all(np.array_equal(back[f"f{k}"], masks[k]) for k in range(2))
    assert svc.dataset(new_id).name == "back"


def test_zip_errors(svc, tmp_path):
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"PK\x03\x04junk")
    with pytest.raises(transfer.UnsupportedMediaType, match="not a readable zip"):
        transfer.import_zip(svc, bad, "png", "x", None, max_members=10, max_bytes=1 << 20)
    with pytest.raises(ValueError, match="format must be one of"):
        transfer.check_format("tar")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for i in range(5):
            zf.writestr(f"images/{i}.png", b"x")
    many = tmp_path / "many.zip"
    many.write_bytes(buf.getvalue())
    with pytest.raises(transfer.ArchiveTooLarge, match="5 members"):
        transfer.import_zip(svc, many, "png", "x", None, max_members=4, max_bytes=1 << 20)
    with pytest.raises(NotFound):
        transfer.export_zip(svc, "nope", "png", tmp_path)


def test_one_409_handler_for_every_stale_save(tmp_path, monkeypatch):
    """Propagate and interpolate answer a lost race with the same 409 body and headers as a stale PUT."""
    from fastapi.testclient import TestClient

    from app.core.config import Settings
    from app.main import create_app

    with TestClient(create_app(Settings(data_dir=tmp_path / "data", dashboard=False))) as c:
        ds = c.post("/v1/datasets", json={"name": "c"}).json()
        ids = []
        for k in range(3):
            ok, buf = cv2.imencode(".png", _image(seed=k))
            ids.append(
                c.post(f"/v1/datasets/{ds['id']}/items", files={"file": (f"{k}.png", buf.tobytes())}).json()["id"]
            )
        assert (
            c.put(
                f"/v1/items/{ids[0]}/annotations",
                content=encode_png(_mask()),
                headers={"If-Match": '"v0"', "content-type": "image/png"},
            ).status_code
            == 200
        )
        ann = c.app.state.services.annotations
        real = ann.save_mask

        def racing(item_id, mask, expected, *a, **kw):  # another client saves first
            real(item_id, mask, expected, "eve", "race")
            return real(item_id, mask, expected, *a, **kw)

        monkeypatch.setattr(ann, "save_mask", racing)
        stale = c.put(
            f"/v1/items/{ids[1]}/annotations",
            content=encode_png(_mask()),
            headers={"If-Match": '"v0"', "content-type": "image/png"},
        )
        prop = c.post(f"/v1/items/{ids[0]}/propagate", json={"save": True, "to_item": ids[2]})
        interp = c.post(f"/v1/datasets/{ds['id']}/interpolate", json={"from_item": ids[0], "to_item": ids[2]})
    for r, item, version in ((stale, ids[1], 1), (prop, ids[2], 1), (interp, ids[1], 2)):
        assert r.status_code == 409, r.text
        assert r.headers["content-type"].startswith("application/problem+json")
        body = r.json()
        url = f"/v1/items/{item}/annotations/{version}"
        assert (body["current_version"], body["current_author"], body["current_url"]) == (version, "eve", url)
        assert r.headers["location"] == url and r.headers["etag"] == f'"v{version}"'
