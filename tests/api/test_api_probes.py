"""The probe library over HTTP: add, update, activate; live points follow the active probe."""

from __future__ import annotations

import httpx
import numpy as np
from api_helpers import move_to
from artefact_helpers import active_id

from aacmm_daemon.kinematics import ParameterSet, probe_points

POSE = [15.0, -30.0, 40.0, 25.0, -50.0, 70.0]


def save(http: httpx.Client, name: str, offset: list[float], ball: float) -> httpx.Response:
    return http.post(
        "/v1/probes", json={"name": name, "offset_mm": offset, "ball_diameter_mm": ball}
    )


def expected_point(http: httpx.Client, parameter_set_id: int) -> np.ndarray:
    document = http.get(f"/v1/parameters/{parameter_set_id}").json()["parameters"]
    return probe_points(ParameterSet.from_dict(document), np.array([POSE]))[0]


def test_probe_library_and_activation(http: httpx.Client) -> None:
    assert http.get("/v1/probes").json() == {"active": None, "probes": [], "next": None}
    created = save(http, "long", [0.0, 0.0, 150.0], 6.0)
    assert created.status_code == 201, created.text
    assert created.json()["created"] and created.json()["parameter_set"] is None
    assert save(http, "ball-3", [1.0, 0.0, 98.0], 3.0).status_code == 201
    updated = save(http, "ball-3", [0.0, 0.0, 98.0], 3.0)
    assert updated.status_code == 200 and not updated.json()["created"]
    listed = http.get("/v1/probes").json()
    assert [p["name"] for p in listed["probes"]] == ["ball-3", "long"] and listed["active"] is None

    before_id = active_id(http)
    activated = http.post("/v1/probes/long/activate")
    assert activated.status_code == 200, activated.text
    record = activated.json()["parameter_set"]
    assert record["active"] and record["source"] == "probe" and record["id"] != before_id
    assert record["parameters"]["probe_mm"] == [0.0, 0.0, 150.0]
    before = http.get(f"/v1/parameters/{before_id}").json()["parameters"]
    assert record["parameters"]["joints"] == before["joints"]
    assert active_id(http) == record["id"]
    assert http.get("/v1/probes").json()["active"] == "long"
    point = move_to(http, POSE, parameter_set_id=record["id"])
    measured = [point["x_mm"], point["y_mm"], point["z_mm"]]
    assert np.allclose(measured, expected_point(http, record["id"]), atol=1e-3)

    again = http.post("/v1/probes/long/activate").json()["parameter_set"]
    assert again["id"] == record["id"], "re-activating the same probe makes no new version"
    moved = save(http, "long", [0.0, 0.5, 150.0], 6.0).json()
    assert moved["probe"]["active"] and moved["parameter_set"]["active"]
    assert moved["parameter_set"]["parameters"]["probe_mm"] == [0.0, 0.5, 150.0]
    assert active_id(http) == moved["parameter_set"]["id"]

    sphere = http.post(
        "/v1/sessions",
        json={"name": "s", "kind": "sphere", "artefact": {"id": "S", "diameter_mm": 20.0}},
    )
    assert sphere.json()["artefact"]["ball_diameter_mm"] == 6.0
    assert sphere.json()["artefact"]["center_radius_mm"] == 13.0

    history = [s["id"] for s in http.get("/v1/parameters").json()["parameter_sets"]]
    assert history[-2:] == [record["id"], moved["parameter_set"]["id"]]
    assert http.post(f"/v1/parameters/{before_id}/activate").status_code == 200


def test_bad_probe_requests(http: httpx.Client) -> None:
    for body in (
        {"name": "p", "offset_mm": [0, 0], "ball_diameter_mm": 1},
        {"name": "p", "offset_mm": [0, 0, 1], "ball_diameter_mm": -1},
        {"name": "", "offset_mm": [0, 0, 1], "ball_diameter_mm": 1},
        {"name": "a/b", "offset_mm": [0, 0, 1], "ball_diameter_mm": 1},
        {"name": "p", "offset_mm": [0, 0, 1]},
    ):
        response = http.post("/v1/probes", json=body)
        assert response.status_code == 422, (body, response.text)
    nan = '{"name": "p", "offset_mm": [0, NaN, 1], "ball_diameter_mm": 1}'
    response = http.post("/v1/probes", content=nan, headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert http.post("/v1/probes/nothing/activate").status_code == 404
    missing = http.post("/v1/probes/nothing/calibrate", json={"session_id": 1})
    assert missing.status_code == 404
    assert http.post("/v1/probes/nothing/calibrate", json={}).status_code == 422
