"""Error-model calibration over HTTP: an emulated arm whose encoders have 20" harmonics."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest
from api_helpers import problem
from test_api_calibration_procedure import capture_session, random_poses

from aacmm_daemon.kinematics import paper_truth
from aacmm_daemon.kinematics.error_scenarios import with_errors


@pytest.fixture(scope="module")
def emulator_options(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, ...]:
    truth = with_errors(paper_truth(), seed=13, harmonics_arcsec=20.0)
    path = Path(tmp_path_factory.mktemp("truth")) / "truth.json"
    path.write_text(json.dumps(truth.to_dict()), encoding="utf-8")
    return ("--truth", str(path))


def test_harmonics_are_identified_from_the_http_body(http: httpx.Client) -> None:
    fit, _ = capture_session(http, "fit", random_poses(1, 40))
    check, _ = capture_session(http, "check", random_poses(2, 15))
    rms = {}
    for model in ("dh", "dh+harmonics"):
        body = {"session_id": fit, "validation_session_id": check, "model": model}
        response = http.post("/v1/calibrations", json=body)
        assert response.status_code == 201, response.text
        report = response.json()
        assert report["model"] == model
        rms[model] = report["validation"]["after"]["distance"]["rms_mm"]
    assert rms["dh+harmonics"] < 0.001 < rms["dh"]
    identified = http.get(f"/v1/parameters/{report['parameter_set_id']}").json()["parameters"]
    assert len(identified["harmonics"]["joints"]) == 6
    for bad in ({"model": "harmonics"}, {"model": "dh+gravity"}, {"free": ["h9_c1"]}):
        problem(http.post("/v1/calibrations", json={"session_id": fit, **bad}), 422)
