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
    api_token: str | None = Field(default=None, description="bearer token guarding write endpoints")
    cors_origins: list[str] = Field(default_factory=list)
    models_dir: Path | None = Field(default=None, description="user models folder (ONNX + card.json)")
    intra_op_threads: int = Field(default_factory=physical_cores, ge=1)
    backend: str = Field(default="auto", description="inference backend: auto | onnxruntime | openvino "
                         "(optionally ':fp32' / ':bf16' / ':int8'); auto = fastest meeting the card's fidelity floor")
    backend_pins: dict[str, str] = Field(default_factory=dict, description="per model id → backend, e.g. "
                                         '{"funie-gan": "openvino:bf16"} (env: SEASCOPE_BACKEND_PINS as JSON)')
    job_workers: int = Field(default=1, ge=1, le=16)
    dashboard: bool = True
    stream_stall_s: float = Field(default=2.0, gt=0, description="a live stream silent this long reconnects")
    sample_media: Path | None = Field(default=None, description="footage the dashboard opens on")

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
    def user_models_dir(self) -> Path:
        return self.models_dir or (self.data_dir / "models")

    def ensure_dirs(self) -> None:
        for sub in ("media", "jobs", "tmp", "models"):
            (self.data_dir / sub).mkdir(parents=True, exist_ok=True)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
