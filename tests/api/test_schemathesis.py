"""Property-based fuzzing of every operation in the OpenAPI spec (schemathesis, bounded examples):
no 5xx, and every documented response matches its schema."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, settings  # noqa: E402
from schemathesis.checks import not_a_server_error  # noqa: E402
from schemathesis.specs.openapi.checks import response_schema_conformance  # noqa: E402

from app.core.config import Settings  # noqa: E402
from app.main import create_app  # noqa: E402

DATA = Path(tempfile.mkdtemp(prefix="seascope-fuzz-"))
APP = create_app(Settings(data_dir=DATA / "data", dashboard=False, max_upload_mb=2.0, intra_op_threads=1))
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@pytest.fixture(scope="module", autouse=True)
def _running_app():
    from fastapi.testclient import TestClient

    with TestClient(APP):  # runs the lifespan: services up for the fuzzed calls
        yield
    shutil.rmtree(DATA, ignore_errors=True)


@schema.parametrize()
@settings(
    max_examples=4,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)
def test_no_5xx_and_responses_match_the_spec(case):
    case.call_and_validate(checks=[not_a_server_error, response_schema_conformance])
