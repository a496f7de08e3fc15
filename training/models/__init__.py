"""PyTorch re-implementations of the dissertation's restoration networks (training only).

Built from ``shared/docs/architectures.md`` §1–§4; the runtime never imports torch — models are
exported to ONNX (``training.export``) and served from ``app/models/<id>/``.
"""

from __future__ import annotations

from .common import ch, count_params, keras_same_pad  # noqa: F401
