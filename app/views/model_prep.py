"""Moved to `app.pipeline.model_prep` (the player loop prepares models; views only show it)."""

from app.pipeline.model_prep import is_onnx, is_ready, prepare, preparing_now, run_models, unprepared  # noqa: F401 - re-exported from the old path
