"""A calibration over HTTP that can be trusted: a blunder flagged with its ids, then deleted."""

from __future__ import annotations

import httpx
import numpy as np
from api_helpers import move_to, problem, truth

from aacmm_daemon.api.models.calibrations import CalibrationReport

POSES = 30
BLUNDER = 11


def test_a_blunder_is_flagged_with_its_session_and_point_ids_and_deleting_it_clears_it(
    http: httpx.Client,
) -> None:
    session = http.post(
        "/v1/sessions",
        json={
            "name": "tracker",
            "kind": "reference",
            "artefact": {"id": "tracker-1", "certificate": "CERT-42", "temperature_c": 20.5},
        },
    ).json()["id"]
    rng = np.random.default_rng(12)
    poses = rng.uniform(-150.0, 150.0, size=(POSES, 6))
    noise = rng.normal(0.0, 0.002, size=(POSES, 3))
    point_ids = []
    for k, (q, offset) in enumerate(zip(poses.tolist(), noise, strict=True)):
        move_to(http, q)
        reference = np.array(truth(http)) + offset + (k == BLUNDER) * np.array([1.0, 0.0, 0.0])
        response = http.post(
            f"/v1/sessions/{session}/points", json={"reference_mm": reference.tolist()}
        )
        assert response.status_code == 201, response.text
        point_ids.append(response.json()["id"])

    body = {"session_id": session, "reference_uncertainty_mm": 0.002, "operator": "A. Tech"}
    report = http.post("/v1/calibrations", json=body)
    assert report.status_code == 201, report.text
    found = report.json()
    flagged = [p for p in found["points"] if p["outlier"]]
    assert [(p["session_id"], p["point_id"]) for p in flagged] == [(session, point_ids[BLUNDER])]
    assert flagged[0]["weight"] == 0.0 and abs(flagged[0]["residual_mm"][0] + 1.0) < 0.05
    assert [p["point_id"] for p in found["points"]] == point_ids
    warning = next(w for w in found["warnings"] if w["code"] == "outliers")
    assert warning["point_ids"] == [point_ids[BLUNDER]]
    assert len(found["covariance"]["matrix_mm_deg"]) == len(found["covariance"]["parameters"])
    assert 0.0 < found["predicted_error_mm"]["rms"] <= found["predicted_error_mm"]["max"]
    trace = found["traceability"]
    assert trace["operator"] == "A. Tech" and trace["certificates"] == ["CERT-42"]
    assert trace["temperature_c"] == {"min": 20.5, "max": 20.5}
    assert trace["parameter_sets"]["identified"] == found["parameter_set_id"]
    stored = http.get(f"/v1/calibrations/{found['id']}").json()
    assert stored["points"] == found["points"]
    # Written without the response model's per-point pass, the body is still exactly its form.
    assert CalibrationReport.model_validate(found).model_dump(mode="json") == found == stored

    plain = http.post("/v1/calibrations", json={**body, "robust": "off"}).json()
    assert all(p["weight"] == 1.0 for p in plain["points"])
    assert plain["robust"]["applied"] is False
    problem(http.post("/v1/calibrations", json={**body, "robust": "maybe"}), 422)

    deleted = http.delete(f"/v1/sessions/{session}/points/{point_ids[BLUNDER]}")
    assert deleted.status_code in (200, 204)
    again = http.post("/v1/calibrations", json=body).json()
    assert not any(p["outlier"] for p in again["points"])
    assert "outliers" not in [w["code"] for w in again["warnings"]]
    assert again["robust"]["applied"] is False


def test_guidance_suggests_poses_that_lower_the_predicted_error(http: httpx.Client) -> None:
    session = http.post("/v1/sessions", json={"name": "few", "kind": "reference"}).json()["id"]
    empty = http.get(f"/v1/sessions/{session}/guidance", params={"count": 3})
    assert empty.status_code == 200, empty.text
    assert empty.json()["poses"] == 0 and empty.json()["predicted_error_mm"] is None
    rng = np.random.default_rng(3)
    for q in rng.uniform(-150.0, 150.0, size=(12, 6)).tolist():
        move_to(http, q)
        response = http.post(f"/v1/sessions/{session}/points", json={"reference_mm": truth(http)})
        assert response.status_code == 201
    found = http.get(f"/v1/sessions/{session}/guidance", params={"count": 5}).json()
    assert found["poses"] == 12 and len(found["suggestions"]) == 5
    errors = [s["predicted_error_mm"]["rms"] for s in found["suggestions"]]
    assert errors == sorted(errors, reverse=True) and errors[0] < found["predicted_error_mm"]["rms"]
    assert all(len(s["q_deg"]) == 6 for s in found["suggestions"])
    problem(http.get("/v1/sessions/999999/guidance"), 404)
    problem(http.get(f"/v1/sessions/{session}/guidance", params={"count": 0}), 422)


def test_the_arms_encoder_quantization_on_exact_references_is_not_an_outlier(
    http: httpx.Client,
) -> None:
    """The emulator's references are exact, so the residuals are its 24-bit encoders' steps;
    the calibration allows for them with the connected arm's resolution by default."""
    session = http.post("/v1/sessions", json={"name": "exact", "kind": "reference"}).json()["id"]
    for q in np.random.default_rng(8).uniform(-150.0, 150.0, size=(50, 6)).tolist():
        move_to(http, q)
        response = http.post(f"/v1/sessions/{session}/points", json={"reference_mm": truth(http)})
        assert response.status_code == 201, response.text
    found = http.post("/v1/calibrations", json={"session_id": session, "robust": "off"}).json()
    assert found["robust"]["joint_resolution_deg"] == [360.0 / 2**24] * 6
    assert found["robust"]["outliers"] == 0, found["points"]
    assert "outliers" not in [w["code"] for w in found["warnings"]]
    body = {"session_id": session, "joint_resolution_deg": 0}
    assert http.post("/v1/calibrations", json=body).json()["robust"]["joint_resolution_deg"] is None
    for bad in ([0.001] * 5, -0.001, 361.0, "fine"):
        problem(http.post("/v1/calibrations", json={**body, "joint_resolution_deg": bad}), 422)


def test_guidance_keeps_to_the_active_arms_joint_ranges(http: httpx.Client) -> None:
    active = http.get("/v1/parameters/active").json()
    hinges = [[-180, 180], [-120, 120], [-180, 180], [-150, 150], [-180, 180], [-110, 110]]
    bad = {**active["parameters"], "joint_ranges_deg": hinges[:5]}
    problem(http.post("/v1/parameters", json=bad), 422)
    uploaded = http.post("/v1/parameters", json={**bad, "joint_ranges_deg": hinges})
    assert uploaded.status_code == 201, uploaded.text
    try:
        assert http.post(f"/v1/parameters/{uploaded.json()['id']}/activate").status_code == 200
        session = http.post("/v1/sessions", json={"name": "ranges"}).json()["id"]
        found = http.get(f"/v1/sessions/{session}/guidance", params={"count": 20}).json()
        assert found["workspace"]["joint_ranges_deg"] == hinges
        low, high = np.array(hinges, dtype=float).T
        poses = np.array([s["q_deg"] for s in found["suggestions"]])
        assert np.all((poses >= low) & (poses <= high))
    finally:
        http.post(f"/v1/parameters/{active['id']}/activate")
