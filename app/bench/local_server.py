"""A `seascope serve` subprocess on a free loopback port, for the load and soak benchmarks.

The benchmarks only ever talk to a server they started themselves on 127.0.0.1 (never a remote
host), and read its memory from `/proc/<pid>/status` (Linux).
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_mb(pid: int) -> dict[str, float | None]:
    """Resident memory now and its peak (VmRSS, VmHWM) in MiB; None where /proc is unavailable."""
    out: dict[str, float | None] = {"rss_mb": None, "peak_mb": None}
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                if key in ("VmRSS", "VmHWM"):
                    out["rss_mb" if key == "VmRSS" else "peak_mb"] = round(int(value.split()[0]) / 1024, 1)
    except OSError:
        pass
    return out


class LocalServer:
    """Start with `with LocalServer(env=...) as srv:`; `srv.base` is its URL, `srv.rss()` its memory."""

    def __init__(self, env: dict[str, str] | None = None, data_dir: Path | None = None, timeout: float = 120.0) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self._own_dir = data_dir is None
        self.data = Path(data_dir or tempfile.mkdtemp(prefix="seascope-bench-"))
        self.env = {k: v for k, v in os.environ.items() if k != "SEASCOPE_API_TOKEN"}
        self.env.update(env or {})
        self.timeout = timeout
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> LocalServer:
        exe = Path(sys.executable).with_name("seascope")
        cmd = [
            str(exe) if exe.exists() else sys.executable,
            *([] if exe.exists() else ["-m", "app.cli"]),
            "serve",
            "--host",
            "127.0.0.1",
            "--no-dashboard",
            "--api-port",
            str(self.port),
            "--data-dir",
            str(self.data),
        ]
        self.data.mkdir(parents=True, exist_ok=True)
        self.log = open(self.data / "serve.log", "a")
        self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=self.log, stderr=subprocess.STDOUT, env=self.env)
        t0 = time.monotonic()
        while time.monotonic() - t0 < self.timeout:
            try:
                if httpx.get(f"{self.base}/v1/ready", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        tail = (self.data / "serve.log").read_text()[-3000:]
        self.__exit__(None, None, None)
        raise RuntimeError(f"the benchmark server did not start:\n{tail}")

    def rss(self) -> dict[str, float | None]:
        assert self.proc is not None
        return rss_mb(self.proc.pid)

    def __exit__(self, *exc) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self.log.close()
        if self._own_dir:
            shutil.rmtree(self.data, ignore_errors=True)
