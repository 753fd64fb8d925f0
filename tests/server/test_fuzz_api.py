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

    The run import's and the tuning result's bodies are declared as bare objects (a file is only valid with
    its digest, events or rows, which a generator cannot invent); a session's config has cross-field rules
    (Mt1 < Mt, rule offset against width: docs/protocol.md §1) and a tuning job's axes and ranges name
    parameters whose own bounds decide what is valid, which the JSON schema cannot state; so schema-valid
    bodies of these are not expected to be accepted (they are still checked for no 5xx and their answers).
    """
    semantic = {
        ("POST", "/api/runs/import"),
        ("POST", "/api/sessions"),
        ("POST", "/api/tune/jobs"),
        ("POST", "/api/tune/results"),
    }
    excluded = [positive_data_acceptance] if (case.operation.method.upper(), case.operation.path) in semantic else []
    case.call_and_validate(timeout=30, excluded_checks=excluded)
