"""The model registry: a model is an id + a card + a loader.

Sources, in order (a later id never silently replaces an earlier one):
1. built-in providers — one `models()` function per dissertation system (`BUILTIN_PROVIDERS`),
   returning `(card, loader)` pairs; classical algorithms are models too;
2. ONNX models shipped in `app/models/<id>/` (`card.json` + the weights file it names);
3. the user models folder (`Settings.user_models_dir`): `<name>/card.json` or `<name>.card.json`
   beside its `.onnx` file — they appear without code changes.
"""

from __future__ import annotations

import importlib
import json
import logging
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from app.inference.base import Predictor
from app.inference.card import ModelCard, WeightsInfo
from app.inference.onnx_model import OnnxModel
from app.store.files import sha256_file

log = logging.getLogger(__name__)

Loader = Callable[[], Predictor]

BUILTIN_PROVIDERS = (
    "app.systems.enhancement.models:models",
    "app.systems.quality.models:models",
    "app.systems.superres.bicubic:models",
    "app.systems.saliency.spectral_residual:models",
    "app.systems.gestures.models:models",
    "app.systems.diver_following.models:models",
    "app.systems.relative_pose.models:models",
    "app.systems.segmentation.models:models",
)
SHIPPED_MODELS_DIR = Path(__file__).resolve().parents[1] / "models"


class UnknownModel(KeyError):
    def __init__(self, model_id: str, known: Iterable[str]) -> None:
        super().__init__(model_id)
        self.model_id = model_id
        self.known = sorted(known)

    def __str__(self) -> str:
        return f"unknown model {self.model_id!r}; registered: {', '.join(self.known)}"


class ModelLoadError(RuntimeError):
    pass


@dataclass
class Entry:
    card: ModelCard
    loader: Loader
    origin: str


class Registry:
    def __init__(self, intra_op_threads: int = 1, user_dir: Path | None = None, builtin: bool = True,
                 selector=None) -> None:
        """`selector` chooses the backend × precision of ONNX models (`app.inference.selection.Selector`);
        None = the process-wide one built from the settings."""
        self.intra_op_threads = intra_op_threads
        self.selector = selector
        self._entries: dict[str, Entry] = {}
        self._loaded: dict[str, Predictor] = {}
        self._lock = threading.Lock()
        self.problems: list[str] = []
        if builtin:
            for spec in BUILTIN_PROVIDERS:
                mod, func = spec.split(":")
                for card, loader in getattr(importlib.import_module(mod), func)():
                    self.register(card, loader, origin=mod)
            self.scan(SHIPPED_MODELS_DIR, source="builtin")
        if user_dir is not None:
            self.scan(user_dir, source="user")

    # -- registration ----------------------------------------------------------------------
    def register(self, card: ModelCard, loader: Loader, origin: str = "code") -> None:
        with self._lock:
            if card.id in self._entries:
                raise ValueError(f"model id {card.id!r} registered twice ({self._entries[card.id].origin}, {origin})")
            self._entries[card.id] = Entry(card, loader, origin)

    def scan(self, folder: Path, source: str = "user") -> list[str]:
        """Register every ONNX model with a card under `folder`; returns the ids added."""
        folder = Path(folder)
        added: list[str] = []
        if not folder.is_dir():
            return added
        cards = sorted(folder.glob("*/card.json")) + sorted(folder.glob("*.card.json"))
        for card_path in cards:
            try:
                card, weights = self._read_card(card_path, source)
            except (ValueError, ValidationError, OSError) as exc:
                msg = f"skipped model card {card_path}: {exc}"
                log.warning(msg)
                self.problems.append(msg)
                continue
            if card.id in self._entries:
                msg = f"skipped model card {card_path}: id {card.id!r} already registered"
                log.warning(msg)
                self.problems.append(msg)
                continue
            self.register(card, self._onnx_loader(card, weights), origin=str(card_path))
            added.append(card.id)
        return added

    @staticmethod
    def _read_card(card_path: Path, source: str) -> tuple[ModelCard, Path]:
        raw = json.loads(card_path.read_text(encoding="utf-8"))
        raw.setdefault("kind", "onnx")
        raw["source"] = source
        weights = raw.get("weights") or {}
        file = weights.get("file")
        if not file:
            stem = card_path.name[: -len(".card.json")] if card_path.name.endswith(".card.json") else None
            candidates = [card_path.parent / f"{stem}.onnx"] if stem else sorted(card_path.parent.glob("*.onnx"))
            if not candidates or not candidates[0].exists():
                raise ValueError("card names no weights file and no .onnx file sits beside it")
            file = candidates[0].name
        path = (card_path.parent / file).resolve()
        if not path.is_file():
            raise ValueError(f"weights file {file!r} not found")
        if not weights.get("sha256"):
            weights = {**weights, "file": file, "sha256": sha256_file(path), "bytes": path.stat().st_size}
        raw["weights"] = {**weights, "file": file, "bytes": weights.get("bytes") or path.stat().st_size}
        card = ModelCard.model_validate(raw)
        return card, path

    def _onnx_loader(self, card: ModelCard, path: Path) -> Loader:
        def load() -> Predictor:
            assert card.weights is not None
            digest = sha256_file(path)
            if digest != card.weights.sha256:
                raise ModelLoadError(
                    f"model {card.id!r}: weights {path.name} sha256 {digest[:12]}… does not match the card's "
                    f"{card.weights.sha256[:12]}…"
                )
            return OnnxModel(card, path, self.intra_op_threads, selector=self.selector)

        return load

    # -- queries ---------------------------------------------------------------------------
    def ids(self) -> list[str]:
        return list(self._entries)

    def cards(self, task: str | None = None) -> list[ModelCard]:
        return [e.card for e in self._entries.values() if task is None or e.card.task == task]

    def card(self, model_id: str) -> ModelCard:
        try:
            return self._entries[model_id].card
        except KeyError:
            raise UnknownModel(model_id, self._entries) from None

    def __contains__(self, model_id: str) -> bool:
        return model_id in self._entries

    def is_loaded(self, model_id: str) -> bool:
        return model_id in self._loaded

    def get(self, model_id: str) -> Predictor:
        """The model, loaded on first use (one instance per id, shared by all threads)."""
        if model_id in self._loaded:
            return self._loaded[model_id]
        entry = self._entries.get(model_id)
        if entry is None:
            raise UnknownModel(model_id, self._entries)
        with self._lock:
            if model_id not in self._loaded:
                self._loaded[model_id] = entry.loader()
            return self._loaded[model_id]


def weights_info(path: Path, precision: str = "fp32") -> WeightsInfo:
    return WeightsInfo(file=path.name, sha256=sha256_file(path), bytes=path.stat().st_size, precision=precision)
