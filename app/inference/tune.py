"""`seascope tune [MODEL_ID ...] [--json]`: run the backend selection now (instead of on first use).

It measures every available backend × precision for each ONNX model (all of them by default),
prints the table and caches the choice where the server will find it (``<data_dir>/engine``).
"""

from __future__ import annotations

import json
from typing import Any, Optional

import typer

tune_cli = typer.Typer(
    help="Pick the fastest backend × precision per ONNX model (measured, cached).", invoke_without_command=True
)


def tune(model_ids: list[str] | None = None, force: bool = True, settings=None) -> list[dict]:
    from app.core.config import get_settings
    from app.inference.registry import Registry
    from app.inference.selection import Selector

    s = settings or get_settings()
    reg = Registry(s.intra_op_threads, s.user_models_dir)
    selector = Selector.from_settings(s)
    onnx_ids = [c.id for c in reg.cards() if c.kind == "onnx"]
    ids = list(model_ids or onnx_ids)
    results = []
    for mid in ids:
        card = reg.card(mid)  # UnknownModel lists the known ids
        if card.kind != "onnx":
            results.append({"model_id": mid, "error": f"{mid!r} is a {card.kind} model (no backend to tune)"})
            continue
        model: Any = reg.get(mid)  # an OnnxModel (kind onnx)
        sel = selector.select(card, model.path, s.intra_op_threads, force=force)
        results.append(sel.public())
    return results


def _fmt_fid(row: dict) -> str:
    parts = []
    for name, o in (row.get("fidelity") or {}).get("outputs", {}).items():
        for k in ("psnr_db", "max_abs_diff", "mask_agreement"):
            if k in o:
                v = o[k]
                parts.append(f"{name} {k}={'inf' if v is None else v}")
    return ", ".join(parts)


@tune_cli.callback()
def main(
    ctx: typer.Context,
    model_ids: Optional[list[str]] = typer.Argument(None, help="model ids (default: every ONNX model)"),
    json_out: bool = typer.Option(False, "--json", help="print JSON"),
    cached: bool = typer.Option(False, "--cached", help="reuse a cached choice instead of re-measuring"),
) -> None:
    """Measure and cache the backend choice for ONNX models."""
    if ctx.invoked_subcommand is not None:  # pragma: no cover - no sub-commands yet
        return
    from app.inference.backends import MissingBackend, UnknownBackend
    from app.inference.registry import UnknownModel

    try:
        results = tune(model_ids, force=not cached)
    except (UnknownModel, UnknownBackend, MissingBackend) as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    if json_out:
        typer.echo(json.dumps(results, indent=2, default=str))
        return
    if not results:
        typer.echo("no ONNX models registered (nothing to tune)")
    for r in results:
        if "error" in r:
            typer.echo(f"{r['model_id']}: {r['error']}")
            continue
        typer.echo(
            f"{r['model_id']}: {r['backend']}:{r['precision']} ({r['selected_by']}"
            f"{', cached' if r.get('cached') else ''}){' — ' + r['note'] if r.get('note') else ''}"
        )
        for row in r.get("table") or []:
            mark = "*" if (row["backend"], row["precision"]) == (r["backend"], r["precision"]) else " "
            status = "ok " if row.get("ok") else "rej"
            ms = f"{row['ms']:9.2f} ms" if row.get("ms") is not None else "        — ms"
            typer.echo(
                f" {mark} {row['backend'] + ':' + row['precision']:<28} {ms}  {status} "
                f"{_fmt_fid(row)} {row.get('error', '')}"
            )
