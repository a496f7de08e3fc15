"""Warm-up off the request path: prepare the default live look's models (backend selection, once
per machine) before the first browser asks for them, so a first visit rarely waits on 'preparing
model'."""

from __future__ import annotations

from app.pipeline import model_prep
from app.pipeline.live_look import choose


def prepare_default_look(registry, pipeline_ids) -> list[str]:
    """Prepare the models of the default live look (`live_look.choose`) that are not ready yet;
    returns their ids (none when there is no default look or all are ready)."""
    look = choose(registry, pipeline_ids)
    todo = model_prep.unprepared(registry, [look.model] if look else [])
    for mid in todo:
        model_prep.prepare(registry, mid)
    return list(todo)
