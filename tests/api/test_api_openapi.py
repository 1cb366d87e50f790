"""The OpenAPI document is the HTTP contract: complete, resolvable, with units, and /docs renders.

(Schemathesis, run by hand against a live daemon, validates it against the OpenAPI 3.1 meta
schema; these checks keep what it relies on from regressing without that dependency.)
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

METHODS = {"get", "post", "put", "patch", "delete"}
WRITES = {"post", "put", "patch", "delete"}
UNIT_NAME = re.compile(r"_(mm|deg|hz|s|us|ms|c)$")
UNIT_WORDS = re.compile(r"\b(mm|degrees?|Hz|seconds|unix|µs|microseconds|dimensionless|unitless)\b")
PROBLEM = {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}


@pytest.fixture(scope="module")
def schema(emulated: Any) -> dict[str, Any]:
    with emulated.client() as http:
        response = http.get("/openapi.json")
    assert response.status_code == 200
    return response.json()


def operations(schema: dict[str, Any]) -> Iterator[tuple[str, str, dict[str, Any]]]:
    for path, item in schema["paths"].items():
        for method, operation in item.items():
            if method in METHODS:
                yield path, method, operation


def refs(node: Any) -> Iterator[str]:
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "$ref":
                yield value
            else:
                yield from refs(value)
    elif isinstance(node, list):
        for item in node:
            yield from refs(item)


def test_docs_render(http: httpx.Client) -> None:
    docs = http.get("/docs")
    assert docs.status_code == 200 and docs.headers["content-type"].startswith("text/html")
    assert "swagger-ui" in docs.text and "/openapi.json" in docs.text
    assert "cdn." not in docs.text, "the docs page must work without internet access"
    for asset in ("swagger-ui-bundle.js", "swagger-ui.css"):
        assert http.get(f"/static-offline-docs/{asset}").status_code == 200
    redoc = http.get("/redoc")
    assert redoc.status_code == 200 and "cdn." not in redoc.text


def test_the_schema_is_openapi_3_and_every_reference_resolves(schema: dict[str, Any]) -> None:
    assert re.fullmatch(r"3\.\d+\.\d+", schema["openapi"])
    assert schema["info"]["title"] and schema["info"]["version"] and schema["info"]["description"]
    components = schema["components"]["schemas"]
    for ref in set(refs(schema)):
        assert ref.startswith("#/components/schemas/") and ref.rsplit("/", 1)[1] in components
    ids = [operation["operationId"] for _, _, operation in operations(schema)]
    assert len(ids) == len(set(ids))


def test_every_operation_is_described_and_its_errors_are_problems(schema: dict[str, Any]) -> None:
    expected = {"/v1/device", "/v1/points/latest", "/v1/sessions", "/v1/calibrations"}
    assert expected <= set(schema["paths"])
    for path, method, operation in operations(schema):
        where = f"{method.upper()} {path}"
        assert operation.get("summary") and operation.get("description"), where
        responses = operation["responses"]
        assert any(code.startswith("2") for code in responses), where
        for code, response in responses.items():
            assert response.get("description"), (where, code)
            if int(code) >= 400:
                assert response["content"] == PROBLEM, (where, code)
        if method in WRITES:
            assert {"413", "415", "422"} <= set(responses), where
        for parameter in operation.get("parameters", []):
            assert parameter["in"] == "path" or parameter.get("description"), (where, parameter)


def test_every_number_says_its_unit(schema: dict[str, Any]) -> None:
    """A float field is named with its unit (x_mm, rate_hz) or says it (mm, degrees, unix s)."""
    missing = []
    for name, component in schema["components"]["schemas"].items():
        for field, spec in component.get("properties", {}).items():
            holds_number = '"number"' in str(spec).replace("'", '"')
            described = UNIT_WORDS.search(spec.get("description", ""))
            if holds_number and not UNIT_NAME.search(field) and not described:
                missing.append(f"{name}.{field}")
    assert not missing, missing


def test_bounds_of_request_numbers_are_in_the_schema(schema: dict[str, Any]) -> None:
    components = schema["components"]["schemas"]
    reference = components["CaptureRequest"]["properties"]["reference_mm"]["anyOf"][0]["items"]
    assert reference["maximum"] == 1e6 and reference["minimum"] == -1e6
    q = components["EmulatorPose"]["properties"]["q_deg"]["items"]
    assert q["maximum"] == 3600 and q["minimum"] == -3600
    calibration = components["CalibrationRequest"]
    assert {"required": ["session_ids"]} in calibration["anyOf"]
