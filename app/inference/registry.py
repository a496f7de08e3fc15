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
import os
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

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
    "app.systems.relative_pose.models:models",
)
SHIPPED_MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
#: the learned models of the default live pipelines: `seascope serve` starts their backend selection
LIVE_DEFAULT_MODELS = ("funie-gan", "svam-net-light")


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
    def __init__(
        self,
        intra_op_threads: int = 1,
        user_dir: Path | None = None,
        builtin: bool = True,
        selector=None,
        memory_budget_mb: float | None = None,
    ) -> None:
        """`selector` chooses the backend × precision of ONNX models (`app.inference.selection.Selector`);
        None = the process-wide one built from the settings. `memory_budget_mb` (default
        ``SEASCOPE_MODEL_MEMORY_MB``, 2048; 0 = unlimited): the sessions of the least recently used ONNX
        models are closed while the loaded ones' estimated memory exceeds it (they reload on next use)."""
        self.intra_op_threads = intra_op_threads
        self.selector = selector
        if memory_budget_mb is None:
            try:
                memory_budget_mb = float(os.environ.get("SEASCOPE_MODEL_MEMORY_MB", "2048"))
            except ValueError:
                raise ValueError("SEASCOPE_MODEL_MEMORY_MB must be a number of megabytes") from None
        self.memory_budget_mb = memory_budget_mb
        self._entries: dict[str, Entry] = {}
        self._loaded: dict[str, Predictor] = {}
        self._last_used: dict[str, float] = {}
        self.evictions = 0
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
        from_id = raw.get("weights_from")
        if from_id is not None or not path.is_relative_to(card_path.parent.resolve()):
            # only a sibling model's file, named by `weights_from` (a second decoder over one network)
            root = card_path.parent.parent if card_path.name == "card.json" else card_path.parent
            if not from_id or not path.is_relative_to((root / str(from_id)).resolve()):
                raise ValueError(
                    f"weights file {file!r} lies outside the card's folder: only the file of the "
                    f'model named by weights_from may ("../<id>/<file>")'
                )
        if not path.is_file():
            raise ValueError(f"weights file {file!r} not found")
        if not weights.get("sha256"):
            weights = {**weights, "file": file, "sha256": sha256_file(path), "bytes": path.stat().st_size}
        raw["weights"] = {**weights, "file": file, "bytes": weights.get("bytes") or path.stat().st_size}
        from app.inference.onnx_model import with_full_res_param

        card = with_full_res_param(ModelCard.model_validate(raw))
        if card.decoder is not None:
            from app.inference.decoders import UnknownDecoder, decoders

            if card.decoder not in decoders():
                raise ValueError(str(UnknownDecoder(card.decoder, list(decoders()))))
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

    # -- memory ----------------------------------------------------------------------------
    def selection_state(self, model_id: str) -> str | None:
        """Backend selection of an ONNX model: ``"pending"`` | ``"measuring"`` | ``"done"`` | ``"failed"``;
        None for models never used (or not ONNX). The dashboard shows "preparing model" meanwhile."""
        from app.inference.selection import default_selector

        if model_id not in self._entries:
            raise UnknownModel(model_id, self._entries)
        selector = self.selector or default_selector()
        return selector.selection_state(model_id)

    def prepare(self, model_ids: Iterable[str]) -> list[str]:
        """Start the backend selection of these ONNX models in the background (loading each now, on
        onnxruntime fp32 until its choice is made); returns the ids it started."""
        started = []
        for mid in model_ids:
            if mid in self._entries and self._entries[mid].card.kind == "onnx":
                try:
                    model = self.get(mid)
                    runner = getattr(model, "runner", None)
                    if callable(runner):
                        runner()
                    started.append(mid)
                except Exception as exc:  # noqa: BLE001 - a broken model must not stop the server
                    log.warning("could not prepare model %s: %s", mid, exc)
        return started

    def prepare_in_background(self, model_ids: Iterable[str] = ()) -> threading.Thread:
        """`prepare` in a daemon thread (`seascope serve` does this for `LIVE_DEFAULT_MODELS`)."""
        ids = [m for m in (model_ids or LIVE_DEFAULT_MODELS) if m in self._entries]
        th = threading.Thread(target=self.prepare, args=(ids,), name="prepare-models", daemon=True)
        th.start()
        return th

    def memory_mb(self) -> dict[str, float]:
        """Estimated memory per ONNX model whose session is open (`OnnxModel.memory_mb`)."""
        out = {}
        for mid, m in list(self._loaded.items()):
            estimate = getattr(m, "memory_mb", None)  # ONNX models only
            if getattr(m, "loaded", False) and callable(estimate):
                out[mid] = float(estimate())
        return out

    def _evict(self, keep: str) -> None:
        """Close the least recently used sessions while the estimate exceeds the budget."""
        if not self.memory_budget_mb or self.memory_budget_mb <= 0:
            return
        sizes = self.memory_mb()
        total = sum(sizes.values())
        for mid in sorted(sizes, key=lambda k: self._last_used.get(k, 0.0)):
            if total <= self.memory_budget_mb:
                break
            if mid == keep:
                continue
            log.info(
                "closing the session of %s (%.0f MB; model memory %.0f MB > budget %.0f MB)",
                mid,
                sizes[mid],
                total,
                self.memory_budget_mb,
            )
            cast(Any, self._loaded[mid]).close()  # an OnnxModel (only they have a memory estimate)
            total -= sizes[mid]
            self.evictions += 1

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

    def best(self, task: str, output: str | None = None) -> ModelCard | None:
        """The registered model of ``task`` with the highest measured validation score, read from the
        cards (``metrics.validation.score``: one number per card, higher is better, on the split the
        card's ``metrics.validation.split`` names). Models without that score are never picked; with
        ``output`` only models that produce an output of that name count. ``None`` when none qualifies."""
        scored = []
        for card in self.cards(task):
            if output is not None and output not in {o.name for o in card.outputs}:
                continue
            val = card.metrics.get("validation") if isinstance(card.metrics, dict) else None
            score = val.get("score") if isinstance(val, dict) else None
            if isinstance(score, (int, float)):
                scored.append((float(score), card.id, card))
        if not scored:
            return None
        return max(scored, key=lambda t: (t[0], t[1]))[2]

    def is_loaded(self, model_id: str) -> bool:
        return model_id in self._loaded

    def get(self, model_id: str) -> Predictor:
        """The model, loaded on first use (one instance per id, shared by all threads)."""
        self._last_used[model_id] = time.monotonic()
        model = self._loaded.get(model_id)
        if model is None:
            entry = self._entries.get(model_id)
            if entry is None:
                raise UnknownModel(model_id, self._entries)
            with self._lock:
                if model_id not in self._loaded:
                    self._loaded[model_id] = entry.loader()
                model = self._loaded[model_id]
        if self.memory_budget_mb and len(self._loaded) > 1:
            self._evict(keep=model_id)
        return model


def weights_info(path: Path, precision: str = "fp32") -> WeightsInfo:
    return WeightsInfo(file=path.name, sha256=sha256_file(path), bytes=path.stat().st_size, precision=precision)
