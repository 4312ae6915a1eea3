"""Schema-driven fuzzing of the real served API: every operation of ``/openapi.json`` gets
generated requests (``EXAMPLES`` each, a fixed derandomised seed) against a real
``counterbalance serve --no-view`` process, and every answer is checked against the document:
no server error, a documented status code, a documented content type and headers, a body that
fits the documented schema.

It covers the operations listed in ``OPERATIONS`` (all 30 the server documents; a test checks
the two lists agree).
"""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from tests.test_api_server import Server

EXAMPLES = 40
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance,
          response_headers_conformance, response_schema_conformance]
OPERATIONS = [
    "GET /api/health", "GET /api/motions", "GET /api/motions/{name}", "PUT /api/motions/{name}",
    "DELETE /api/motions/{name}", "PATCH /api/motions/{name}/sequences/{seq}/joints/{joint}/points/{index}",
    "POST /api/motions/{name}/sequences/{seq}/points", "DELETE /api/motions/{name}/sequences/{seq}/points/{index}",
    "POST /api/motions/{name}/copy", "GET /api/motions/{name}/xml", "PUT /api/motions/{name}/xml",
    "GET /api/settings", "PUT /api/settings", "GET /api/environment", "PUT /api/environment",
    "GET /api/session", "PUT /api/session", "POST /api/jobs", "GET /api/jobs", "GET /api/jobs/{job_id}",
    "POST /api/jobs/{job_id}/cancel", "GET /api/jobs/{job_id}/events", "GET /api/jobs/{job_id}/frame",
    "GET /api/jobs/{job_id}/frames", "GET /api/jobs/{job_id}/trace", "GET /api/jobs/{job_id}/files/{name}",
    "GET /api/robots", "GET /api/robots/{name}", "GET /api/motions/{name}/webots", "PUT /api/motions/{name}/webots",
]


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    server = Server(tmp_path_factory.mktemp("contract"))
    yield server
    server.stop()


@pytest.fixture(scope="module")
def api_schema(served):
    return schemathesis.openapi.from_url(served.url + "/openapi.json")


def test_the_fuzzing_covers_every_documented_operation(served):
    document = served.http.get("/openapi.json").json()
    served_ops = [f"{m.upper()} {p}" for p, ops in document["paths"].items() for m in ops]
    assert sorted(served_ops) == sorted(OPERATIONS)


# (schemathesis' own pytest loader does not run on pytest 9: the operations are taken one by one)
@pytest.mark.parametrize("operation", OPERATIONS)
def test_every_answer_fits_the_document(operation, api_schema, served):
    method, path = operation.split(" ", 1)
    strategy = api_schema[path][method].as_strategy()
    answers: dict[int, int] = {}

    @settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(case=strategy)
    def fuzz(case):
        response = case.call_and_validate(base_url=served.url, checks=CHECKS, timeout=60)
        answers[response.status_code] = answers.get(response.status_code, 0) + 1

    fuzz()
    assert answers and max(answers) < 500, answers
