"""Hostile input found by fuzzing the running daemon: each gets a 4xx problem, never a 500, and
nothing already stored becomes unreadable."""

from __future__ import annotations

import asyncio
import json
import time
from typing import Any

import httpx
import pytest
import websockets
from api_helpers import RunningDaemon, error_fields, move_to, problem, stream_items, wait_until

from aacmm_daemon.kinematics import ParameterSet

JSON = {"content-type": "application/json"}


def nested(levels: int) -> bytes:
    return b'{"name": "deep", "artefact": ' + b'{"a":' * levels + b"1" + b"}" * levels + b"}"


@pytest.mark.parametrize(
    ("body", "words"),
    [
        (b'{"name": "\xe2\x82"}', "not UTF-8"),  # was a bare 400 'error parsing the body'
        (b"\xff\xfe\x00", "not UTF-8"),
        (b'{"name": "x"', "not valid JSON"),
        (nested(300), "nested more than 32"),  # was stored, then a 500 on every GET /v1/sessions
        (nested(5000), "nested more than 32"),  # was a bare 400 (RecursionError)
        (b'{"name": "x", "artefact": {"v": "\\ud800"}}', "lone surrogate"),  # was a poison 500
    ],
)
def test_bodies_that_cannot_be_stored_and_read_back_are_422(
    http: httpx.Client, body: bytes, words: str
) -> None:
    before = http.get("/v1/sessions").json()["sessions"]
    found = problem(http.post("/v1/sessions", content=body, headers=JSON), 422)
    assert words in found["detail"], found
    listed = http.get("/v1/sessions")
    assert listed.status_code == 200 and listed.json()["sessions"] == before


@pytest.mark.parametrize(
    "content_type", [None, "text/plain", "application/x-www-form-urlencoded", "text/json"]
)
def test_bodies_that_are_not_json_are_415(http: httpx.Client, content_type: str | None) -> None:
    headers = {} if content_type is None else {"content-type": content_type}
    found = problem(http.post("/v1/sessions", content=b'{"name": "x"}', headers=headers), 415)
    assert "Content-Type: application/json" in found["detail"]
    charset = {"content-type": "application/json; charset=utf-8"}
    assert http.post("/v1/sessions", content=b'{"name": "x"}', headers=charset).status_code == 201


@pytest.mark.parametrize(
    ("path", "body", "field"),
    [
        ("/v1/sessions", '{"name": "x", "artefact": {"v": NaN}}', "body.artefact.v"),
        ("/v1/sessions", '{"name": "x", "artefact": {"v": [1, -Infinity]}}', "body.artefact.v.1"),
        ("/v1/sessions", '{"name": "x", "artefact": {"v": 1e999}}', "body.artefact.v"),
        ("/v1/emulator/trigger", '{"ignored": NaN}', "body.ignored"),
    ],
)
def test_nan_where_no_model_looks_is_refused(
    http: httpx.Client, path: str, body: str, field: str
) -> None:
    assert field in error_fields(http.post(path, content=body, headers=JSON))


def test_parameter_set_extras_and_notes(http: httpx.Client) -> None:
    """NaN in an extra key was silently stored as null, and notes became the text 'None'."""
    nominal = http.get("/v1/parameters/1").json()["parameters"]
    text = json.dumps({**nominal, "notes": float("nan")})
    assert "body.notes" in error_fields(http.post("/v1/parameters", content=text, headers=JSON))
    text = json.dumps({**nominal, "calibrated_by": {"t": float("inf")}})
    extra = http.post("/v1/parameters", content=text, headers=JSON)
    assert "body.calibrated_by.t" in error_fields(extra)
    for notes, stored in ((None, ""), ("after the probe swap", "after the probe swap")):
        created = http.post("/v1/parameters", json={**nominal, "notes": notes})
        assert created.status_code == 201, created.text
        assert created.json()["notes"] == stored
    without = http.post("/v1/parameters", json={k: v for k, v in nominal.items() if k != "notes"})
    assert without.status_code == 201 and without.json()["notes"] == ""


@pytest.mark.parametrize(
    ("path", "body", "field"),
    [
        ("/v1/emulator/pose", {"q_deg": [1e20, 0, 0, 0, 0, 0]}, "body.q_deg.0"),
        (
            "/v1/probes",
            {"name": "p", "offset_mm": [0, 0, 1e308], "ball_diameter_mm": 6},
            "body.offset_mm.2",
        ),
        (
            "/v1/probes",
            {"name": "p", "offset_mm": [0, 0, 98], "ball_diameter_mm": 1e308},
            "body.ball_diameter_mm",
        ),
        (
            "/v1/sessions",
            {"name": "s", "kind": "sphere", "artefact": {"id": "S", "diameter_mm": 1e308}},
            "body.artefact.diameter_mm",
        ),
        (
            "/v1/sessions",
            {"name": "b", "kind": "length_bar", "artefact": {"id": "b", "length_mm": 1e308}},
            "body.artefact.length_mm",
        ),
        (
            "/v1/emulator/scenario",
            {"kind": "cone", "position_mm": [1e308, 0, 0]},
            "body.cone.position_mm.0",
        ),
    ],
)
def test_numbers_beyond_any_arm_are_422(
    http: httpx.Client, path: str, body: dict[str, Any], field: str
) -> None:
    found = error_fields(http.post(path, json=body))
    assert any(f == field or f.startswith(f"{field}.") for f in found), found


def test_absurd_lengths_are_refused_in_uploads(http: httpx.Client) -> None:
    nominal = http.get("/v1/parameters/1").json()["parameters"]
    joints = [dict(joint) for joint in nominal["joints"]]
    joints[0]["a_mm"] = 1.7e308  # with two more such lengths the points overflowed to inf
    found = error_fields(http.post("/v1/parameters", json={**nominal, "joints": joints}))
    assert "body.joints.0.a_mm" in found
    big = {**nominal, "probe_mm": [0, 0, 2e6]}
    assert "body.probe_mm.2" in error_fields(http.post("/v1/parameters", json=big))


def test_reference_beyond_any_instrument_is_422(http: httpx.Client) -> None:
    move_to(http, [0, 0, 0, 0, 0, 0])
    session = http.post("/v1/sessions", json={"name": "far reference"}).json()["id"]
    path = f"/v1/sessions/{session}/points"
    far = http.post(path, json={"reference_mm": [1e308, 0, 0]})
    assert "body.reference_mm.0" in error_fields(far)
    assert http.get(f"/v1/sessions/{session}").json()["point_count"] == 0


@pytest.mark.parametrize("kind", ["cone", "spat", "length_bar", "sphere", "location"])
def test_an_artefact_kind_left_without_its_artefact_is_422(http: httpx.Client, kind: str) -> None:
    """Leaving the key out used to skip the check (201, a session no calibration could use)."""
    found = error_fields(http.post("/v1/sessions", json={"name": "no artefact", "kind": kind}))
    assert "body.artefact" in found


def overflowing_set() -> ParameterSet:
    document = ParameterSet.nominal().to_dict()
    for joint in document["joints"][:3]:
        joint["a_mm"] = joint["d_mm"] = 1.7e308
    return ParameterSet.from_dict(document)


def test_a_stored_set_that_overflows_is_never_activated(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    """A set stored before the upload bounds existed (planted straight into the store)."""
    active = http.get("/v1/parameters/active").json()["id"]
    record = emulated.context.parameters.add(overflowing_set(), source="upload")
    refused = problem(http.post(f"/v1/parameters/{record.id}/activate"), 422)
    assert "cannot be activated" in refused["detail"]
    assert http.get("/v1/parameters/active").json()["id"] == active
    listed = http.get("/v1/parameters")
    assert listed.status_code == 200
    assert record.id in [p["id"] for p in listed.json()["parameter_sets"]]


def test_points_that_overflow_are_a_503_and_the_stream_lives_on(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    """Were a 500 on /v1/points/latest and a WebSocket dropped without a close frame."""
    model = emulated.context.link.model
    active_id, active = model.parameters
    model.set(999_999, overflowing_set())
    try:
        wait_until(lambda: http.get("/v1/points/latest").status_code == 503)
        assert "no finite point" in problem(http.get("/v1/points/latest"), 503)["detail"]
    finally:
        model.set(active_id, active)

    async def point_after_the_overflow() -> dict[str, Any]:
        async with websockets.connect(f"{emulated.ws_url}/v1/points/stream?rate_hz=0") as ws:
            model.set(999_999, overflowing_set())
            unencodable = emulated.context.streams.stats
            try:  # until the stream has met a point it cannot encode
                await asyncio.to_thread(
                    wait_until, lambda: unencodable()["unencodable_messages"], 30
                )
            finally:
                model.set(active_id, active)
                restored = time.time()
            while True:
                for message in stream_items(json.loads(await asyncio.wait_for(ws.recv(), 5))):
                    if message["type"] == "point" and message["host_time"] > restored:
                        return message

    assert asyncio.run(point_after_the_overflow())["parameter_set_id"] == active_id
    wait_until(lambda: emulated.context.streams.stats()["unencodable_messages"] > 0)
    assert http.get("/v1/points/latest").status_code == 200
