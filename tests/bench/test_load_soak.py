"""`seascope bench load|soak` run end to end with tiny values (the real numbers are benchmarks, not tests)."""

from __future__ import annotations

import pytest

from app.bench.load import pct, run_load
from app.bench.soak import trend_mb_per_min


def test_trend_is_the_least_squares_slope_per_minute():
    t = [0.0, 10.0, 20.0, 30.0]
    assert trend_mb_per_min(t, [100.0, 100.5, 101.0, 101.5]) == pytest.approx(3.0)  # 0.05 MiB/s
    assert trend_mb_per_min(t, [100.0] * 4) == pytest.approx(0.0)
    assert trend_mb_per_min([0.0, 1.0], [1.0, 2.0]) is None


def test_percentiles_of_known_values():
    p = pct([float(i) for i in range(1, 101)])
    assert p["p50"] == pytest.approx(50.5) and p["p99"] == pytest.approx(99.01) and p["max"] == 100.0
    assert pct([])["p50"] is None


def test_load_is_bounded():
    with pytest.raises(ValueError):
        run_load(clients=0, seconds=1)
    with pytest.raises(ValueError):
        run_load(clients=2, seconds=10_000)


def test_tiny_load_run_reports_every_endpoint_of_the_mix():
    rep = run_load(clients=2, seconds=1.0)
    assert rep["requests"] > 0 and rep["errors"] == 0
    assert rep["5xx"] == rep["503_shed"]  # only load shedding, never a server error
    assert set(rep["per_endpoint"]) <= set(rep["mix"]) and "health" in rep["per_endpoint"]
    assert sum(e["count"] for e in rep["per_endpoint"].values()) == rep["requests"]
    assert rep["server_rss_mb"]["start"] > 10 and rep["latency_ms"]["p50"] <= rep["latency_ms"]["p99"]
