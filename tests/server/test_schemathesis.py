"""Property-based requests from the OpenAPI spec (schemathesis) against a real server: no 5xx.

Bounded so CI stays fast: derandomized, 25 examples per operation.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from tests.server.conftest import Server


@pytest.fixture(scope="module")
def api_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = Server(tmp_path_factory.mktemp("schemathesis"))
    s.start()
    yield s
    s.stop()


@pytest.fixture(scope="module")
def api_schema(api_server: Server) -> schemathesis.BaseSchema:
    return schemathesis.openapi.from_url(f"{api_server.url}/openapi.json")


def test_no_server_errors(api_schema: schemathesis.BaseSchema) -> None:
    # Schemathesis's own pytest plugin does not load under this pytest; its
    # strategies are driven by Hypothesis directly instead, one operation at a time.
    tried = []
    for result in api_schema.get_all_operations():
        operation = result.ok()

        @given(case=operation.as_strategy())
        @settings(
            max_examples=25,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        def no_5xx(case: schemathesis.Case) -> None:
            response = case.call(timeout=30)
            assert response.status_code < 500, (
                f"{case.method} {case.formatted_path}: {response.status_code} {response.text[:300]}"
            )

        no_5xx()
        tried.append(f"{operation.method.upper()} {operation.path}")
    assert len(tried) >= 14, tried  # every operation of the contract was exercised
