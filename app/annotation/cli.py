"""`seascope datasets …`: import / export / list annotation datasets, annotators, agreement."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

datasets_cli = typer.Typer(
    help="Annotation datasets: import, export, list, annotators, agreement.", no_args_is_help=True
)


def _service():
    from app.annotation.service import AnnotationService
    from app.core.config import get_settings
    from app.store.db import Database

    settings = get_settings()
    settings.ensure_dirs()
    return AnnotationService(Database(settings.db_url), settings.data_dir)


def _fail(msg: str) -> None:
    typer.secho(f"error: {msg}", err=True, fg="red")
    raise typer.Exit(2)


@datasets_cli.command("import")
def import_cmd(
    folder: Path = typer.Argument(..., help="dataset folder"),
    format: str = typer.Option(..., "--format", help="suim | ufo120 | coco | png | manifest | images"),
    name: str = typer.Option(..., "--name", help="dataset name"),
    task: Optional[str] = typer.Option(None, help="saliency | saliency-soft | suim | suim5 (default per format)"),
) -> None:
    """Import a folder; prints the new dataset id."""
    from app.annotation import interop

    if not folder.is_dir():
        hint = ""
        if "shared" in folder.parts:
            from app.core.real_dev import real_dev_root

            hint = f" (the real-dev sets go in {real_dev_root()}; ../shared is absent or incomplete on this machine)"
        _fail(f"cannot import {folder}: folder not found{hint}")
    svc = _service()
    try:
        if format == "images":
            ds_id = interop.dataset_from_folder(svc, folder, name, task or "suim")
        else:
            ds_id = interop.import_dataset(svc, folder, format, name, task)
    except (ValueError, OSError) as exc:
        _fail(f"cannot import {folder} as {format}: {_reason(exc)}")
    if not svc.items(ds_id):
        svc.delete_dataset(ds_id)
        _fail(f"cannot import {folder} as {format}: no images found in it (nothing was created)")
    typer.echo(ds_id)


def _reason(exc: Exception) -> str:
    """A readable reason: ``FileNotFoundError(path)`` alone prints just the path."""
    if isinstance(exc, OSError) and exc.strerror is None and len(exc.args) == 1:
        text = str(exc.args[0])
        return text if " " in text else f"not found: {text}"
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.strerror}: {exc.filename}" if exc.filename else exc.strerror
    return str(exc) or type(exc).__name__


@datasets_cli.command("export")
def export_cmd(
    dataset_id: str = typer.Argument(...),
    out: Path = typer.Argument(..., help="output folder"),
    format: str = typer.Option("png", "--format", help="suim | ufo120 | coco | png | manifest"),
) -> None:
    """Export a dataset's head masks to a folder."""
    from app.annotation import interop
    from app.annotation.service import NotFound

    try:
        interop.export_dataset(_service(), dataset_id, format, out)
    except (ValueError, NotFound) as exc:
        _fail(str(exc))
    typer.echo(str(out))


@datasets_cli.command("list")
def list_cmd(json_out: bool = typer.Option(False, "--json")) -> None:
    """Datasets with item counts per state."""
    svc = _service()
    rows = [{"id": d.id, "name": d.name, "task": d.task, **svc.stats(d.id)} for d in svc.datasets()]
    if json_out:
        typer.echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        st = " ".join(f"{k}={v}" for k, v in r["states"].items() if v)
        typer.echo(f"{r['id']}  {r['name']:<24} {r['task']:<13} {r['items']:>5} items  {st}")


@datasets_cli.command("annotator")
def annotator_cmd(name: str = typer.Argument(...), role: str = typer.Option("annotator")) -> None:
    """Create (or re-key) an annotator; prints the token once."""
    typer.echo(_service().add_annotator(name, role))


@datasets_cli.command("agreement")
def agreement_cmd(
    dataset_id: str = typer.Argument(...),
    a: Optional[str] = typer.Option(None),
    b: Optional[str] = typer.Option(None),
    model: Optional[str] = typer.Option(None),
) -> None:
    """Agreement between annotators (--a/--b) or of a model against the annotations (--model)."""
    from app.annotation import agreement as agr

    svc = _service()
    if model:
        from app.core.config import get_settings
        from app.inference.registry import Registry

        s = get_settings()
        svc.registry = Registry(s.intra_op_threads, s.user_models_dir)
        res = agr.model_vs_annotations(svc, dataset_id, model)
    elif a and b:
        res = agr.annotator_agreement(svc, dataset_id, a, b)
    else:
        _fail("give --a and --b, or --model")
    typer.echo(json.dumps(res, indent=2, default=float))
