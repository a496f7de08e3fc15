"""The viser Annotate view builds, lists datasets / items, embeds the editor iframe and reviews."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from ann_serve import free_port

from app.annotation.service import AnnotationService
from app.store.db import Database


def test_annotate_view_browse_review_agree(tmp_path):
    viser = pytest.importorskip("viser")
    from app.views import annotate_view

    db = Database(f"sqlite:///{tmp_path / 'a.db'}")
    ann = AnnotationService(db, tmp_path)
    ds = ann.create_dataset("reef", "saliency")
    items = [ann.add_item(ds.id, np.full((20, 30, 3), k * 40, np.uint8), f"f{k}") for k in range(3)]
    m = np.zeros((20, 30), np.uint8)
    m[5:15, 5:15] = 255
    ann.save_mask(items[0].id, m, 0, author="ann")
    ann.save_mask(items[0].id, m, 1, author="bob")
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        svc = SimpleNamespace(annotations=ann, media=None, registry=None)
        view = annotate_view.build(server, svc, "http://127.0.0.1:9999")
        assert view._dataset_id() == ds.id and view._item_id() == items[0].id
        assert f"item={items[0].id}" in view.gui_editor.content and "<iframe" in view.gui_editor.content
        assert "f2" in view.gui_table.content and "3 items" in view.gui_stats.content
        view.set_state("reviewed")
        assert ann.item(items[0].id).state == "reviewed"
        view.gui_state.value = "todo"
        view.refresh_items()
        assert len(view.gui_item.options) == 2
        view.gui_a.value, view.gui_b.value = "ann", "bob"
        view.compute_agreement()
        assert "iou **1.000**" in view.gui_agree_out.content
        view.gui_name.value = "empty"
        view.create_dataset()
        assert len(ann.datasets()) == 2 and "created" in view.gui_create_msg.content
    finally:
        server.stop()
        db.dispose()
