"""One `Settings` object for the whole product (env prefix `SEASCOPE_`, optional `.env`)."""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


def physical_cores() -> int:
    """Physical core count (hyper-threads excluded where Linux tells us), at least 1."""
    try:
        cores = set()
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            phys = core = None
            for line in fh:
                if line.startswith("physical id"):
                    phys = line.split(":")[1].strip()
                elif line.startswith("core id"):
                    core = line.split(":")[1].strip()
                elif not line.strip():
                    if core is not None:
                        cores.add((phys, core))
                    phys = core = None
        if cores:
            return min(len(cores), os.cpu_count() or 1)
    except OSError:
        pass
    return max(1, os.cpu_count() or 1)


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="SEASCOPE_", env_file=".env", extra="ignore")

    data_dir: Path = Field(default=Path("./seascope-data"), description="uploads, results, database")
    database_url: str | None = Field(default=None, description="SQLAlchemy URL; default SQLite in data_dir")
    host: str = "127.0.0.1"
    api_port: int = 8000
    ui_port: int = 8080
    max_upload_mb: float = Field(default=2048.0, gt=0)
    max_body_mb: float = Field(
        default=32.0,
        gt=0,
        description="limit of any non-multipart request body "
        "(JSON, PNG masks), counted as the bytes stream in (413 above it)",
    )
    max_image_pixels: int = Field(
        default=40_000_000,
        ge=1,
        description="largest image / frame (width × height) decoded, checked from the header first (413 above it)",
    )
    max_zip_members: int = Field(default=20_000, ge=1, description="most members a dataset-import zip may hold")
    max_zip_extract_mb: float = Field(
        default=4096.0,
        gt=0,
        description="most bytes a dataset-import zip may expand to (declared and counted while extracting)",
    )
    max_zip_ratio: float = Field(
        default=100.0,
        gt=1,
        description="a dataset-import zip expanding past 64 MiB "
        "may grow at most this many times its compressed size (zip-bomb guard)",
    )
    heavy_workers: int = Field(
        default_factory=lambda: min(4, physical_cores()),
        ge=1,
        le=64,
        description="threads for inference, decoding, probing, zip extraction, metrics",
    )
    heavy_queue: int = Field(
        default=16,
        ge=0,
        description="requests that may wait for a heavy worker; beyond it the API answers 503 with Retry-After",
    )
    api_token: str | None = Field(default=None, description="bearer token guarding write endpoints")
    public_reads: bool = Field(
        default=False,
        description="with a token set: let GET requests for user data "
        "(media, frames, masks, exports, jobs, streams, snapshots) through without it",
    )
    cors_origins: list[str] = Field(default_factory=list)
    models_dir: Path | None = Field(default=None, description="user models folder (ONNX + card.json)")
    intra_op_threads: int = Field(default_factory=physical_cores, ge=1)
    backend: str = Field(
        default="auto",
        description="inference backend: auto | onnxruntime | openvino "
        "(optionally ':fp32' / ':bf16' / ':int8'); auto = fastest meeting the card's fidelity floor",
    )
    backend_pins: dict[str, str] = Field(
        default_factory=dict,
        description='per model id → backend, e.g. {"funie-gan": "openvino:bf16"} (env: SEASCOPE_BACKEND_PINS as JSON)',
    )
    job_workers: int = Field(default=1, ge=1, le=16)
    dashboard: bool = True
    stream_stall_s: float = Field(default=2.0, gt=0, description="a live stream silent this long reconnects")
    media_roots: list[Path] = Field(
        default_factory=list,
        description="folders (besides the data dir) whose files "
        "may be opened as streams (env: SEASCOPE_MEDIA_ROOTS as a JSON list)",
    )
    stream_max_failures: int = Field(
        default=5,
        ge=1,
        description="a file stream that fails to open this many "
        "times in a row without ever giving a frame ends `failed`",
    )
    sample_media: Path | None = Field(default=None, description="footage the dashboard opens on")
    ray_address: str | None = Field(
        default=None,
        description='Ray cluster for `"executor": "ray"` jobs '
        "(`auto`, `ray://head:10001`); unset = a local Ray started by the server",
    )
    ray_workers: int = Field(default=2, ge=1, description="Ray actors (one model set each) per archive job")

    @field_validator("api_token")
    @classmethod
    def _empty_token_is_none(cls, v: str | None) -> str | None:
        return v or None

    @property
    def db_url(self) -> str:
        return self.database_url or f"sqlite:///{(self.data_dir / 'seascope.db').resolve()}"

    @property
    def max_upload_bytes(self) -> int:
        return int(self.max_upload_mb * 1024 * 1024)

    @property
    def max_body_bytes(self) -> int:
        return int(self.max_body_mb * 1024 * 1024)

    @property
    def max_zip_extract_bytes(self) -> int:
        return int(self.max_zip_extract_mb * 1024 * 1024)

    @property
    def user_models_dir(self) -> Path:
        return self.models_dir or (self.data_dir / "models")

    def ensure_dirs(self) -> None:
        for sub in ("media", "jobs", "tmp", "models"):
            (self.data_dir / sub).mkdir(parents=True, exist_ok=True)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
