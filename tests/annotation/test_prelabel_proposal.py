"""Pre-labels are a proposal layer: asking for one never touches the saved labels; accepting it
(all, or per class / region) creates exactly one new version; the default model fits the task."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from app.annotation.assist import merge_proposal


def _png(img: np.ndarray) -> bytes:
    return cv2.imencode(".png", img)[1].tobytes()


def _decode(r) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_UNCHANGED)


def _scene(w: int = 96, h: int = 64) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = (90 + 50 * np.sin(xx / 6.0)).astype(np.uint8)
    img[..., 1] = 110
    img[..., 2] = 40
    img[20:44, 30:70] = (200, 180, 60)
    return img


def test_merge_proposal_keeps_what_is_not_accepted():
    cur = np.zeros((4, 6), np.uint8)
    cur[:, :2] = 1  # the annotator's diver
    prop = np.full((4, 6), 5, np.uint8)  # the model says reef everywhere
    prop[0] = 7
    assert (merge_proposal(cur, prop) == prop).all()
    only7 = merge_proposal(cur, prop, classes=[7])
    assert (only7[0] == 7).all() and (only7[1:, :2] == 1).all() and (only7[1:, 2:] == 0).all()
    boxed = merge_proposal(cur, prop, region=(4, 1, 5, 5))
    assert (boxed[1:, 4:] == 5).all() and (boxed[:, :4] == cur[:, :4]).all() and (boxed[0] == cur[0]).all()
    keep = merge_proposal(cur, prop, only_unlabelled=True)
    assert (keep[:, :2] == 1).all() and (keep[1:, 2:] == 5).all()
    with pytest.raises(ValueError):
        merge_proposal(cur, prop[:2])
    with pytest.raises(ValueError):
        merge_proposal(cur, prop, region=(0, 0, 0, 3))


def test_prelabel_on_labelled_suim_item_is_untouched_until_accepted(client):
    tasks = client.get("/v1/datasets/tasks").json()
    assert tasks["prelabel_defaults"]["suim"] in {m["id"] for m in tasks["prelabel_models"] if m["task"] == "segment"}
    assert tasks["prelabel_defaults"]["saliency"] in {
        m["id"] for m in tasks["prelabel_models"] if m["task"] == "saliency"
    }
    ds = client.post("/v1/datasets", json={"name": "labelled", "task": "suim"}).json()
    it = client.post(f"/v1/datasets/{ds['id']}/items", files={"file": ("f.png", _png(_scene()), "image/png")}).json()
    labels = np.zeros((64, 96), np.uint8)
    labels[5:30, 5:40] = 1  # HD diver
    labels[35:60, 50:90] = 4  # RO robot
    labels[40:64, 0:30] = 5  # RI reef
    r = client.put(
        f"/v1/items/{it['id']}/annotations",
        content=_png(labels),
        headers={"If-Match": '"v0"', "Content-Type": "image/png"},
    )
    assert r.status_code == 200, r.text

    def versions():
        return client.get(f"/v1/items/{it['id']}/annotations").json()["data"]

    def head():
        return _decode(client.get(f"/v1/items/{it['id']}/annotations/head"))

    before = versions()
    # no model named: the SUIM task gets the segmentation default, not a saliency blob
    p = client.post(f"/v1/items/{it['id']}/prelabel", json={})
    assert p.status_code == 200, p.text
    assert p.headers["x-model"] == tasks["prelabel_defaults"]["suim"] and p.headers["x-saved"] == "false"
    proposal = _decode(p)
    assert proposal.shape == labels.shape and set(np.unique(proposal)) <= set(range(8))
    pixels = {int(k): v for k, v in json.loads(p.headers["x-proposal-pixels"]).items()}
    assert sum(pixels.values()) == labels.size and pixels == {
        int(v): int((proposal == v).sum()) for v in np.unique(proposal)
    }
    assert versions() == before and np.array_equal(head(), labels)  # nothing saved, nothing replaced

    # accept without If-Match → 428, nothing written; with a stale base → 409, nothing written
    assert client.post(f"/v1/items/{it['id']}/prelabel/accept", json={}).status_code == 428
    stale = client.post(f"/v1/items/{it['id']}/prelabel/accept", json={}, headers={"If-Match": '"v0"'})
    assert stale.status_code == 409 and versions() == before

    # accept one class inside a region: one new version, the rest of the labels kept
    cls = int(max(pixels, key=pixels.get))
    region = [0, 0, 48, 64]
    a = client.post(
        f"/v1/items/{it['id']}/prelabel/accept", json={"classes": [cls], "region": region}, headers={"If-Match": '"v1"'}
    )
    assert a.status_code == 200, a.text
    assert a.json()["version"]["number"] == 2 and a.headers["etag"] == '"v2"'
    assert len(versions()) == len(before) + 1 and a.json()["version"]["tool"].startswith("prelabel:")
    got = head()
    take = np.zeros(labels.shape, bool)
    take[:, :48] = proposal[:, :48] == cls
    assert np.array_equal(got[take], proposal[take]) and np.array_equal(got[~take], labels[~take])

    # accept all: the proposal becomes the mask, again exactly one version
    a = client.post(f"/v1/items/{it['id']}/prelabel/accept", json={}, headers={"If-Match": '"v2"'})
    assert a.status_code == 200 and len(versions()) == len(before) + 2 and np.array_equal(head(), proposal)
    assert client.post("/v1/items/nope/prelabel/accept", json={}, headers={"If-Match": "*"}).status_code == 404
    for bad in ({"classes": [300]}, {"region": [0, 0, -5, 4]}, {"region": [1, 2]}):
        r = client.post(f"/v1/items/{it['id']}/prelabel/accept", json=bad, headers={"If-Match": '"v3"'})
        assert r.status_code == 422, (bad, r.text)
    assert len(versions()) == len(before) + 2
