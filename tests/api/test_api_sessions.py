"""Sessions and points: capture, annotate, delete, export (JSON, CSV, PLY), recompute; metrics."""

from __future__ import annotations

import io
from typing import Any

import httpx
import numpy as np
import pytest
from api_helpers import move_to, truth

from aacmm_daemon.kinematics import ParameterSet, paper_truth, probe_points

LIVE_FIELDS = {"x_mm", "y_mm", "z_mm", "q_deg", "seq", "device_time_us", "parameter_set_id"}
"""The fields docs/interfaces.md fixes for GET /v1/points/latest (a captured point adds more)."""
POSES = [[10, 20, 30, 40, 50, 60], [-40, 15, 70, -20, 5, 90], [120, -60, 10, 35, -80, 0]]


@pytest.fixture
def captured(http: httpx.Client) -> tuple[int, list[dict[str, Any]]]:
    """Three manual points: the first and last with a reference, the middle one without."""
    artefact = {"id": "S1", "diameter_mm": 25.4, "ball_diameter_mm": 6.0}
    session = http.post(
        "/v1/sessions", json={"name": "export", "kind": "sphere", "artefact": artefact}
    ).json()
    assert session["kind"] == "sphere"
    assert session["artefact"] == {**artefact, "center_radius_mm": 15.7}
    points = []
    for i, q in enumerate(POSES):
        move_to(http, q)
        body = {"note": f"pose {i}"} | ({} if i == 1 else {"reference_mm": truth(http)})
        response = http.post(f"/v1/sessions/{session['id']}/points", json=body)
        assert response.status_code == 201
        points.append(response.json())
    return session["id"], points


def test_captured_points_carry_everything(
    http: httpx.Client, captured: tuple[int, list[dict[str, Any]]]
) -> None:
    session_id, points = captured
    listed = http.get(f"/v1/sessions/{session_id}/points").json()["points"]
    assert listed == points
    first = points[0]
    assert set(first) >= {*LIVE_FIELDS, "id", "counts", "host_time", "source", "event_id", "note"}
    assert "reference_mm" in first
    assert points[1]["reference_mm"] is None and first["note"] == "pose 0"
    counts_deg = np.array(first["counts"]) / 2**24 * 360.0
    wrapped = (counts_deg + 180.0) % 360.0 - 180.0
    assert np.allclose(wrapped, first["q_deg"], atol=1e-9)
    assert http.get(f"/v1/sessions/{session_id}").json()["point_count"] == 3
    sessions = http.get("/v1/sessions").json()["sessions"]
    assert session_id in [s["id"] for s in sessions]


def test_observations_is_the_calibration_file_of_referenced_points(
    http: httpx.Client, captured: tuple[int, list[dict[str, Any]]]
) -> None:
    session_id, points = captured
    response = http.get(f"/v1/sessions/{session_id}/points", params={"format": "observations"})
    assert response.headers["content-type"].startswith("text/csv")
    lines = response.text.splitlines()
    assert lines[0] == "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,x_mm,y_mm,z_mm"
    rows = np.loadtxt(io.StringIO(response.text), delimiter=",", skiprows=1)
    expected = [p["q_deg"] + p["reference_mm"] for p in points if p["reference_mm"]]
    assert rows.tolist() == expected


def test_ply_holds_every_measured_point(
    http: httpx.Client, captured: tuple[int, list[dict[str, Any]]]
) -> None:
    session_id, points = captured
    text = http.get(f"/v1/sessions/{session_id}/points", params={"format": "ply"}).text
    header, body = text.split("end_header\n")
    assert header.startswith("ply\nformat ascii 1.0\n")
    assert "element vertex 3" in header
    rows = [line.split() for line in body.splitlines()]
    assert [int(r[3]) for r in rows] == [p["id"] for p in points]
    assert [[float(v) for v in r[:3]] for r in rows] == [
        [p["x_mm"], p["y_mm"], p["z_mm"]] for p in points
    ]


def test_recompute_with_another_parameter_set(
    http: httpx.Client, captured: tuple[int, list[dict[str, Any]]]
) -> None:
    session_id, points = captured
    uploaded = http.post("/v1/parameters", json=paper_truth().to_dict()).json()
    recomputed = http.get(
        f"/v1/sessions/{session_id}/points", params={"parameters": uploaded["id"]}
    ).json()["points"]
    q = np.array([p["q_deg"] for p in points])
    expected = probe_points(ParameterSet.from_dict(uploaded["parameters"]), q)
    measured = np.array([[p["x_mm"], p["y_mm"], p["z_mm"]] for p in recomputed])
    assert np.allclose(measured, expected, atol=1e-9)
    assert {p["parameter_set_id"] for p in recomputed} == {uploaded["id"]}
    referenced = [(m, p["reference_mm"]) for m, p in zip(measured, points, strict=True)]
    assert all(np.linalg.norm(m - r) < 0.001 for m, r in referenced if r)  # truth geometry


def test_annotate_and_delete(
    http: httpx.Client, captured: tuple[int, list[dict[str, Any]]]
) -> None:
    session_id, points = captured
    path = f"/v1/sessions/{session_id}/points/{points[1]['id']}"
    assert http.patch(path, json={"note": "mis-trigger"}).json()["note"] == "mis-trigger"
    assert http.get(path).json()["note"] == "mis-trigger"
    assert http.patch(path, json={"note": None}).json()["note"] is None
    assert http.delete(path).status_code == 204
    assert http.get(path).status_code == 404
    assert http.delete(path).status_code == 404
    remaining = http.get(f"/v1/sessions/{session_id}/points").json()["points"]
    assert [p["id"] for p in remaining] == [points[0]["id"], points[2]["id"]]


def test_device_metrics_and_health(http: httpx.Client) -> None:
    move_to(http, POSES[0])
    device = http.get("/v1/device").json()
    for field in (
        "connected",
        "firmware",
        "protocol_version",
        "frames_received",
        "crc_errors",
        "sequence_gaps",
        "reconnects",
        "frame_rate_hz",
    ):
        assert field in device
    assert device["connected"] and device["mode"] == "emulator"
    assert device["frames_received"] > 0
    metrics = http.get("/metrics")
    assert metrics.headers["content-type"].startswith("text/plain")
    for name in (
        "aacmm_link_frames_received_total",
        "aacmm_link_crc_errors_total",
        "aacmm_pipeline_points_published_total",
        "aacmm_store_commits_total",
        "aacmm_stream_clients",
        'aacmm_link_state{state="streaming"} 1.0',
        'aacmm_link_info{firmware="',
        "aacmm_store_last_commit_seconds",
    ):
        assert name in metrics.text
    health = http.get("/healthz").json()
    assert health["status"] == "ok" and health["connected"] and health["reader_alive"]
    latest = http.get("/v1/points/latest").json()
    assert set(latest) >= LIVE_FIELDS
