"""OpenVINO backend (optional extra: ``pip install "seascope[openvino]"``).

It compiles the same ``.onnx`` file for the CPU plugin with an explicit inference precision:
``fp32`` (``INFERENCE_PRECISION_HINT=f32``), ``bf16`` (only offered where the CPU plugin reports
BF16 — AVX512-BF16 / AMX; elsewhere OpenVINO would silently run f32), ``fp16`` (where it reports
FP16) and ``int8``. int8 comes from NNCF post-training quantisation when ``nncf`` is importable
(``int8_via = "nncf"``); otherwise OpenVINO runs the onnxruntime-quantised QDQ model, whose
Q/DQ pairs its low-precision transformations turn into int8 kernels (``int8_via = "onnxruntime-qdq"``).
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import threading
from pathlib import Path

import numpy as np

from app.inference.backends.base import EXTRAS, Calibration, MissingBackend

log = logging.getLogger(__name__)

_HINT = {"fp32": "f32", "bf16": "bf16", "fp16": "f16"}
_CAPS = {"fp32": "FP32", "bf16": "BF16", "fp16": "FP16", "int8": "INT8"}
_NNCF_LOCK = threading.Lock()


def _ov():
    try:
        import openvino as ov
    except ImportError as exc:
        raise MissingBackend(f"the openvino backend is not installed: {EXTRAS['openvino']}") from exc
    return ov


@functools.lru_cache(maxsize=1)
def _core():
    return _ov().Core()


def installed() -> bool:
    return importlib.util.find_spec("openvino") is not None


@functools.lru_cache(maxsize=1)
def capabilities() -> tuple[str, ...]:
    if not installed():
        return ()
    try:
        return tuple(_core().get_property("CPU", "OPTIMIZATION_CAPABILITIES"))
    except Exception as exc:  # noqa: BLE001 - a broken install counts as absent
        log.warning("openvino present but the CPU plugin failed: %s", exc)
        return ()


def ov_version() -> str:
    if not installed():
        return ""
    try:
        return _ov().__version__
    except MissingBackend:  # pragma: no cover
        return ""


def nncf_available() -> bool:
    return importlib.util.find_spec("nncf") is not None


class OvRunner:
    """A compiled model; one infer request per calling thread (the thread budget bounds concurrency)."""

    def __init__(self, compiled) -> None:
        self.compiled = compiled
        self.n_out = len(compiled.outputs)
        self._local = threading.local()

    def run(self, x: np.ndarray) -> list[np.ndarray]:
        req = getattr(self._local, "req", None)
        if req is None:
            req = self._local.req = self.compiled.create_infer_request()
        req.infer({0: np.ascontiguousarray(x, np.float32)})
        return [np.array(req.get_output_tensor(i).data, copy=True) for i in range(self.n_out)]

    def close(self) -> None:
        """Drop the compiled model (its memory goes back once the last infer request is gone)."""
        self._local = threading.local()
        self.compiled = None


class OpenVinoBackend:
    name = "openvino"

    def __init__(self, precision: str = "fp32") -> None:
        self.precision = precision

    @property
    def int8_via(self) -> str:
        return "nncf" if nncf_available() else "onnxruntime-qdq"

    def available(self) -> bool:
        return _CAPS.get(self.precision, "?") in capabilities()

    def version(self) -> str:
        v = ov_version()
        if self.precision == "int8" and nncf_available():
            try:
                import nncf

                v += f"+nncf{nncf.__version__}"
            except Exception:  # noqa: BLE001 - the version tag only; nncf is optional  # pragma: no cover
                pass
        return v

    def _config(self, threads: int) -> dict:
        cfg = {"INFERENCE_NUM_THREADS": int(threads), "PERFORMANCE_HINT": "LATENCY", "NUM_STREAMS": 1}
        if self.precision in _HINT:
            cfg["INFERENCE_PRECISION_HINT"] = _HINT[self.precision]
        return cfg

    def _nncf_model(self, path: Path, calibration: Calibration, cache_dir: Path | None, tag: str):
        import tempfile

        import nncf

        ov = _ov()
        cache_dir = Path(cache_dir or tempfile.mkdtemp(prefix="seascope-q-"))
        cache_dir.mkdir(parents=True, exist_ok=True)
        ver = ov.__version__.split("-")[0]
        xml = cache_dir / f"{(tag or path.stem)[:16]}-ov{ver}-nncf{nncf.__version__}-int8.xml"
        with _NNCF_LOCK:
            if not xml.is_file():
                tensors = [np.ascontiguousarray(t, np.float32) for t in calibration()]
                if not tensors:
                    raise ValueError("int8 quantisation needs calibration images")
                import contextlib
                import sys

                with contextlib.redirect_stdout(sys.stderr):  # NNCF's progress bar must not corrupt --json
                    q = nncf.quantize(_core().read_model(str(path)), nncf.Dataset(tensors), subset_size=len(tensors))
                tmp = xml.with_suffix(".part.xml")
                ov.save_model(q, str(tmp), compress_to_fp16=False)
                tmp.with_suffix(".bin").replace(xml.with_suffix(".bin"))
                tmp.replace(xml)
        return str(xml)

    def compile(
        self,
        path: Path,
        threads: int,
        calibration: Calibration | None = None,
        cache_dir: Path | None = None,
        tag: str = "",
    ) -> OvRunner:
        if not installed():
            raise MissingBackend(f"the openvino backend is not installed: {EXTRAS['openvino']}")
        if not self.available():
            raise MissingBackend(
                f"openvino:{self.precision} is not supported by this CPU "
                f"(OpenVINO CPU capabilities: {', '.join(capabilities()) or 'none'})"
            )
        model = str(path)
        if self.precision == "int8":
            if calibration is None:
                raise ValueError("openvino:int8 needs calibration images")
            if nncf_available():
                model = self._nncf_model(Path(path), calibration, cache_dir, tag)
            else:
                from app.inference.backends.ort import quantize_qdq

                model = str(quantize_qdq(Path(path), calibration, cache_dir, tag))
        compiled = _core().compile_model(model, "CPU", self._config(threads))
        return OvRunner(compiled)

    def __repr__(self) -> str:
        return f"OpenVinoBackend({self.precision})"
