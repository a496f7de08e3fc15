"""Run in a subprocess by `test_selection_bounded`: one backend selection of a shipped model on a fresh
engine dir; prints peak RSS (VmHWM, see `peak_rss_mb`), the sessions still alive afterwards and the table."""

from __future__ import annotations

import gc
import json
import sys
import tempfile
import weakref
from pathlib import Path

from probe_rss import peak_rss_mb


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
    print(
        json.dumps(
            {
                "peak_mb": peak_rss_mb(),
                "sessions_created": len(alive),
                "sessions_alive": sum(r() is not None for r in alive),
                "size": list(model_size(card)),
                "choice": sel.spec,
                "rows": [
                    {k: r.get(k) for k in ("backend", "precision", "ok", "ms", "skipped", "error")} for r in sel.table
                ],
            }
        )
    )


if __name__ == "__main__":
    main()
