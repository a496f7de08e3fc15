"""The annotation service: datasets, items, versioned masks, comments and annotators.

Durability contract (every save): the new mask is encoded as a lossless PNG, written to a fresh file
through :func:`app.store.files.atomic_write_bytes` (temp file + fsync + rename + directory fsync),
and only then is the version row committed together with a *conditional* bump of the item's
``head_version`` (``UPDATE … WHERE head_version = expected``). The commit is the acknowledgement;
a crash before it leaves at most an unreferenced complete file (swept on start), never a torn or
half-registered version. A lost race raises :class:`Conflict` naming the winner's version.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import logging
import os
import secrets
import shutil
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np
from sqlalchemy import func, select, update

from app.annotation.labels import TASKS, conform, task_classes
from app.annotation.masks import MaskError, decode_png, encode_png, read_image_rgb
from app.store.annotations_db import (
    ITEM_STATES,
    AnnCommentRow,
    AnnDatasetRow,
    AnnItemRow,
    AnnotatorRow,
    AnnVersionRow,
)
from app.store.db import Base, Database, utcnow
from app.store.files import atomic_write_bytes, new_id

log = logging.getLogger(__name__)

IMAGE_EXT = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"}


class NotFound(KeyError):
    """Unknown dataset / item / version (→ 404)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "not found"


class Conflict(Exception):
    """A save whose base version is no longer the head (→ 409 with the head retrievable)."""

    def __init__(self, item_id: str, expected: int, current: int, author: str | None) -> None:
        super().__init__(f"item {item_id} is at version {current} (by {author or '—'}), not {expected}")
        self.item_id, self.expected, self.current, self.author = item_id, expected, current, author


@dataclass
class SaveResult:
    version: AnnVersionRow
    item: AnnItemRow


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class AnnotationService:
    """All annotation state; thread-safe (short DB sessions, per-item save lock)."""

    def __init__(self, db: Database, data_dir: Path, registry=None, media=None) -> None:
        self.db = db
        self.registry = registry
        self.media = media
        self.root = Path(data_dir) / "annotations"
        self.root.mkdir(parents=True, exist_ok=True)
        import app.store.annotations_db  # noqa: F401  (register the tables)

        Base.metadata.create_all(db.engine)
        self._locks: dict[str, threading.Lock] = {}
        self._locks_guard = threading.Lock()
        self._cache: OrderedDict[tuple[str, int], np.ndarray] = OrderedDict()  # recent masks (delta bases)
        self.sweep()

    # -- housekeeping ------------------------------------------------------------------------
    def sweep(self) -> int:
        """Delete temp files a crash left behind (``.name.XXXX.tmp`` from atomic writes)."""
        n = 0
        for p in self.root.rglob(".*.tmp"):
            try:
                p.unlink()
                n += 1
            except OSError:
                pass
        if n:
            log.warning("removed %d temp file(s) left by an interrupted save", n)
        return n

    def _item_lock(self, item_id: str) -> threading.Lock:
        with self._locks_guard:
            return self._locks.setdefault(item_id, threading.Lock())

    # -- annotators --------------------------------------------------------------------------
    def add_annotator(self, name: str, role: str = "annotator") -> str:
        """Create (or re-key) an annotator; returns the new token (shown once)."""
        token = secrets.token_urlsafe(24)
        with self.db.session() as s:
            row = s.get(AnnotatorRow, name)
            if row is None:
                s.add(AnnotatorRow(name=name, token_sha256=_token_hash(token), role=role))
            else:
                row.token_sha256, row.role = _token_hash(token), role
        return token

    def annotator_for(self, token: str) -> AnnotatorRow | None:
        with self.db.session() as s:
            return s.scalars(select(AnnotatorRow).where(AnnotatorRow.token_sha256 == _token_hash(token))).first()

    def annotators(self) -> list[AnnotatorRow]:
        with self.db.session() as s:
            return list(s.scalars(select(AnnotatorRow).order_by(AnnotatorRow.name)))

    # -- datasets ----------------------------------------------------------------------------
    def create_dataset(self, name: str, task: str, source: dict | None = None) -> AnnDatasetRow:
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {sorted(TASKS)}")
        row = AnnDatasetRow(id=new_id(), name=name, task=task, classes=task_classes(task), source=source or {})
        with self.db.session() as s:
            s.add(row)
        (self.root / row.id / "images").mkdir(parents=True, exist_ok=True)
        return row

    def datasets(self) -> list[AnnDatasetRow]:
        with self.db.session() as s:
            return list(s.scalars(select(AnnDatasetRow).order_by(AnnDatasetRow.created_at)))

    def _get(self, table, key: str, what: str):
        with self.db.session() as s:
            row = s.get(table, key)
        if row is None:
            raise NotFound(f"{what} {key} not found")
        return row

    def dataset(self, dataset_id: str) -> AnnDatasetRow:
        return self._get(AnnDatasetRow, dataset_id, "dataset")

    def delete_dataset(self, dataset_id: str) -> None:
        self.dataset(dataset_id)
        with self.db.session() as s:
            ids = list(s.scalars(select(AnnItemRow.id).where(AnnItemRow.dataset_id == dataset_id)))
            for model in (AnnVersionRow, AnnCommentRow):
                s.query(model).filter(model.item_id.in_(ids)).delete(synchronize_session=False)
            s.query(AnnItemRow).filter(AnnItemRow.dataset_id == dataset_id).delete(synchronize_session=False)
            s.query(AnnDatasetRow).filter(AnnDatasetRow.id == dataset_id).delete(synchronize_session=False)
        shutil.rmtree(self.root / dataset_id, ignore_errors=True)

    def stats(self, dataset_id: str) -> dict:
        self.dataset(dataset_id)
        with self.db.session() as s:
            rows = s.execute(
                select(AnnItemRow.state, func.count())
                .where(AnnItemRow.dataset_id == dataset_id)
                .group_by(AnnItemRow.state)
            ).all()
            versions = s.scalar(
                select(func.count())
                .select_from(AnnVersionRow)
                .join(AnnItemRow, AnnItemRow.id == AnnVersionRow.item_id)
                .where(AnnItemRow.dataset_id == dataset_id)
            )
            authors = s.execute(
                select(AnnVersionRow.author, func.count())
                .join(AnnItemRow, AnnItemRow.id == AnnVersionRow.item_id)
                .where(AnnItemRow.dataset_id == dataset_id)
                .group_by(AnnVersionRow.author)
            ).all()
        states = {k: 0 for k in ITEM_STATES}
        states.update({k: int(v) for k, v in rows})
        return {
            "items": sum(states.values()),
            "states": states,
            "versions": int(versions or 0),
            "authors": {a: int(n) for a, n in authors},
        }

    # -- items -------------------------------------------------------------------------------
    def add_item(
        self,
        dataset_id: str,
        image: Path | np.ndarray,
        name: str | None = None,
        *,
        mask: np.ndarray | None = None,
        author: str = "import",
        tool: str = "import",
        media_id: str | None = None,
        frame_index: int | None = None,
    ) -> AnnItemRow:
        """Add an image (a file is copied byte for byte; an RGB array is stored as PNG)."""
        self.dataset(dataset_id)  # unknown id: the same error as every dataset call
        item_id = new_id()
        folder = self.root / dataset_id / "images"
        if isinstance(image, np.ndarray):
            rgb = image
            dest = folder / f"{item_id}.png"
            ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1])
            atomic_write_bytes(dest, buf.tobytes())
            name = name or f"frame_{frame_index if frame_index is not None else item_id}"
        else:
            src = Path(image)
            rgb = read_image_rgb(src)
            dest = folder / f"{item_id}{src.suffix.lower()}"
            atomic_write_bytes(dest, src.read_bytes())
            name = name or src.stem
        h, w = rgb.shape[:2]
        with self.db.session() as s:
            seq = s.scalar(
                select(func.coalesce(func.max(AnnItemRow.seq), -1)).where(AnnItemRow.dataset_id == dataset_id)
            )
            row = AnnItemRow(
                id=item_id,
                dataset_id=dataset_id,
                seq=int(cast(int, seq)) + 1,
                name=name,
                image_path=str(dest.relative_to(self.root)),
                width=w,
                height=h,
                media_id=media_id,
                frame_index=frame_index,
                state="todo",
                head_version=0,
            )
            s.add(row)
        if mask is not None:
            self.save_mask(item_id, mask, expected=0, author=author, tool=tool, touch_state=False)
            row = self.item(item_id)
        return row

    def items(self, dataset_id: str, state: str | None = None) -> list[AnnItemRow]:
        self.dataset(dataset_id)
        with self.db.session() as s:
            q = select(AnnItemRow).where(AnnItemRow.dataset_id == dataset_id)
            if state:
                q = q.where(AnnItemRow.state == state)
            return list(s.scalars(q.order_by(AnnItemRow.seq)))

    def item(self, item_id: str) -> AnnItemRow:
        return self._get(AnnItemRow, item_id, "item")

    def neighbour(self, item_id: str, step: int = 1) -> AnnItemRow | None:
        it = self.item(item_id)
        with self.db.session() as s:
            q = select(AnnItemRow).where(AnnItemRow.dataset_id == it.dataset_id)
            q = (
                q.where(AnnItemRow.seq > it.seq).order_by(AnnItemRow.seq)
                if step > 0
                else q.where(AnnItemRow.seq < it.seq).order_by(AnnItemRow.seq.desc())
            )
            return s.scalars(q.limit(1)).first()

    def update_item(self, item_id: str, *, state: str | None = None, assignee: str | None = None) -> AnnItemRow:
        if state is not None and state not in ITEM_STATES:
            raise ValueError(f"state must be one of {list(ITEM_STATES)}")
        with self.db.session() as s:
            row = s.get(AnnItemRow, item_id)
            if row is None:
                raise NotFound(f"item {item_id} not found")
            if state is not None:
                row.state = state
            if assignee is not None:
                row.assignee = assignee or None
            row.updated_at = utcnow()
        return self.item(item_id)

    def image_path(self, item: AnnItemRow) -> Path:
        return self.root / item.image_path

    def image_rgb(self, item: AnnItemRow) -> np.ndarray:
        return read_image_rgb(self.image_path(item))

    # -- comments ----------------------------------------------------------------------------
    def add_comment(self, item_id: str, author: str, text: str) -> AnnCommentRow:
        self.item(item_id)
        row = AnnCommentRow(id=new_id(), item_id=item_id, author=author, text=text)
        with self.db.session() as s:
            s.add(row)
        return row

    def comments(self, item_id: str) -> list[AnnCommentRow]:
        with self.db.session() as s:
            return list(
                s.scalars(
                    select(AnnCommentRow).where(AnnCommentRow.item_id == item_id).order_by(AnnCommentRow.created_at)
                )
            )

    # -- versions ----------------------------------------------------------------------------
    def versions(self, item_id: str) -> list[AnnVersionRow]:
        self.item(item_id)
        with self.db.session() as s:
            return list(
                s.scalars(select(AnnVersionRow).where(AnnVersionRow.item_id == item_id).order_by(AnnVersionRow.number))
            )

    def version(self, item_id: str, number: int | None = None) -> AnnVersionRow | None:
        """Version ``number`` (default: the head); None when the item has no saved mask yet."""
        it = self.item(item_id)
        n = it.head_version if number is None else number
        if n == 0:
            return None
        with self.db.session() as s:
            row = s.scalars(
                select(AnnVersionRow).where(AnnVersionRow.item_id == item_id, AnnVersionRow.number == n)
            ).first()
        if row is None:
            raise NotFound(f"item {item_id} has no version {n}")
        return row

    def mask_png(self, item_id: str, number: int | None = None) -> tuple[bytes, int]:
        """PNG bytes of a version (an all-zero mask for version 0) and its number."""
        it = self.item(item_id)
        v = self.version(item_id, number)
        if v is None:
            return encode_png(np.zeros((it.height, it.width), np.uint8)), 0
        return (self.root / v.path).read_bytes(), v.number

    def mask(self, item_id: str, number: int | None = None) -> np.ndarray:
        """A version's mask ``(H, W) uint8`` (a fresh copy; head by default)."""
        if number is not None and (item_id, number) in self._cache:
            return self._cache[(item_id, number)].copy()
        data, n = self.mask_png(item_id, number)
        m = decode_png(data)
        self._remember(item_id, n, m)
        return m.copy()

    def _remember(self, item_id: str, number: int, mask: np.ndarray) -> None:
        with self._locks_guard:
            self._cache[(item_id, number)] = mask
            self._cache.move_to_end((item_id, number))
            while len(self._cache) > 8:
                self._cache.popitem(last=False)

    def save_mask(
        self,
        item_id: str,
        mask: np.ndarray,
        expected: int,
        author: str = "anonymous",
        tool: str = "",
        touch_state: bool = True,
    ) -> SaveResult:
        """Store ``mask`` as version ``expected + 1`` if the head is still ``expected``."""
        it = self.item(item_id)
        ds = self.dataset(it.dataset_id)
        mask = np.asarray(mask)
        if mask.shape != (it.height, it.width):
            raise MaskError(f"mask is {mask.shape[1::-1]}, item {item_id} is {it.width}x{it.height}")
        mask = conform(ds.task, mask)
        data = encode_png(mask)
        number = int(expected) + 1
        folder = self.root / it.dataset_id / "masks" / item_id
        path = folder / f"{number:06d}-{new_id()[:8]}.png"
        with self._item_lock(item_id):
            if it.head_version != expected:  # cheap early exit; the UPDATE below is the real check
                cur = self.item(item_id)
                if cur.head_version != expected:
                    raise Conflict(item_id, expected, cur.head_version, self._author(item_id, cur.head_version))
            atomic_write_bytes(path, data)
            _fsync_dir(folder)
            try:
                with self.db.session() as s:
                    res: Any = s.execute(
                        update(AnnItemRow)  # a CursorResult (rowcount)
                        .where(AnnItemRow.id == item_id, AnnItemRow.head_version == expected)
                        .values(
                            head_version=number,
                            updated_at=utcnow(),
                            state=AnnItemRow.state if it.state != "todo" or not touch_state else "in_progress",
                        )
                    )
                    if res.rowcount != 1:
                        raise _Lost()
                    v = AnnVersionRow(
                        id=new_id(),
                        item_id=item_id,
                        number=number,
                        parent=int(expected),
                        author=author or "anonymous",
                        tool=(tool or "")[:255],
                        path=str(path.relative_to(self.root)),
                        sha256=hashlib.sha256(data).hexdigest(),
                        labelled_px=int(np.count_nonzero(mask)),
                    )
                    s.add(v)
            except BaseException as exc:
                try:
                    path.unlink()
                except OSError:
                    pass
                if isinstance(exc, _Lost) or _is_integrity(exc):
                    cur = self.item(item_id)
                    raise Conflict(
                        item_id, expected, cur.head_version, self._author(item_id, cur.head_version)
                    ) from None
                raise
        self._remember(item_id, number, mask.copy())
        return SaveResult(v, self.item(item_id))

    def _author(self, item_id: str, number: int) -> str | None:
        try:
            v = self.version(item_id, number)
        except NotFound:
            return None
        return v.author if v else None

    def latest_by_author(self, item_id: str) -> dict[str, AnnVersionRow]:
        out: dict[str, AnnVersionRow] = {}
        for v in self.versions(item_id):
            out[v.author] = v
        return out


class _Lost(Exception):
    pass


def _is_integrity(exc: BaseException) -> bool:
    from sqlalchemy.exc import IntegrityError

    return isinstance(exc, IntegrityError)


def iso(t: dt.datetime | None) -> str | None:
    return None if t is None else t.replace(tzinfo=dt.timezone.utc).isoformat()
