"""Moved: the player's head-up text and banners are `app.render.hud`, the processed side is
`app.render.processed` (re-exported here from their old path)."""

from app.render.hud import banner, short_source, timing_table  # noqa: F401 - re-exported from the old path
from app.render.processed import processed_view  # noqa: F401 - re-exported from the old path
