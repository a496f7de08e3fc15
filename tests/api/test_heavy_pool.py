"""Heavy work runs on the bounded worker pool: health answers while an infer is in flight, and a full
pool answers 503 with Retry-After."""

from __future__ import annotations

import threading

import pytest
from conftest import jpeg_bytes, underwater_image
from fastapi.testclient import TestClient


def _client(tmp_path, **kw):
    from app.core.config import Settings
    from app.main import create_app

    return TestClient(create_app(Settings(data_dir=tmp_path / "data", dashboard=False, intra_op_threads=1, **kw)))


@pytest.fixture()
def blocked_decode(monkeypatch):
    """`decode_image` in the infer route blocks until released; `returned` is set once it has returned."""
    import app.api.routes.infer as infer

    real = infer.decode_image
    entered, release, returned = threading.Event(), threading.Event(), threading.Event()

    def slow(data):
        entered.set()
        release.wait(10)
        returned.set()
        return real(data)

    monkeypatch.setattr(infer, "decode_image", slow)
    yield entered, release, returned
    release.set()


def _post_infer(c, out: list):
    files = {"file": ("x.jpg", jpeg_bytes(underwater_image(64, 48)), "image/jpeg")}
    out.append(c.post("/v1/infer/gw-clahe?images=false", files=files))


def test_health_answers_while_an_infer_is_in_flight(tmp_path, blocked_decode):
    entered, release, returned = blocked_decode
    with _client(tmp_path) as c:
        results: list = []
        t = threading.Thread(target=_post_infer, args=(c, results))
        t.start()
        assert entered.wait(10)
        r = c.get("/v1/health")  # same event loop as the infer request (one TestClient portal)
        assert r.status_code == 200
        assert not returned.is_set()  # health answered while the heavy call was still running
        release.set()
        t.join(15)
        assert results and results[0].status_code == 200, results[0].text if results else "no reply"


def test_full_pool_answers_503_with_retry_after(tmp_path, blocked_decode):
    entered, release, returned = blocked_decode
    with _client(tmp_path, heavy_workers=1, heavy_queue=0) as c:
        results: list = []
        t = threading.Thread(target=_post_infer, args=(c, results))
        t.start()
        assert entered.wait(10)
        busy: list = []
        _post_infer(c, busy)
        r = busy[0]
        assert r.status_code == 503, r.text
        assert r.headers["content-type"] == "application/problem+json"
        assert int(r.headers["retry-after"]) >= 1 and "busy" in r.json()["detail"]
        assert c.get("/v1/health").status_code == 200
        release.set()
        t.join(15)
        assert results[0].status_code == 200
        again: list = []
        _post_infer(c, again)  # the slot was given back
        assert again[0].status_code == 200


def test_pool_counts_queued_work(tmp_path):
    import asyncio

    from app.api.heavy import HeavyPool, PoolFull

    pool = HeavyPool(workers=1, queue=1)
    gate = threading.Event()

    async def main():
        a = asyncio.ensure_future(pool.run(gate.wait, 5))
        b = asyncio.ensure_future(pool.run(lambda: 7))
        await asyncio.sleep(0.05)
        assert pool.busy == 2
        with pytest.raises(PoolFull):
            await pool.run(lambda: 1)
        gate.set()
        assert await a is True and await b == 7
        assert pool.busy == 0

    asyncio.run(main())
    pool.shutdown()
