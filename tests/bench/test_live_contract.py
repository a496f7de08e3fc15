"""`seascope bench live --json` keeps its contract (issue 19): ``cases[]`` with ``case`` (names starting
``a``, ``b``, ``c``), ``input_fps``, ``fps`` and ``latency_ms.p95``; per-stage ms for every stage."""

from __future__ import annotations

import json

import typer
from typer.testing import CliRunner

from app.bench import live


def test_bench_live_json_contract():
    app = typer.Typer()
    live.register(app)
    app.command("noop", hidden=True)(lambda: None)  # two commands: typer keeps `live` as a sub-command
    r = CliRunner().invoke(app, ["live", "--case", "a_classical", "--seconds", "2", "--no-quality", "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    cases = [c for c in res["cases"] if "skipped" not in c]
    assert [(c["case"], c["input_fps"]) for c in cases] == [("a_classical", 15), ("a_classical", 30)]
    for c in cases:
        assert c["fps"] > 0 and c["fps"] <= c["input_fps"] * 1.5, c
        assert c["latency_ms"]["p95"] >= c["latency_ms"]["p50"] > 0, c
        assert set(c["stages_ms"]) == {"gw-clahe"} and c["stages_ms"]["gw-clahe"]["p50"] > 0, c
    assert {"model", "flags", "cpus", "ort_spinning", "load_average_start", "load_average_end"} <= set(res["machine"])
    # every case the bench knows is named a…, b… or c… (what scripts and the closing note read)
    assert all(name[0] in "abc" for name in live._pipelines(_registry()))
    assert set(live.GOALS) == {"b_funie_gan", "c_enhance_saliency"}


def _registry():
    from app.inference.registry import Registry

    return Registry(1)
