"""Tables of the annotation studio: datasets, items, mask versions, comments, annotators.

They subclass the shared :class:`app.store.db.Base`; :class:`app.annotation.service.AnnotationService`
creates them (``create_all`` is idempotent), so nothing else needs to import this module first.
Mask pixels never live in the database: each version row points at a lossless PNG written atomically
under ``data_dir/annotations`` *before* the row commits (the row is the acknowledgement).
"""

from __future__ import annotations

import datetime as dt

from sqlalchemy import JSON, DateTime, ForeignKey, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from app.store.db import Base, utcnow

#: Item workflow states, in workflow order.
ITEM_STATES = ("todo", "in_progress", "done", "reviewed", "rejected")


class AnnDatasetRow(Base):
    __tablename__ = "ann_datasets"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    name: Mapped[str] = mapped_column(String(255), index=True)
    task: Mapped[str] = mapped_column(String(32))  #: saliency | saliency-soft | suim | suim5
    classes: Mapped[list] = mapped_column(JSON, default=list)
    source: Mapped[dict] = mapped_column(JSON, default=dict)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)


class AnnItemRow(Base):
    __tablename__ = "ann_items"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    dataset_id: Mapped[str] = mapped_column(String(32), ForeignKey("ann_datasets.id", ondelete="CASCADE"), index=True)
    seq: Mapped[int] = mapped_column(Integer, default=0)
    name: Mapped[str] = mapped_column(String(255))
    image_path: Mapped[str] = mapped_column(String(1024))
    width: Mapped[int] = mapped_column(Integer)
    height: Mapped[int] = mapped_column(Integer)
    media_id: Mapped[str | None] = mapped_column(String(32), nullable=True)
    frame_index: Mapped[int | None] = mapped_column(Integer, nullable=True)
    state: Mapped[str] = mapped_column(String(16), default="todo", index=True)
    assignee: Mapped[str | None] = mapped_column(String(64), nullable=True)
    head_version: Mapped[int] = mapped_column(Integer, default=0)
    updated_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow, onupdate=utcnow)


class AnnVersionRow(Base):
    __tablename__ = "ann_versions"
    __table_args__ = (UniqueConstraint("item_id", "number", name="uq_ann_version_number"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    item_id: Mapped[str] = mapped_column(String(32), ForeignKey("ann_items.id", ondelete="CASCADE"), index=True)
    number: Mapped[int] = mapped_column(Integer)
    parent: Mapped[int] = mapped_column(Integer, default=0)
    author: Mapped[str] = mapped_column(String(64), default="anonymous")
    tool: Mapped[str] = mapped_column(String(255), default="")
    path: Mapped[str] = mapped_column(String(1024))
    sha256: Mapped[str] = mapped_column(String(64))
    labelled_px: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)


class AnnCommentRow(Base):
    __tablename__ = "ann_comments"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    item_id: Mapped[str] = mapped_column(String(32), ForeignKey("ann_items.id", ondelete="CASCADE"), index=True)
    author: Mapped[str] = mapped_column(String(64))
    text: Mapped[str] = mapped_column(Text)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)


class AnnotatorRow(Base):
    __tablename__ = "ann_annotators"

    name: Mapped[str] = mapped_column(String(64), primary_key=True)
    token_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    role: Mapped[str] = mapped_column(String(16), default="annotator")  #: annotator | reviewer
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)
