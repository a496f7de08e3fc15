"""onnxruntime backends: CPU fp32 (the reference and portable default), CPU static int8 (QDQ),
and the CUDA / TensorRT execution providers when the installed onnxruntime has them."""

from __future__ import annotations

import logging
import threading
from pathlib import Path

import numpy as np

from app.inference.backends.base import Calibration, MissingBackend

log = logging.getLogger(__name__)

_QUANT_LOCK = threading.Lock()


def _ort():
    try:
        import onnxruntime as ort
    except ImportError as exc:  # pragma: no cover - onnxruntime is a core dependency
        raise MissingBackend("onnxruntime is not installed: pip install onnxruntime") from exc
    return ort


def ort_version() -> str:
    try:
        return _ort().__version__
    except MissingBackend:  # pragma: no cover
        return ""


def providers() -> list[str]:
    try:
        return list(_ort().get_available_providers())
    except MissingBackend:  # pragma: no cover
        return []


def dynamic_input(path: Path) -> bool:
    """True when the model's first input has a symbolic (any-size) spatial dimension."""
    try:
        import onnx

        model = onnx.load(str(path), load_external_data=False)
        dims = model.graph.input[0].type.tensor_type.shape.dim
        return any(not d.dim_value for d in list(dims)[2:])
    except Exception:  # noqa: BLE001 - unknown: treat as dynamic (the memory-safe choice)
        return True


class OrtRunner:
    """One onnxruntime session.

    Memory (see the README, "arena settings"): a model with a fixed input shape keeps the CPU
    memory arena and the memory pattern (one shape, planned once, reused: fastest). A model with
    dynamic input dimensions runs with ``enable_cpu_mem_arena = False`` and ``enable_mem_pattern =
    False``: with the arena every new input size grows the arena to that size's peak and never gives
    it back (a 4× SR of one 640×480 frame kept gigabytes), without it the activations are returned to
    the allocator after each run. `close()` drops the session at once.
    """

    def __init__(
        self, path: Path, threads: int, providers: list, spinning: bool = True, arena: bool | None = None
    ) -> None:
        ort = _ort()
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.arena = (not dynamic_input(path)) if arena is None else bool(arena)
        opts.enable_cpu_mem_arena = self.arena
        opts.enable_mem_pattern = self.arena
        if not spinning:
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self.session = ort.InferenceSession(str(path), sess_options=opts, providers=providers)
        self.input_name = self.session.get_inputs()[0].name

    def run(self, x: np.ndarray) -> list[np.ndarray]:
        if self.session is None:
            raise RuntimeError("this onnxruntime session was closed")
        return self.session.run(None, {self.input_name: x})

    def close(self) -> None:
        self.session = None


def default_spinning() -> bool:
    """Whether idle intra-op threads busy-wait (``session.intra_op.allow_spinning``).

    ``SEASCOPE_ORT_SPINNING=1|0`` decides; unset, spinning is off on machines with ≤ 4 physical cores:
    there a live pipeline's non-network work (resize, colour transfer, decoding, encoding) runs beside
    a network and a spinning pool thread takes the core it needs; on bigger machines it stays on
    (onnxruntime's default: lower latency per run)."""
    import os

    env = os.environ.get("SEASCOPE_ORT_SPINNING", "").strip().lower()
    if env in ("1", "true", "yes", "on"):
        return True
    if env in ("0", "false", "no", "off"):
        return False
    from app.core.config import physical_cores

    return physical_cores() > 4


class _Reader:
    """`CalibrationDataReader` over a list of input tensors."""

    def __init__(self, name: str, tensors) -> None:
        self._it = iter([{name: np.ascontiguousarray(t, np.float32)} for t in tensors])

    def get_next(self):
        return next(self._it, None)

    def rewind(self) -> None:  # pragma: no cover - newer ORT API
        pass


def quantize_qdq(path: Path, calibration: Calibration, cache_dir: Path | None, tag: str = "") -> Path:
    """Static int8 QDQ (uint8 activations, per-channel int8 weights), calibrated on `calibration`.

    The result is cached beside the other engine files (`<cache_dir>/<stem>-<ort>-qdq.onnx`); the
    caller's `tag` (model sha256) keys it. OpenVINO executes the same QDQ file as int8.
    """
    ort = _ort()
    import tempfile

    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

    cache_dir = Path(cache_dir or tempfile.mkdtemp(prefix="seascope-q-"))
    cache_dir.mkdir(parents=True, exist_ok=True)
    out = cache_dir / f"{(tag or path.stem)[:16]}-ort{ort.__version__}-qdq.onnx"
    with _QUANT_LOCK:
        if out.is_file():
            return out
        tensors = list(calibration())
        if not tensors:
            raise ValueError("int8 quantisation needs calibration images")
        src = path
        pre = out.with_suffix(".pre.onnx")
        try:  # shape inference + graph clean-up as onnxruntime recommends before quantising
            from onnxruntime.quantization.shape_inference import quant_pre_process

            quant_pre_process(str(path), str(pre), skip_symbolic_shape=True)
            src = pre
        except Exception as exc:  # noqa: BLE001 - pre-processing is an optimisation only
            log.debug("quant_pre_process skipped: %s", exc)
        name = ort.InferenceSession(str(src), providers=["CPUExecutionProvider"]).get_inputs()[0].name

        class Reader(_Reader, CalibrationDataReader):
            pass

        tmp = out.with_suffix(".part.onnx")
        # the calibrator keeps only per-tensor ReduceMin/ReduceMax scalars per image; its memory is one
        # forward pass at the calibration size, which is why calibration runs at the network size
        quantize_static(
            str(src),
            str(tmp),
            Reader(name, tensors),
            quant_format=QuantFormat.QDQ,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
            per_channel=True,
            op_types_to_quantize=_op_types(),
        )
        tmp.replace(out)
        pre.unlink(missing_ok=True)
    return out


def _op_types() -> list[str] | None:
    """Every op onnxruntime's QDQ quantiser handles except a free-standing BatchNormalization (one
    that could not be folded into a conv, e.g. after LeakyReLU in FUnIE-GAN): quantising its
    per-channel vectors costs fidelity and buys no speed."""
    try:
        from onnxruntime.quantization.registry import QDQRegistry, QLinearOpsRegistry

        return sorted(k for k in {**QLinearOpsRegistry, **QDQRegistry} if k != "BatchNormalization")
    except Exception:  # noqa: BLE001 - registry layout differs between versions: use the default
        return None


class OrtBackend:
    """onnxruntime on one execution provider at one precision."""

    #: name → (execution provider, precisions offered)
    VARIANTS = {
        "onnxruntime": ("CPUExecutionProvider", ("fp32", "int8")),
        "onnxruntime-cuda": ("CUDAExecutionProvider", ("fp32",)),
        "onnxruntime-tensorrt": ("TensorrtExecutionProvider", ("fp32", "fp16")),
    }

    def __init__(self, name: str = "onnxruntime", precision: str = "fp32", spinning: bool | None = None) -> None:
        if name not in self.VARIANTS:
            raise ValueError(name)
        self.name = name
        self.precision = precision
        self.provider = self.VARIANTS[name][0]
        self.spinning = default_spinning() if spinning is None else spinning

    def available(self) -> bool:
        return self.provider in providers() and self.precision in self.VARIANTS[self.name][1]

    def version(self) -> str:
        return ort_version()

    def _providers(self) -> list:
        if self.provider == "TensorrtExecutionProvider":
            return [
                (self.provider, {"trt_fp16_enable": self.precision == "fp16"}),
                "CUDAExecutionProvider",
                "CPUExecutionProvider",
            ]
        if self.provider == "CUDAExecutionProvider":
            return [self.provider, "CPUExecutionProvider"]
        return ["CPUExecutionProvider"]

    def compile(
        self,
        path: Path,
        threads: int,
        calibration: Calibration | None = None,
        cache_dir: Path | None = None,
        tag: str = "",
    ) -> OrtRunner:
        if not self.available():
            raise MissingBackend(
                f"{self.name}:{self.precision} is not available here (onnxruntime providers: {', '.join(providers())})"
            )
        path = Path(path)
        if self.precision == "int8":
            if calibration is None:
                raise ValueError("onnxruntime:int8 needs calibration images")
            path = quantize_qdq(path, calibration, cache_dir, tag)
        return OrtRunner(path, threads, self._providers(), self.spinning)

    def __repr__(self) -> str:
        return f"OrtBackend({self.name}:{self.precision})"
