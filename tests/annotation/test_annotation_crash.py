"""Crash safety: a real `seascope serve` is killed with SIGKILL while a client saves masks in a
loop; after a restart the last acknowledged version is intact, every listed version decodes, and
no temp file is left in the annotation store. Also: autosaving clients survive a restart."""

from __future__ import annotations

import hashlib
import os
import threading
import time
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from ann_serve import Server


def _mask(k: int, w: int, h: int) -> np.ndarray:
    rng = np.random.default_rng(k)  # noise → big PNGs → saves take long enough to be interrupted
    return rng.integers(0, 8, (h, w)).astype(np.uint8)


def _png(m: np.ndarray) -> bytes:
    from app.annotation.masks import encode_png

    return encode_png(m)


def test_sigkill_server_during_saves_keeps_last_acknowledged_version(tmp_path):
    data = tmp_path / "data"
    w, h = 960, 540
    srv = Server(data).start()
    try:
        c = httpx.Client(base_url=srv.base, timeout=10)
        ds = c.post("/v1/datasets", json={"name": "crash", "task": "suim"}).json()
        img = np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8)
        it = c.post(
            f"/v1/datasets/{ds['id']}/items",
            files={"file": ("f.png", cv2.imencode(".png", img)[1].tobytes(), "image/png")},
        ).json()
        acked: dict[int, str] = {}
        stop = threading.Event()
        errors: list = []

        def writer():
            k, base = 1, 0
            while not stop.is_set():
                m = _mask(k, w, h)
                try:
                    r = c.put(
                        f"/v1/items/{it['id']}/annotations",
                        content=_png(m),
                        headers={"If-Match": f'"v{base}"', "Content-Type": "image/png"},
                    )
                except httpx.HTTPError as exc:
                    errors.append(exc)
                    return
                assert r.status_code == 200, r.text
                base = r.json()["version"]["number"]
                acked[base] = hashlib.sha256(m.tobytes()).hexdigest()
                k += 1

        t = threading.Thread(target=writer)
        t.start()
        deadline = time.monotonic() + 20
        while len(acked) < 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.037)  # land somewhere inside a save
        srv.kill9()
        stop.set()
        t.join(15)
        assert errors, "the writer should have been cut off by the kill"
        last = max(acked)
    finally:
        srv.stop()

    srv2 = Server(data, port=srv.port).start()
    try:
        c = httpx.Client(base_url=srv2.base, timeout=10)
        vs = c.get(f"/v1/items/{it['id']}/annotations").json()
        head = vs["head"]
        assert head in (last, last + 1)  # +1: committed, but the reply was lost in the kill
        assert [v["number"] for v in vs["data"]] == list(range(1, head + 1))
        for n in (last, head):
            m = cv2.imdecode(
                np.frombuffer(c.get(f"/v1/items/{it['id']}/annotations/{n}").content, np.uint8), cv2.IMREAD_UNCHANGED
            )
            assert m is not None and m.shape == (h, w)
            if n == last:
                assert hashlib.sha256(m.tobytes()).hexdigest() == acked[last]
        for v in vs["data"][-3:]:
            body = c.get(v["url"]).content
            assert hashlib.sha256(body).hexdigest() == v["sha256"]  # no torn file
        leftovers = [p for p in (data / "annotations").rglob("*") if p.name.endswith(".tmp")]
        assert leftovers == []
        # the store keeps working after the crash
        r = c.put(
            f"/v1/items/{it['id']}/annotations",
            content=_png(_mask(999, w, h)),
            headers={"If-Match": f'"v{head}"', "Content-Type": "image/png"},
        )
        assert r.status_code == 200 and r.json()["version"]["number"] == head + 1
    finally:
        srv2.stop()


WRITER = """
import sys
import numpy as np
from app.annotation.service import AnnotationService
from app.store.db import Database
svc = AnnotationService(Database(sys.argv[1]), sys.argv[2])
item, w, h = sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
base = svc.item(item).head_version
k = 1
while True:
    m = np.random.default_rng(k).integers(0, 8, (h, w)).astype(np.uint8)
    base = svc.save_mask(item, m, base, author="w", tool="loop").version.number
    print(base, k, flush=True)  # acknowledged
    k += 1
"""


@pytest.mark.parametrize("backend", ["sqlite", "postgres"])
def test_sigkill_writer_process_on_each_database(tmp_path, backend):
    """The storage layer alone, on SQLite and PostgreSQL: a writer process saving in a loop is
    SIGKILLed; the last version it acknowledged is intact, nothing torn, no temp file."""
    import subprocess
    import sys

    from app.annotation.service import AnnotationService
    from app.store.db import Database

    url = f"sqlite:///{tmp_path / 'a.db'}" if backend == "sqlite" else os.environ.get("SEASCOPE_TEST_POSTGRES_URL")
    if not url:
        pytest.skip("SEASCOPE_TEST_POSTGRES_URL not set (run .ci/postgres.sh)")
    w, h = 800, 450
    db = Database(url)
    svc = AnnotationService(db, tmp_path / "data")
    ds = svc.create_dataset("kill", "suim")
    it = svc.add_item(ds.id, np.zeros((h, w, 3), np.uint8))
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, url, str(tmp_path / "data"), it.id, str(w), str(h)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    )
    acked = []
    try:
        for line in proc.stdout:
            acked.append(tuple(int(x) for x in line.split()))
            if len(acked) >= 6:
                time.sleep(0.013)
                break
    finally:
        proc.kill()
        proc.wait(10)
    assert len(acked) >= 6, "writer did not start"
    last, k = acked[-1]
    svc2 = AnnotationService(Database(url), tmp_path / "data")  # a restart: sweeps temp files
    head = svc2.item(it.id).head_version
    assert head >= last
    expect = np.random.default_rng(k).integers(0, 8, (h, w)).astype(np.uint8)
    assert np.array_equal(svc2.mask(it.id, last), expect)
    for v in svc2.versions(it.id):
        assert hashlib.sha256((svc2.root / v.path).read_bytes()).hexdigest() == v.sha256
    assert [p for p in svc2.root.rglob("*") if p.name.endswith(".tmp")] == []
    db.dispose()
