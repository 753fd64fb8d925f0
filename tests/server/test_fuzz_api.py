"""Schemathesis against a live server: generated requests per operation, no 5xx, answers that match the schema.

Bounded and reproducible: a few derandomized examples per operation (valid and invalid data), against a
server without scenes. Besides the answers' status, headers and bodies, schemathesis probes methods the
schema does not list (405 with ``Allow``) and checks that invalid data is refused.
"""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.checks import positive_data_acceptance

from tests.server.conftest import make_server


@pytest.fixture(scope="module")
def fuzz_server(tmp_path_factory):
    server = make_server(tmp_path_factory, scene=False, max_sessions=6, max_horizon=5.0)
    yield server
    server.stop()


@pytest.fixture(scope="module")
def api_schema(fuzz_server):
    return schemathesis.openapi.from_url(f"{fuzz_server.base}/openapi.json")


schema = schemathesis.pytest.from_fixture("api_schema")


@schema.parametrize()
@settings(
    max_examples=6,
    derandomize=True,
    deadline=None,
    database=None,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=list(HealthCheck),
)
def test_api_fuzz(case):
    """Each operation: no 5xx, documented statuses, bodies matching their schema, refused bad input.

    The import's body is declared as a bare object (a run record is only valid with its digest and events,
    which a generator cannot invent), so schema-valid bodies there are not expected to be accepted.
    """
    excluded = [positive_data_acceptance] if case.operation.path == "/api/runs/import" else []
    case.call_and_validate(timeout=30, excluded_checks=excluded)
