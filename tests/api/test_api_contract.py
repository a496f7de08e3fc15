"""Smaller contract items: upload routes declare their multipart body in the spec, timestamps carry
their timezone, and error bodies never show absolute server paths."""

from __future__ import annotations

import datetime as dt

from conftest import jpeg_bytes, underwater_image

UPLOADS = {
    ("post", "/v1/media"): "file",
    ("post", "/v1/infer/{model_or_pipeline}"): "file",
    ("post", "/v1/metrics/{name}"): "pred",
    ("post", "/v1/datasets/import"): "file",
    ("post", "/v1/datasets/{dataset_id}/items"): "file",
    ("post", "/v1/gestures/recognize"): "file",
    ("post", "/v1/follow/detect"): "file",
    ("post", "/v1/follow/step"): "file",
    ("post", "/v1/follow/sessions/{sid}/step"): "file",
    ("post", "/v1/pose/relative"): "leader_left",
    ("post", "/v1/pose/sfm"): "images",
}


def test_upload_routes_declare_their_multipart_body(client):
    spec = client.get("/openapi.json").json()
    for (method, path), field in UPLOADS.items():
        body = spec["paths"][path][method].get("requestBody")
        assert body, (path, "no requestBody")
        schema = body["content"]["multipart/form-data"]["schema"]
        prop = schema["properties"][field]
        assert prop.get("format") == "binary" or prop.get("items", {}).get("format") == "binary", (path, prop)
    put = spec["paths"]["/v1/items/{item_id}/annotations"]["put"]["requestBody"]["content"]
    assert {"image/png", "application/json"} <= set(put)


def _aware(s: str) -> dt.datetime:
    t = dt.datetime.fromisoformat(s)
    assert t.tzinfo is not None and t.utcoffset() == dt.timedelta(0), s
    return t


def test_timestamps_carry_utc_offset(client, clip):
    with open(clip, "rb") as fh:
        m = client.post("/v1/media", files={"file": ("clip.mp4", fh, "video/mp4")}).json()
    t = _aware(m["created_at"])
    assert abs((dt.datetime.now(dt.timezone.utc) - t).total_seconds()) < 120
    _aware(client.get("/v1/media").json()["data"][0]["created_at"])
    job = client.post("/v1/jobs", json={"media_id": m["id"], "pipeline": "gw-clahe", "stop": 2}).json()
    _aware(job["created_at"])
    _aware(client.get(f"/v1/jobs/{job['id']}").json()["created_at"])
    ds = client.post("/v1/datasets", json={"name": "d"}).json()
    _aware(ds["created_at"])


def test_error_bodies_hide_server_paths(client, settings):
    from app.api.problems import scrub_paths

    data_dir = str(settings.data_dir.resolve())
    assert scrub_paths(f"cannot read mask {data_dir}/tmp/ann-import-1/x/masks/a.bmp") == "cannot read mask a.bmp"
    assert scrub_paths("see /v1/items/abc/annotations/3") == "see /v1/items/abc/annotations/3"
    ds = client.post("/v1/datasets", json={"name": "d"}).json()
    # an item whose image file vanished from disk: the error names the file, not where it lives
    img = jpeg_bytes(underwater_image(32, 24))
    item = client.post(f"/v1/datasets/{ds['id']}/items", files={"file": ("a.jpg", img, "image/jpeg")}).json()
    ann = client.app.state.services.annotations
    ann.image_path(ann.item(item["id"])).unlink()
    for r in (
        client.get(f"/v1/items/{item['id']}/image?view=gw-clahe"),
        client.get(f"/v1/items/{item['id']}/superpixels"),
    ):
        assert 400 <= r.status_code < 500, r.text
        assert data_dir not in r.text and str(settings.data_dir) not in r.text, r.text
