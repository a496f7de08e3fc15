"""REST of the annotation studio: datasets, items, If-Match saves (two clients → one 409),
deltas, zip export / import, pre-labels, superpixels, propagation, annotator tokens."""

from __future__ import annotations

import io
import zipfile

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.core.config import Settings
from app.main import create_app


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    data = tmp_path_factory.mktemp("ann-api")
    with TestClient(create_app(Settings(data_dir=data, dashboard=False))) as c:
        yield c


def png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    return buf.tobytes()


def scene(w=80, h=60, shift=0):
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 1] = (60 + 40 * np.sin((xx - shift) / 5.0)).astype(np.uint8)
    img[..., 2] = 120
    img[20:40, 20 + shift : 45 + shift] = (40, 220, 250)
    return img


def make_dataset(client, task="suim", n=2):
    ds = client.post("/v1/datasets", json={"name": f"api-{task}", "task": task}).json()
    items = []
    for k in range(n):
        r = client.post(
            f"/v1/datasets/{ds['id']}/items", files={"file": (f"f{k}.png", png(scene(shift=3 * k)), "image/png")}
        )
        assert r.status_code == 201, r.text
        items.append(r.json())
    return ds, items


def decode(resp) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(resp.content, np.uint8), cv2.IMREAD_UNCHANGED)


def test_two_clients_same_item_one_409(client):
    ds, (it, _) = make_dataset(client)
    ann = client.post("/v1/annotators", json={"name": "ann"}).json()["token"]
    bob = client.post("/v1/annotators", json={"name": "bob"}).json()["token"]
    etag = client.get(f"/v1/items/{it['id']}/annotations").headers["etag"]
    assert etag == '"v0"'
    a = client.put(
        f"/v1/items/{it['id']}/annotations?tool=brush",
        json={"rect": [0, 0, 4, 2], "rle": [6, 8]},
        headers={"If-Match": etag, "X-Annotator-Token": ann},
    )
    b = client.put(
        f"/v1/items/{it['id']}/annotations?tool=polygon",
        json={"rect": [10, 10, 2, 2], "rle": [1, 4]},
        headers={"If-Match": etag, "X-Annotator-Token": bob},
    )
    assert (a.status_code, b.status_code) == (200, 409)
    assert a.headers["etag"] == '"v1"' and a.json()["version"]["author"] == "ann"
    prob = b.json()
    assert b.headers["content-type"].startswith("application/problem+json")
    assert prob["current_version"] == 1 and prob["current_author"] == "ann"
    theirs = client.get(prob["current_url"])  # the other version is retrievable
    assert theirs.status_code == 200 and (decode(theirs)[0, :4] == 6).all()
    # bob rebases on v1 and succeeds; the delta applies on top of ann's pixels
    r = client.put(
        f"/v1/items/{it['id']}/annotations",
        json={"rect": [10, 10, 2, 2], "rle": [1, 4], "tool": "polygon"},
        headers={"If-Match": '"v1"', "X-Annotator-Token": bob},
    )
    assert r.status_code == 200
    head = decode(client.get(f"/v1/items/{it['id']}/annotations/head"))
    assert (head[0, :4] == 6).all() and (head[10:12, 10:12] == 1).all() and head.sum() == 6 * 8 + 4
    vs = client.get(f"/v1/items/{it['id']}/annotations").json()
    assert [(v["number"], v["author"], v["tool"]) for v in vs["data"]] == [(1, "ann", "brush"), (2, "bob", "polygon")]
    assert client.put(f"/v1/items/{it['id']}/annotations", json={}).status_code == 428
    bad = client.put(
        f"/v1/items/{it['id']}/annotations",
        json={"rect": [0, 0, 1, 1], "rle": [1, 1]},
        headers={"If-Match": '"v2"', "X-Annotator-Token": "nope"},
    )
    assert bad.status_code == 401
    full = client.put(
        f"/v1/items/{it['id']}/annotations",
        content=png(np.full((60, 80), 3, np.uint8)),
        headers={"If-Match": '"v2"', "Content-Type": "image/png"},
    )
    assert full.status_code == 200 and (decode(client.get(f"/v1/items/{it['id']}/annotations/3")) == 3).all()
    assert (
        client.put(
            f"/v1/items/{it['id']}/annotations",
            content=b"junk",
            headers={"If-Match": '"v3"', "Content-Type": "image/png"},
        ).status_code
        == 422
    )
    agr = client.get(f"/v1/datasets/{ds['id']}/agreement", params={"a": "ann", "b": "bob"}).json()
    assert agr["items"] == 1 and 0 <= agr["miou"] <= 1


def test_states_comments_and_listing(client):
    ds, (it, it2) = make_dataset(client, "saliency")
    assert client.patch(f"/v1/items/{it['id']}", json={"state": "done"}).json()["state"] == "done"
    assert client.patch(f"/v1/items/{it['id']}", json={"state": "bogus"}).status_code == 422
    client.post(f"/v1/items/{it['id']}/comments", json={"text": "check the edge"})
    got = client.get(f"/v1/items/{it['id']}").json()
    assert got["comments"][0]["text"] == "check the edge" and got["next"] == it2["id"] and got["task"] == "saliency"
    assert client.get(f"/v1/datasets/{ds['id']}/items", params={"state": "done"}).json()["count"] == 1
    listed = {d["id"]: d for d in client.get("/v1/datasets").json()["data"]}
    assert listed[ds["id"]]["stats"]["states"]["done"] == 1
    assert client.get("/v1/datasets/nope").status_code == 404
    ann = client.post("/v1/annotators", json={"name": "ann2"}).json()["token"]
    rev = client.post("/v1/annotators", json={"name": "rev", "role": "reviewer"}).json()["token"]
    assert (
        client.patch(
            f"/v1/items/{it['id']}", json={"state": "reviewed"}, headers={"X-Annotator-Token": ann}
        ).status_code
        == 403
    )
    assert (
        client.patch(f"/v1/items/{it['id']}", json={"state": "reviewed"}, headers={"X-Annotator-Token": rev}).json()[
            "state"
        ]
        == "reviewed"
    )
    assert client.get("/v1/annotators/me", headers={"X-Annotator-Token": rev}).json()["name"] == "rev"
    assert client.get("/v1/items/nope/annotations").status_code == 404


def test_export_import_zip_round_trip(client):
    ds, items = make_dataset(client)
    for k, it in enumerate(items):
        m = np.zeros((60, 80), np.uint8)
        m[5 + k : 30, 10:50] = k + 4
        assert (
            client.put(
                f"/v1/items/{it['id']}/annotations",
                content=png(m),
                headers={"If-Match": '"v0"', "Content-Type": "image/png"},
            ).status_code
            == 200
        )
    for fmt in ("suim", "coco", "png"):
        z = client.get(f"/v1/datasets/{ds['id']}/export", params={"format": fmt})
        assert z.status_code == 200 and z.headers["content-type"] == "application/zip"
        names = zipfile.ZipFile(io.BytesIO(z.content)).namelist()
        assert "manifest.json" in names
        r = client.post(
            "/v1/datasets/import",
            files={"file": ("d.zip", z.content, "application/zip")},
            data={"format": fmt, "name": f"re-{fmt}"},
        )
        assert r.status_code == 201, r.text
        new_items = client.get(f"/v1/datasets/{r.json()['id']}/items").json()["data"]
        for a, b in zip(items, new_items):
            ma = decode(client.get(f"/v1/items/{a['id']}/annotations/head"))
            mb = decode(client.get(f"/v1/items/{b['id']}/annotations/head"))
            assert np.array_equal(ma, mb)
    assert (
        client.post(
            "/v1/datasets/import",
            files={"file": ("d.zip", b"nope", "application/zip")},
            data={"format": "png", "name": "x"},
        ).status_code
        == 415
    )


def test_assist_endpoints(client):
    ds, (a, b) = make_dataset(client, "saliency")
    tasks = client.get("/v1/datasets/tasks").json()
    assert {"suim", "saliency"} <= {t["id"] for t in tasks["tasks"]}
    assert any(m["id"] == "spectral-residual" for m in tasks["prelabel_models"])
    r = client.post(f"/v1/items/{a['id']}/prelabel", json={"model": "spectral-residual", "threshold": 0.3})
    m = decode(r)
    assert r.status_code == 200 and m.shape == (60, 80) and set(np.unique(m)) <= {0, 255} and m.any()
    assert client.post(f"/v1/items/{a['id']}/prelabel", json={"model": "nope"}).status_code == 404
    sp = decode(client.get(f"/v1/items/{a['id']}/superpixels", params={"n": 50}))
    labels = sp[..., 2].astype(np.int32) | (sp[..., 1].astype(np.int32) << 8)
    assert sp.shape == (60, 80, 3) and 10 <= len(np.unique(labels)) <= 200
    views = [v["id"] for v in tasks["views"]]
    enh = client.get(f"/v1/items/{a['id']}/image", params={"view": views[1]})
    assert enh.status_code == 200 and decode(enh).shape[:2] == (60, 80)  # raw-frame grid
    assert client.get(f"/v1/items/{a['id']}/image", params={"view": "nope"}).status_code == 404
    mask = np.zeros((60, 80), np.uint8)
    mask[20:40, 20:45] = 255
    client.put(
        f"/v1/items/{a['id']}/annotations", content=png(mask), headers={"If-Match": "*", "Content-Type": "image/png"}
    )
    r = client.post(f"/v1/items/{a['id']}/propagate", json={"save": True})
    assert (
        r.status_code == 200
        and r.json()["item"]["id"] == b["id"]
        and r.json()["version"]["tool"].startswith("propagate")
    )
    warped = decode(client.get(f"/v1/items/{b['id']}/annotations/head"))
    assert warped[25:35, 26:45].all() and not warped[:, :15].any()
    assert client.post(f"/v1/items/{b['id']}/propagate", json={}).status_code == 404  # last frame


def test_dataset_from_video_frames_and_copy(client, tmp_path):
    path = tmp_path / "clip.mp4"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (64, 48))
    for k in range(12):
        vw.write(scene(64, 48, shift=k))
    vw.release()
    media = client.post("/v1/media", files={"file": ("clip.mp4", path.read_bytes(), "video/mp4")})
    assert media.status_code == 201, media.text
    r = client.post("/v1/datasets", json={"name": "frames", "task": "suim", "media_id": media.json()["id"], "step": 4})
    assert r.status_code == 201, r.text
    items = client.get(f"/v1/datasets/{r.json()['id']}/items").json()["data"]
    assert [i["frame_index"] for i in items] == [0, 4, 8] and items[0]["width"] == 64
    assert client.post("/v1/datasets", json={"name": "x", "media_id": "nope"}).status_code == 404
    m = np.zeros((48, 64), np.uint8)
    m[10:20, 10:20] = 5
    client.put(
        f"/v1/items/{items[0]['id']}/annotations",
        content=png(m),
        headers={"If-Match": '"v0"', "Content-Type": "image/png"},
    )
    cp = client.post("/v1/datasets", json={"name": "copy", "task": "suim", "source_dataset": r.json()["id"]}).json()
    first = client.get(f"/v1/datasets/{cp['id']}/items").json()["data"][0]
    assert np.array_equal(decode(client.get(f"/v1/items/{first['id']}/annotations/head")), m)
