"""`seascope import-weights FILE --arch …`: the authors' released checkpoints → registered ONNX models."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from app.importers.convert import ARCHES
from app.importers.errors import ImportWeightsError


def import_weights(
    file: Path = typer.Argument(..., help="the released checkpoint: Keras .h5 or PyTorch .pth"),
    arch: str = typer.Option(
        ..., "--arch", help="funie-gan-paired|funie-gan-unpaired|deep-sesr-2x-1d|funie-gan-pytorch"
    ),
    model_id: Optional[str] = typer.Option(
        None,
        "--id",
        help="registry id (default: funie-gan-official, "
        "funie-gan-up-official, deep-sesr-2x-official, funie-gan-pytorch-official)",
    ),
    models_dir: Optional[Path] = typer.Option(
        None, "--models-dir", help="user models folder (default: the settings' user_models_dir)"
    ),
    graph: Optional[Path] = typer.Option(
        None,
        "--graph",
        help="Keras model JSON for a weights-only .h5 (default: "
        "the .h5's model_config, <stem>.json beside it, else the built-in "
        "released graph)",
    ),
    force: bool = typer.Option(False, "--force", help="replace an installed model with the same id"),
    as_json: bool = typer.Option(False, "--json", help="print the installed card as JSON"),
) -> None:
    """Convert the authors' released weights (Keras .h5 / PyTorch .pth) into an ONNX model with a card."""
    from app.importers.convert import convert_file
    from app.importers.registry_install import install

    try:
        if arch not in ARCHES:
            raise ImportWeightsError(f"unknown --arch {arch!r}; choose one of: {', '.join(ARCHES)}")
        if models_dir is None:
            from app.core.config import get_settings

            models_dir = get_settings().user_models_dir
        result = convert_file(file, arch, graph)
        folder, card = install(
            result.model, result.card, models_dir, model_id, force=force, registered=result.registered
        )
    except ImportWeightsError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from None
    if as_json:
        typer.echo(json.dumps(card, indent=2))
        return
    for note in result.notes:
        typer.echo(f"note: {note}")
    what = "registered as" if result.registered else "written (training-side component, not registered):"
    typer.echo(
        f"{file.name} → {folder / 'model.onnx'}; {what} {card['id']!r} "
        f"({card['task']}, {card['parameters']:,} parameters, sha256 {card['weights']['sha256'][:12]}…)"
    )
