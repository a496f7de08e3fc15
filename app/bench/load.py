"""`seascope bench load`: N concurrent clients for T seconds against a local server it starts.

Each client loops over a realistic mix (health, model cards, media list, a frame-accurate decode of
the sample clip, a small `gw-clahe` inference, the job list) and we report requests/s, latency
p50/p95/p99 overall and per endpoint, the status counts (5xx must stay 0), transport errors and the
server's resident memory (start / peak / end). Loopback only: it never targets another host.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import typer

from app.bench.local_server import LocalServer
from app.core.paths import SAMPLE_MEDIA_DIR

MAX_CLIENTS, MAX_SECONDS = 200, 3600.0
SAMPLE = SAMPLE_MEDIA_DIR / "rov_sample.mp4"


def pct(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p95": None, "p99": None, "max": None}
    p50, p95, p99 = np.percentile(np.asarray(values), [50, 95, 99])
    return {
        "p50": round(float(p50), 2),
        "p95": round(float(p95), 2),
        "p99": round(float(p99), 2),
        "max": round(float(max(values)), 2),
    }


def _small_jpeg() -> bytes:
    from app.media import encode_jpeg

    rng = np.random.default_rng(0)
    img = np.clip(rng.normal([40, 110, 120], 25, (120, 160, 3)), 0, 255).astype(np.uint8)
    return encode_jpeg(img, 85)


async def _client(http, plan, deadline: float, samples: list) -> None:
    i = 0
    while time.monotonic() < deadline:
        name, method, url, kwargs = plan[i % len(plan)]
        i += 1
        t0 = time.perf_counter()
        try:
            r = await http.request(method, url, **kwargs)
            await r.aread()
            samples.append((name, r.status_code, (time.perf_counter() - t0) * 1000.0))
        except Exception as exc:  # noqa: BLE001 - a refused/timed-out request is a result, not a crash
            samples.append((name, type(exc).__name__, (time.perf_counter() - t0) * 1000.0))


async def _drive(base: str, clients: int, seconds: float, plan, server: LocalServer) -> dict:
    import httpx

    samples: list = []
    rss: list[float] = []
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=base, timeout=30.0, limits=limits) as http:
        start_rss = server.rss()
        deadline = time.monotonic() + seconds

        async def sample_rss():
            while time.monotonic() < deadline:
                v = server.rss()["rss_mb"]
                if v is not None:
                    rss.append(v)
                await asyncio.sleep(0.5)

        t0 = time.monotonic()
        await asyncio.gather(
            sample_rss(), *[_client(http, plan[k:] + plan[:k], deadline, samples) for k in range(clients)]
        )
        elapsed = time.monotonic() - t0
    end = server.rss()
    codes = Counter(str(s[1]) for s in samples)
    per: dict[str, list] = defaultdict(list)
    for name, code, ms in samples:
        per[name].append((code, ms))
    return {
        "clients": clients,
        "seconds": round(elapsed, 2),
        "requests": len(samples),
        "req_per_s": round(len(samples) / elapsed, 1),
        "latency_ms": pct([s[2] for s in samples if isinstance(s[1], int)]),
        "status_counts": dict(sorted(codes.items())),
        "5xx": sum(1 for s in samples if isinstance(s[1], int) and s[1] >= 500),
        "503_shed": codes.get("503", 0),  # the bounded worker pool refusing work (Retry-After), not a crash
        "errors": sum(1 for s in samples if not isinstance(s[1], int)),
        "per_endpoint": {
            n: {
                "count": len(v),
                **pct([ms for c, ms in v if isinstance(c, int)]),
                "5xx": sum(1 for c, _ in v if isinstance(c, int) and c >= 500),
            }
            for n, v in sorted(per.items())
        },
        "server_rss_mb": {
            "start": start_rss["rss_mb"],
            "peak_sampled": max(rss) if rss else None,
            "end": end["rss_mb"],
            "process_peak": end["peak_mb"],
        },
    }


def run_load(clients: int = 20, seconds: float = 60.0) -> dict:
    """Start a server, upload the sample clip, run the mix; returns the report (see module doc)."""
    import httpx

    if not 1 <= clients <= MAX_CLIENTS:
        raise ValueError(f"clients must be in [1, {MAX_CLIENTS}]")
    if not 0 < seconds <= MAX_SECONDS:
        raise ValueError(f"seconds must be in (0, {MAX_SECONDS:.0f}]")
    with LocalServer(env={"SEASCOPE_BACKEND": "onnxruntime:fp32"}) as srv:
        plan = [
            ("health", "GET", "/v1/health", {}),
            ("models", "GET", "/v1/models", {}),
            ("media_list", "GET", "/v1/media", {}),
            ("jobs", "GET", "/v1/jobs", {}),
            (
                "infer_gw_clahe",
                "POST",
                "/v1/infer/gw-clahe?images=false",
                {"files": {"file": ("x.jpg", _small_jpeg(), "image/jpeg")}},
            ),
        ]
        if Path(SAMPLE).is_file():
            with open(SAMPLE, "rb") as fh:
                r = httpx.post(f"{srv.base}/v1/media", files={"file": (SAMPLE.name, fh, "video/mp4")}, timeout=60)
            r.raise_for_status()
            mid, n = r.json()["id"], max(1, int(r.json()["frame_count"]))
            plan += [("frame", "GET", f"/v1/media/{mid}/frames/{k}", {}) for k in (0, n // 3, 2 * n // 3)]
        report = asyncio.run(_drive(srv.base, clients, seconds, plan, srv))
    report["mix"] = sorted({p[0] for p in plan})
    return report


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("load")
    def load(
        clients: int = typer.Option(20, min=1, max=MAX_CLIENTS, help="concurrent clients"),
        seconds: float = typer.Option(60.0, min=0.1, max=MAX_SECONDS, help="test duration"),
        json_out: bool = typer.Option(False, "--json", help="print the full report as JSON"),
    ) -> None:
        """N clients × T seconds against a local server (loopback): req/s, p50/p95/p99, 5xx, RSS."""
        rep = run_load(clients, seconds)
        if json_out:
            typer.echo(json.dumps(rep, indent=2))
            return
        lat = rep["latency_ms"]
        typer.echo(
            f"{rep['clients']} clients × {rep['seconds']} s: {rep['requests']} requests, "
            f"{rep['req_per_s']} req/s, p50 {lat['p50']} / p95 {lat['p95']} / p99 {lat['p99']} ms, "
            f"5xx {rep['5xx']} (503 shed {rep['503_shed']}), errors {rep['errors']}, server RSS {rep['server_rss_mb']}"
        )
        for name, e in rep["per_endpoint"].items():
            typer.echo(
                f"  {name:<16} n={e['count']:<6} p50 {e['p50']} p95 {e['p95']} p99 {e['p99']} ms  5xx {e['5xx']}"
            )
