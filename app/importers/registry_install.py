"""Install a converted model into the user models folder, atomically.

Layout: `<models_dir>/<id>/model.onnx` + `card.json` (what `Registry.scan` picks up). The files are
written into a hidden temp folder beside the target, `card.json` under a `.part` name; the folder
is renamed into place and only then the card gets its final name, so a concurrent scan sees either
nothing or a complete model. An existing model is replaced only with `force=True` (the old folder
is moved aside, the new one renamed in, the old one deleted).
Components that are not serving models (the discriminator) get `component.json` instead of
`card.json`, so the registry ignores them.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import uuid
from pathlib import Path
from typing import Any

from app.importers.errors import ImportWeightsError

ONNX_FILE = "model.onnx"
_ID = re.compile(r"^[a-z0-9][a-z0-9._-]{0,63}$")


def check_id(model_id: str) -> str:
    if not _ID.match(model_id or ""):
        raise ImportWeightsError(f"model id {model_id!r}: use 1–64 lower-case letters, digits, '.', '_' or '-'")
    return model_id


def install(
    model: Any,
    card: dict[str, Any],
    models_dir: Path,
    model_id: str | None = None,
    force: bool = False,
    registered: bool = True,
) -> tuple[Path, dict[str, Any]]:
    """Write `model` (an `onnx.ModelProto`) + its card; returns (model folder, final card)."""
    from app.importers.convert import sha256_of
    from app.inference.card import ModelCard

    models_dir = Path(models_dir)
    card = dict(card)
    card["id"] = check_id(model_id or card["id"])
    target = models_dir / card["id"]
    if target.exists() and not force:
        raise ImportWeightsError(
            f"{target} already exists (model {card['id']!r}); pass --force to replace it or --id to choose another id"
        )
    models_dir.mkdir(parents=True, exist_ok=True)
    tmp = models_dir / f".tmp-{card['id']}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        onnx_path = tmp / ONNX_FILE
        onnx_path.write_bytes(model.SerializeToString())
        card["weights"] = {
            "file": ONNX_FILE,
            "sha256": sha256_of(onnx_path),
            "bytes": onnx_path.stat().st_size,
            "precision": "fp32",
            "format": "onnx",
        }
        card.setdefault("kind", "onnx")
        card["source"] = "user"
        if registered:
            ModelCard.model_validate(card)  # refuse to write a card the registry would skip
        name = "card.json" if registered else "component.json"
        part = tmp / f"{name}.part"
        with open(part, "w", encoding="utf-8") as fh:
            json.dump(card, fh, indent=2)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        old = None
        if target.exists():
            old = models_dir / f".old-{card['id']}-{uuid.uuid4().hex[:8]}"
            os.replace(target, old)
        os.replace(tmp, target)
        os.replace(target / f"{name}.part", target / name)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target, card
