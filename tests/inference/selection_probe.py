"""Run in a subprocess by `test_selection_bounded`: one backend selection of a shipped model on a fresh
engine dir; prints peak RSS (VmHWM, see `peak_rss_mb`), the sessions still alive afterwards and the table."""

from __future__ import annotations

import gc
import json
import resource
import sys
import tempfile
import weakref
from pathlib import Path



def peak_rss_mb() -> float:
    """This process's own peak RSS (``VmHWM`` of /proc/self/status, MiB). Not ``resource.getrusage``:
    on Linux its ``ru_maxrss`` survives ``execve`` and so starts at the parent's peak (the pytest
    process, over 1 GB in a full run) for every subprocess; VmHWM belongs to the new image only."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

def main() -> None:
    from app.inference.backends import ort
    from app.inference.registry import SHIPPED_MODELS_DIR, Registry
    from app.inference.selection import Selector, model_size

    alive: list[weakref.ref] = []
    init = ort.OrtRunner.__init__

    def tracked(self, *a, **kw):
        init(self, *a, **kw)
        alive.append(weakref.ref(self.session))

    ort.OrtRunner.__init__ = tracked
    mid = sys.argv[1]
    reg = Registry(2, builtin=False)
    reg.scan(SHIPPED_MODELS_DIR)
    card = reg.card(mid)
    selector = Selector(data_dir=Path(tempfile.mkdtemp(prefix="seascope-sel-")) / "engine")
    sel = selector.select(card, SHIPPED_MODELS_DIR / mid / card.weights.file, 2)
    gc.collect()
    print(json.dumps({
        "peak_mb": peak_rss_mb(),
        "sessions_created": len(alive), "sessions_alive": sum(r() is not None for r in alive),
        "size": list(model_size(card)), "choice": sel.spec,
        "rows": [{k: r.get(k) for k in ("backend", "precision", "ok", "ms", "skipped", "error")} for r in sel.table],
    }))


if __name__ == "__main__":
    main()
