"""Bad requests get RFC 9457 problems (422, 404, 405, 413, 503), never HTML and never a 500."""

from __future__ import annotations

import json
from collections.abc import Iterator

import httpx
import pytest
from api_helpers import move_to
from api_helpers import problem as assert_problem


@pytest.fixture
def session_id(http: httpx.Client) -> int:
    return http.post("/v1/sessions", json={"name": "problems"}).json()["id"]


@pytest.fixture
def json_post(http: httpx.Client) -> Iterator[object]:
    def post(path: str, text: str) -> httpx.Response:
        return http.post(path, content=text, headers={"content-type": "application/json"})

    yield post


@pytest.mark.parametrize(
    ("path", "body", "field"),
    [
        ("/v1/emulator/pose", '{"q_deg": [0, 0, 0, 0, 0', "body"),
        ("/v1/emulator/pose", '{"q_deg": [NaN, 0, 0, 0, 0, 0]}', "body.q_deg.0"),
        ("/v1/emulator/pose", '{"q_deg": [0, Infinity, 0, 0, 0, 0]}', "body.q_deg.1"),
        ("/v1/emulator/pose", '{"q_deg": [0, 0, 1e999, 0, 0, 0]}', "body.q_deg.2"),
        ("/v1/emulator/pose", '{"q_deg": [0, 0, 0, 0, 0]}', "body.q_deg"),
        ("/v1/emulator/pose", '{"q_deg": [0, 0, 0, 0, 0, 0, 0]}', "body.q_deg"),
        ("/v1/emulator/pose", '{"q_deg": ["0", 0, 0, 0, 0, 0]}', "body.q_deg.0"),
        ("/v1/emulator/pose", '{"q_deg": [0, 0, 0, 0, 0, 0], "speed": 2}', "body.speed"),
        ("/v1/emulator/pose", "[]", "body"),
        ("/v1/sessions", '{"name": 5}', "body.name"),
        ("/v1/sessions", '{"name": ""}', "body.name"),
        ("/v1/sessions", '{"nmae": "typo"}', "body.name"),
        ("/v1/calibrations", '{"session_id": true}', "body.session_id"),
        ("/v1/parameters", '{"joints": [], "probe_mm": [0, 0, 98]}', "body.joints"),
    ],
)
def test_bad_bodies_are_422_naming_the_field(
    json_post: object, path: str, body: str, field: str
) -> None:
    problem = assert_problem(json_post(path, body), 422)  # type: ignore[operator]
    fields = [error["field"] for error in problem["errors"]]  # type: ignore[union-attr]
    assert any(f == field or f.startswith(f"{field}.") for f in fields), fields


def test_bad_point_bodies(http: httpx.Client, json_post: object, session_id: int) -> None:
    move_to(http, [0, 0, 0, 0, 0, 0])
    path = f"/v1/sessions/{session_id}/points"
    for body in (
        '{"reference_mm": [1, 2]}',
        '{"reference_mm": [1, 2, 3, 4]}',
        '{"reference_mm": [1, NaN, 3]}',
        '{"reference_mm": "1,2,3"}',
        '{"note": 7}',
    ):
        assert_problem(json_post(path, body), 422)  # type: ignore[operator]
    assert http.get(f"/v1/sessions/{session_id}").json()["point_count"] == 0
    point = http.post(path, json={"note": "ok"}).json()
    patch = f"{path}/{point['id']}"
    assert_problem(http.patch(patch, json={"note": ["x"]}), 422)
    assert_problem(http.patch(patch, json={}), 422)


def test_parameter_upload_is_validated(http: httpx.Client, json_post: object) -> None:
    nominal = http.get("/v1/parameters/active").json()["parameters"]
    joints = [dict(j) for j in nominal["joints"]]
    joints[2]["d_mm"] = float("nan")
    text = json.dumps({**nominal, "joints": joints})
    assert "NaN" in text
    assert_problem(json_post("/v1/parameters", text), 422)  # type: ignore[operator]
    assert_problem(http.post("/v1/parameters", json={**nominal, "model": "mdh"}), 422)
    assert_problem(http.post("/v1/parameters", json={**nominal, "probe_mm": [0, 0]}), 422)
    created = http.post("/v1/parameters", json={**nominal, "name": "copy", "notes": "test"})
    assert created.status_code == 201, created.text
    record = created.json()
    assert record["source"] == "upload" and record["notes"] == "test" and not record["active"]
    assert record["parameters"]["name"] == "copy"
    assert http.get(f"/v1/parameters/{record['id']}").json() == record


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("GET", "/v1/sessions/999999"),
        ("POST", "/v1/sessions/999999/close"),
        ("GET", "/v1/sessions/999999/points"),
        ("DELETE", "/v1/sessions/999999/points/1"),
        ("GET", "/v1/calibrations/999999"),
        ("POST", "/v1/calibrations/999999/activate"),
        ("GET", "/v1/parameters/999999"),
        ("POST", "/v1/parameters/999999/activate"),
        ("GET", "/v1/no/such/route"),
        ("GET", "/no/such/page"),  # "/" is the console
    ],
)
def test_unknown_things_are_404_problems(http: httpx.Client, method: str, path: str) -> None:
    assert_problem(http.request(method, path), 404)


def test_unknown_points_and_parameter_sets(http: httpx.Client, session_id: int) -> None:
    move_to(http, [0, 0, 0, 0, 0, 0])
    assert_problem(http.post("/v1/sessions/999999/points"), 404)
    assert_problem(http.delete(f"/v1/sessions/{session_id}/points/999999"), 404)
    assert_problem(http.patch(f"/v1/sessions/{session_id}/points/999999", json={"note": "x"}), 404)
    points = f"/v1/sessions/{session_id}/points"
    assert_problem(http.get(points, params={"parameters": 999999}), 404)
    assert_problem(http.get(points, params={"format": "xlsx"}), 422)
    assert_problem(http.get("/v1/sessions/not-a-number"), 422)
    assert_problem(http.get(f"/v1/sessions/{2**70}"), 422)


def test_closed_sessions_take_no_points(http: httpx.Client, session_id: int) -> None:
    move_to(http, [0, 0, 0, 0, 0, 0])
    closed = http.post(f"/v1/sessions/{session_id}/close").json()
    assert closed["closed"] and closed["closed_at"] is not None
    problem = assert_problem(http.post(f"/v1/sessions/{session_id}/points"), 409)
    assert "closed" in str(problem["detail"])


def test_wrong_method_is_a_405_problem(http: httpx.Client) -> None:
    assert_problem(http.put("/v1/sessions"), 405)


def test_oversized_bodies_are_413(http: httpx.Client) -> None:
    big = b'{"name": "' + b"x" * (2 << 20) + b'"}'
    assert_problem(http.post("/v1/sessions", content=big), 413)

    def chunks() -> Iterator[bytes]:
        yield b'{"name": "'
        for _ in range(64):
            yield b"x" * 65536
        yield b'"}'

    streamed = http.post(
        "/v1/sessions", content=chunks(), headers={"content-type": "application/json"}
    )
    assert_problem(streamed, 413)
