"""`seascope bench soak`: one live stream for T seconds against a local server: the memory trend.

The server plays the sample clip as a live stream through `gw-clahe` while a client reads the
MJPEG re-publish; every few seconds we sample the server's RSS and the stream's status. The
report gives the RSS series, its least-squares slope after a warm-up (MiB/min: flat memory ≈ 0),
and the stream's fps, frames processed/dropped and latency. Loopback only.
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import typer

from app.bench.load import SAMPLE
from app.bench.local_server import LocalServer

MAX_SECONDS = 6 * 3600.0


def trend_mb_per_min(t: list[float], mb: list[float]) -> float | None:
    """Least-squares slope of RSS over time, MiB per minute (None with fewer than 3 samples)."""
    if len(t) < 3 or max(t) - min(t) <= 0:
        return None
    slope = np.polyfit(np.asarray(t, np.float64), np.asarray(mb, np.float64), 1)[0]
    return round(float(slope) * 60.0, 3)


def _read_mjpeg(url: str, stop: threading.Event, counter: list[int]) -> None:
    import httpx

    try:
        with httpx.stream("GET", url, timeout=httpx.Timeout(10.0)) as r:
            for chunk in r.iter_bytes():
                counter[0] += chunk.count(b"\xff\xd8")
                if stop.is_set():
                    return
    except httpx.HTTPError:
        return


def run_soak(seconds: float = 300.0, interval: float = 5.0, pipeline: str = "gw-clahe") -> dict:
    import httpx

    if not 0 < seconds <= MAX_SECONDS:
        raise ValueError(f"seconds must be in (0, {MAX_SECONDS:.0f}]")
    if not SAMPLE.is_file():
        raise FileNotFoundError("sample_media/rov_sample.mp4 is missing (run `seascope sample-media`)")
    interval = max(0.2, min(interval, seconds / 3))
    env = {"SEASCOPE_BACKEND": "onnxruntime:fp32", "SEASCOPE_MEDIA_ROOTS": json.dumps([str(SAMPLE.parent)])}
    with LocalServer(env=env) as srv:
        r = httpx.post(f"{srv.base}/v1/streams", json={"url": str(SAMPLE), "pipeline": pipeline}, timeout=30)
        r.raise_for_status()
        sid = r.json()["id"]
        stop, frames_read = threading.Event(), [0]
        reader = threading.Thread(
            target=_read_mjpeg, args=(f"{srv.base}/v1/streams/{sid}/mjpeg?overlay=true", stop, frames_read), daemon=True
        )
        reader.start()
        t0 = time.monotonic()
        series: list[dict] = []
        while True:
            now = time.monotonic() - t0
            st = httpx.get(f"{srv.base}/v1/streams/{sid}", timeout=10).json()
            series.append(
                {
                    "t": round(now, 1),
                    **srv.rss(),
                    "state": st["state"],
                    "fps": st["fps"],
                    "frames_processed": st["frames_processed"],
                    "frames_dropped": st["frames_dropped"],
                    "latency_p95_ms": st["latency_ms"]["p95"],
                }
            )
            if now >= seconds:
                break
            time.sleep(min(interval, max(0.0, seconds - now)))
        stop.set()
        httpx.delete(f"{srv.base}/v1/streams/{sid}", timeout=10)
        reader.join(5)
    warm = [s for s in series if s["t"] >= 0.2 * seconds and s["rss_mb"] is not None]
    rss = [s["rss_mb"] for s in warm]
    last = series[-1]
    return {
        "seconds": seconds,
        "pipeline": pipeline,
        "samples": len(series),
        "rss_mb": {
            "after_warmup": rss[0] if rss else None,
            "end": last["rss_mb"],
            "max": max(rss) if rss else None,
            "process_peak": last["peak_mb"],
        },
        "rss_trend_mb_per_min": trend_mb_per_min([s["t"] for s in warm], rss),
        "stream": {
            "state": last["state"],
            "fps": last["fps"],
            "frames_processed": last["frames_processed"],
            "frames_dropped": last["frames_dropped"],
            "latency_p95_ms": last["latency_p95_ms"],
            "mjpeg_frames_read": frames_read[0],
        },
        "series": series,
    }


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("soak")
    def soak(
        seconds: float = typer.Option(300.0, min=1.0, max=MAX_SECONDS, help="stream duration"),
        interval: float = typer.Option(5.0, min=0.2, help="seconds between memory samples"),
        pipeline: str = typer.Option("gw-clahe", help="pipeline applied to the stream"),
        json_out: bool = typer.Option(False, "--json", help="print the full report as JSON"),
    ) -> None:
        """A live stream for T seconds against a local server (loopback): the server's RSS trend."""
        rep = run_soak(seconds, interval, pipeline)
        if json_out:
            typer.echo(json.dumps(rep, indent=2))
            return
        typer.echo(
            f"{rep['seconds']} s of {pipeline}: RSS {rep['rss_mb']}, trend {rep['rss_trend_mb_per_min']} MiB/min, "
            f"stream {rep['stream']}"
        )
