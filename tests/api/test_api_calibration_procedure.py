"""The paper's procedure over HTTP: capture, calibrate, activate, measure; refusal; rollback."""

from __future__ import annotations

import gc
from collections.abc import Sequence

import httpx
import numpy as np
import pytest
from api_helpers import POSE_TOLERANCE_DEG, angle_error, distance, move_to, truth
from threadpoolctl import ThreadpoolController

from aacmm_daemon.services.calibration import cycles_deferred, one_blas_thread

CALIBRATION_POSES = 50
VALIDATION_POSES = 20


def random_poses(seed: int, count: int) -> np.ndarray:
    """Joint angles away from the +-180 degree wrap, where counts and angles are unambiguous."""
    return np.random.default_rng(seed).uniform(-150.0, 150.0, size=(count, 6))


def capture_session(
    http: httpx.Client, name: str, poses: np.ndarray, reference_noise_mm: float = 0.0
) -> tuple[int, list[float]]:
    """A session of reference points; returns its id and each point's error vs its reference."""
    session = http.post("/v1/sessions", json={"name": name, "kind": "reference"})
    assert session.status_code == 201, session.text
    session_id = session.json()["id"]
    noise = np.random.default_rng(99).normal(0.0, reference_noise_mm, size=(len(poses), 3))
    errors = []
    for q, offset in zip(poses.tolist(), noise.tolist(), strict=True):
        move_to(http, q)
        reference = [t + o for t, o in zip(truth(http), offset, strict=True)]
        response = http.post(f"/v1/sessions/{session_id}/points", json={"reference_mm": reference})
        assert response.status_code == 201, response.text
        point = response.json()
        assert point["reference_mm"] == reference
        assert point["source"] == "manual" and point["session_id"] == session_id
        assert angle_error(point["q_deg"], q) < POSE_TOLERANCE_DEG
        errors.append(distance([point["x_mm"], point["y_mm"], point["z_mm"]], reference))
    return session_id, errors


def measurement_errors(http: httpx.Client, poses: np.ndarray, parameter_set_id: int) -> list[float]:
    """Error vs truth of fresh live points computed with the given (active) set."""
    errors = []
    for q in poses.tolist():
        point = move_to(http, q, parameter_set_id=parameter_set_id)
        errors.append(distance([point["x_mm"], point["y_mm"], point["z_mm"]], truth(http)))
    return errors


def calibrate(http: httpx.Client, session_id: int, validation_id: int) -> dict[str, object]:
    response = http.post(
        "/v1/calibrations", json={"session_id": session_id, "validation_session_id": validation_id}
    )
    assert response.status_code == 201, response.text
    return response.json()


def active_id(http: httpx.Client) -> int:
    return http.get("/v1/parameters/active").json()["id"]


def assert_all_below(errors: Sequence[float], bound: float) -> None:
    assert max(errors) < bound, f"max error {max(errors):.6f} mm"


def test_capture_calibrate_activate_refuse_and_roll_back(http: httpx.Client) -> None:
    nominal_id = active_id(http)
    session_id, before = capture_session(
        http, "reference points", random_poses(1, CALIBRATION_POSES)
    )
    validation_id, validation_before = capture_session(
        http, "validation points", random_poses(2, VALIDATION_POSES)
    )
    assert max(before) > 1.0 and max(validation_before) > 1.0

    report = calibrate(http, session_id, validation_id)
    assert gc.isenabled(), "the daemon (in this process) collects cycles again after a POST"
    assert report["session_id"] == session_id
    assert report["validation_session_id"] == validation_id
    assert report["nominal_parameter_set_id"] == nominal_id
    assert report["validation"]["after"]["distance"]["rms_mm"] < 0.002
    assert http.get(f"/v1/calibrations/{report['id']}").json() == report
    assert active_id(http) == nominal_id  # a calibration alone changes nothing

    activated = http.post(f"/v1/calibrations/{report['id']}/activate")
    assert activated.status_code == 200, activated.text
    good_id = report["parameter_set_id"]
    assert activated.json()["id"] == good_id and active_id(http) == good_id
    fresh = random_poses(3, 10)
    assert_all_below(measurement_errors(http, fresh, good_id), 0.002)

    noisy_id, _ = capture_session(http, "noisy references", random_poses(4, 30), 0.3)
    worse = calibrate(http, noisy_id, validation_id)
    refused = http.post(f"/v1/calibrations/{worse['id']}/activate")
    assert refused.status_code == 409, refused.text
    problem = refused.json()
    assert refused.headers["content-type"] == "application/problem+json"
    assert problem["candidate_rms_mm"] > problem["active_rms_mm"]
    assert active_id(http) == good_id

    forced = http.post(f"/v1/calibrations/{worse['id']}/activate", params={"force": "true"})
    assert forced.status_code == 200, forced.text
    assert max(measurement_errors(http, fresh[:3], worse["parameter_set_id"])) > 0.01

    rolled_back = http.post(f"/v1/parameters/{good_id}/activate")
    assert rolled_back.status_code == 200, rolled_back.text
    assert_all_below(measurement_errors(http, fresh, good_id), 0.002)

    history = http.get("/v1/parameters").json()
    assert history["active_id"] == good_id
    assert [s["id"] for s in history["parameter_sets"] if s["active"]] == [good_id]
    by_id = {s["id"]: s for s in history["parameter_sets"]}
    assert by_id[nominal_id]["source"] == "nominal"
    assert by_id[good_id]["source"] == "calibration"
    assert by_id[good_id]["calibration_id"] == report["id"]


def test_bad_calibration_input_is_a_422_with_the_reason(http: httpx.Client) -> None:
    no_references = http.post("/v1/sessions", json={"name": "no references"}).json()["id"]
    move_to(http, [10, 20, 30, 40, 50, 60])
    assert http.post(f"/v1/sessions/{no_references}/points").status_code == 201
    response = http.post("/v1/calibrations", json={"session_id": no_references})
    assert response.status_code == 422
    assert "reference" in response.json()["detail"]

    few, _ = capture_session(http, "too few", random_poses(5, 3))
    response = http.post("/v1/calibrations", json={"session_id": few})
    assert response.status_code == 422
    assert "poses" in response.json()["detail"]

    same_pose = np.tile(random_poses(6, 1), (12, 1))
    degenerate, _ = capture_session(http, "one pose only", same_pose)
    response = http.post("/v1/calibrations", json={"session_id": degenerate})
    assert response.status_code == 422, response.text
    assert response.json()["type"].endswith("calibration-input")

    for body in (
        {"session_id": few, "free": ["a1", "not_a_parameter"]},
        {"session_id": "1"},
        {"session_id": few, "validation_session_id": 0},
    ):
        assert http.post("/v1/calibrations", json=body).status_code == 422
    missing = http.post("/v1/calibrations", json={"session_id": 10**9})
    assert missing.status_code == 404


def test_cycle_collection_is_deferred_and_restored_as_found() -> None:
    assert gc.isenabled()
    with cycles_deferred():
        assert not gc.isenabled()
        with cycles_deferred():
            assert not gc.isenabled()
        assert not gc.isenabled(), "an inner window leaves the outer one deferred"
    assert gc.isenabled()
    gc.disable()
    try:
        with cycles_deferred():
            pass
        assert not gc.isenabled(), "collection disabled by someone else stays disabled"
    finally:
        gc.enable()


def test_one_blas_thread_puts_the_thread_counts_back_as_found() -> None:
    """Inside, each library was asked for one thread (whether OpenBLAS honours that in a
    thread that ran BLAS work with more depends on its version: the same for threadpoolctl's
    own limit); after, even on an error, the counts are the ones found."""
    libraries = ThreadpoolController().lib_controllers
    before = [library.num_threads for library in libraries]
    with pytest.raises(RuntimeError, match="inside"), one_blas_thread():
        assert all(library.num_threads <= max(before) for library in libraries)
        raise RuntimeError("inside")
    assert [library.num_threads for library in libraries] == before
