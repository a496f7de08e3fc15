"""Storage of the annotation studio on SQLite and (when SEASCOPE_TEST_POSTGRES_URL is set, see
.ci/postgres.sh) PostgreSQL: versions, optimistic concurrency, states, comments, annotators."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from app.annotation.agreement import annotator_agreement
from app.annotation.assist import interpolate, interpolate_masks, propagate, warp_mask
from app.annotation.masks import MaskError, decode_payload, encode_png, rle_decode, rle_encode
from app.annotation.service import AnnotationService, Conflict, NotFound
from app.store.db import Database


@pytest.fixture(params=["sqlite", "postgres"])
def svc(request, tmp_path):
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'ann.db'}"
    else:
        url = os.environ.get("SEASCOPE_TEST_POSTGRES_URL")
        if not url:
            pytest.skip("SEASCOPE_TEST_POSTGRES_URL not set (run .ci/postgres.sh)")
    db = Database(url)
    yield AnnotationService(db, tmp_path / "data")
    db.dispose()


def _scene(w=64, h=48, seed=0):
    rng = np.random.default_rng(seed)
    return rng.integers(0, 255, (h, w, 3), dtype=np.uint8)


def test_versions_are_lossless_and_numbered(svc):
    ds = svc.create_dataset("v", "suim")
    it = svc.add_item(ds.id, _scene())
    assert it.head_version == 0 and svc.version(it.id) is None
    assert not svc.mask(it.id).any()
    m = np.zeros((48, 64), np.uint8)
    m[5:20, 7:30] = 6
    r1 = svc.save_mask(it.id, m, expected=0, author="ann", tool="brush")
    m2 = m.copy()
    m2[30:40, 40:60] = 1
    r2 = svc.save_mask(it.id, m2, expected=1, author="bob", tool="polygon")
    assert (r1.version.number, r2.version.number, r2.item.head_version) == (1, 2, 2)
    assert np.array_equal(svc.mask(it.id, 1), m) and np.array_equal(svc.mask(it.id), m2)
    vs = svc.versions(it.id)
    assert [(v.number, v.author, v.tool) for v in vs] == [(1, "ann", "brush"), (2, "bob", "polygon")]
    assert svc.item(it.id).state == "in_progress"
    with pytest.raises(MaskError):
        svc.save_mask(it.id, np.zeros((10, 10), np.uint8), expected=2)
    with pytest.raises(ValueError):
        svc.save_mask(it.id, np.full((48, 64), 9, np.uint8), expected=2)
    with pytest.raises(NotFound):
        svc.mask(it.id, 7)


def test_stale_base_conflicts_and_names_the_winner(svc):
    ds = svc.create_dataset("c", "saliency")
    it = svc.add_item(ds.id, _scene())
    svc.save_mask(it.id, np.full((48, 64), 255, np.uint8), expected=0, author="ann")
    with pytest.raises(Conflict) as ei:
        svc.save_mask(it.id, np.zeros((48, 64), np.uint8), expected=0, author="bob")
    assert ei.value.current == 1 and ei.value.author == "ann"
    assert svc.mask(it.id).all()  # the winner's version is intact and retrievable


def test_racing_writers_exactly_one_wins(svc):
    ds = svc.create_dataset("race", "suim")
    it = svc.add_item(ds.id, _scene())
    results: list = []
    barrier = threading.Barrier(6)

    def writer(k: int) -> None:
        barrier.wait()
        try:
            svc.save_mask(it.id, np.full((48, 64), k, np.uint8), expected=0, author=f"u{k}")
            results.append(("ok", k))
        except Conflict:
            results.append(("409", k))

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wins = [k for s, k in results if s == "ok"]
    assert len(wins) == 1 and len(results) == 6
    assert svc.item(it.id).head_version == 1 and (svc.mask(it.id) == wins[0]).all()
    files = list((svc.root / ds.id / "masks" / it.id).iterdir())
    assert len(files) == 1  # losers' files were removed


def test_states_comments_annotators_stats(svc):
    ds = svc.create_dataset("s", "suim5")
    a, b = svc.add_item(ds.id, _scene(seed=1)), svc.add_item(ds.id, _scene(seed=2))
    assert [i.seq for i in svc.items(ds.id)] == [0, 1]
    assert svc.neighbour(a.id, 1).id == b.id and svc.neighbour(a.id, -1) is None
    svc.update_item(a.id, state="reviewed", assignee="ann")
    with pytest.raises(ValueError):
        svc.update_item(a.id, state="nope")
    svc.add_comment(a.id, "rev", "fish tail missing")
    assert [c.text for c in svc.comments(a.id)] == ["fish tail missing"]
    tok = svc.add_annotator("ann")
    assert svc.annotator_for(tok).name == "ann" and svc.annotator_for("bad") is None
    st = svc.stats(ds.id)
    assert st["items"] == 2 and st["states"]["reviewed"] == 1 and st["states"]["todo"] == 1
    # suim5 folds PF (2) and SR (7) into background
    r = svc.save_mask(b.id, np.full((48, 64), 7, np.uint8), expected=0)
    assert not svc.mask(b.id).any() and r.version.labelled_px == 0


def test_agreement_between_annotators(svc):
    ds = svc.create_dataset("agr", "saliency")
    it = svc.add_item(ds.id, _scene())
    m = np.zeros((48, 64), np.uint8)
    m[10:30, 10:30] = 255
    svc.save_mask(it.id, m, 0, author="ann")
    m2 = m.copy()
    m2[10:30, 30:40] = 255
    svc.save_mask(it.id, m2, 1, author="bob")
    res = annotator_agreement(svc, ds.id, "ann", "bob")
    assert res["items"] == 1 and res["iou"] == pytest.approx(400 / 600)
    assert 0 < res["mae"] < 0.1


def test_propagation_and_interpolation(svc):
    ds = svc.create_dataset("vid", "suim")
    base = _scene(96, 64, seed=3)
    frames = [np.roll(base, 2 * k, axis=1) for k in range(4)]
    items = [svc.add_item(ds.id, f, frame_index=k) for k, f in enumerate(frames)]
    m = np.zeros((64, 96), np.uint8)
    m[20:40, 20:40] = 6
    svc.save_mask(items[0].id, m, 0)
    target, warped = propagate(svc, items[0].id)
    assert target == items[1].id
    expect = np.roll(m, 2, axis=1)
    assert (warped[10:54, 10:86] == expect[10:54, 10:86]).mean() > 0.97
    m3 = np.zeros((64, 96), np.uint8)
    m3[20:40, 50:70] = 6
    svc.save_mask(items[3].id, m3, 0)
    written = interpolate(svc, items[0].id, items[3].id, author="ann")
    assert written == [items[1].id, items[2].id]
    mid = svc.mask(items[1].id)
    xs = np.flatnonzero((mid == 6).any(0))
    assert abs(xs.min() - 30) <= 1 and abs(xs.max() - 49) <= 1
    assert svc.versions(items[1].id)[-1].tool.startswith("interpolate")


def test_rle_and_delta_payloads():
    rng = np.random.default_rng(0)
    m = rng.integers(0, 3, (7, 9)).astype(np.uint8)
    assert np.array_equal(rle_decode(rle_encode(m), 9, 7), m)
    base = np.zeros((20, 30), np.uint8)
    out = decode_payload({"rect": [3, 4, 9, 7], "rle": rle_encode(m)}, base)
    assert np.array_equal(out[4:11, 3:12], m) and out.sum() == m.sum()
    import base64

    full = decode_payload({"png": base64.b64encode(encode_png(base + 5)).decode()}, base)
    assert (full == 5).all()
    with pytest.raises(MaskError):
        decode_payload({"rect": [25, 0, 9, 7], "rle": rle_encode(m)}, base)
    with pytest.raises(MaskError):
        decode_payload({"rect": [0, 0, 2, 2], "rle": [1, 3]}, base)
    assert interpolate_masks(base, base + 255, 0.5, [0, 255], soft=True).max() == 128
    assert warp_mask(base, _scene(30, 20), _scene(30, 20)).shape == (20, 30)


def test_prelabel_from_a_segmentation_model(tmp_path):
    from types import SimpleNamespace

    from app.annotation.assist import prelabel

    class FakeSeg:
        def predict(self, image):
            h, w = image.shape[:2]
            scores = np.zeros((h // 2, w // 2, 5), np.float32)  # SUIM-Net-style 5-channel scores, half size
            scores[..., 0] = 0.5
            scores[: h // 4, :, 4] = 0.9  # top half: class "FV" (card order below)
            return {"mask": scores}

    card = SimpleNamespace(
        outputs=[SimpleNamespace(name="mask", kind="mask", classes=["BW", "HD", "WR", "RI", "FV"])], params={}
    )
    registry = SimpleNamespace(get=lambda _id: FakeSeg(), card=lambda _id: card)
    db = Database(f"sqlite:///{tmp_path / 'p.db'}")
    svc = AnnotationService(db, tmp_path, registry=registry)
    ds = svc.create_dataset("seg", "suim")
    it = svc.add_item(ds.id, _scene(40, 20))
    m = prelabel(svc, it.id, "fake-suim-net")
    assert m.shape == (20, 40) and (m[:10] == 6).all() and (m[10:] == 0).all()
    sal = svc.create_dataset("sal", "saliency")
    it2 = svc.add_item(sal.id, _scene(40, 20))
    assert set(np.unique(prelabel(svc, it2.id, "fake-suim-net"))) == {0, 255}
    db.dispose()
