"""A local Ray head in its own process, for `seascope batch` without `--ray` and for tests.

`ray.init()` with no address starts the Ray head by forking from the calling process. In a
process that already runs threads (the API server, a test session with apps in it), a forked
child can inherit a lock another thread held and hang before it execs. So the head is started by
a fresh `python -m app.batch.local_ray N` (plain fork+exec), which prints its GCS address and
holds the cluster until its stdin closes or it is terminated; the caller then connects with
`ray.init(address=...)`, which starts no processes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from typing import Any


class LocalCluster:
    def __init__(self, num_cpus: int, timeout_s: float = 120.0) -> None:
        import select

        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app.batch.local_ray", str(int(num_cpus))],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        stdout = self.proc.stdout
        assert stdout is not None  # stdout=PIPE
        ready, _, _ = select.select([stdout], [], [], timeout_s)
        line = stdout.readline().strip() if ready else ""
        if not line.startswith("ADDRESS "):
            self.stop()
            raise RuntimeError(f"the local Ray head did not start within {timeout_s:.0f} s")
        self.address = line.split(" ", 1)[1]

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                if self.proc.stdin is not None:  # (stdin=PIPE: always)
                    self.proc.stdin.close()  # the head shuts Ray down and exits
                self.proc.wait(timeout=30)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.terminate()
                try:
                    self.proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    self.proc.kill()


def main() -> None:
    import ray

    ctx: Any = ray.init(num_cpus=int(sys.argv[1]), include_dashboard=False, log_to_driver=False)
    signal.signal(signal.SIGTERM, lambda *_: (ray.shutdown(), os._exit(0)))
    print("ADDRESS " + ctx.address_info["gcs_address"], flush=True)
    sys.stdin.read()  # until the parent closes our stdin (or dies)
    ray.shutdown()


if __name__ == "__main__":
    main()
