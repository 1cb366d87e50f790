"""Session exports that inspection tools import: measured CSV, observations, joints (what
`aacmm-daemon verify` reads), ASC and PLY; every point carries the probe direction."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from api_helpers import move_to, wait_for_point

from aacmm_daemon.kinematics import ParameterSet, probe_poses
from aacmm_daemon.observations_io import read_joints

POSES = [[10, 20, 30, 40, 50, 60], [-40, 15, 70, -20, 5, 90], [120, -60, 10, 35, -80, 0]]


@pytest.fixture(scope="module")
def session(emulated: Any) -> tuple[int, list[dict[str, Any]]]:
    with emulated.client() as http:
        session_id = http.post("/v1/sessions", json={"name": "exports"}).json()["id"]
        points = []
        for q in POSES:
            move_to(http, q)
            response = http.post(f"/v1/sessions/{session_id}/points", json={})
            assert response.status_code == 201
            points.append(response.json())
        return session_id, points


def export(http: httpx.Client, session_id: int, kind: str) -> httpx.Response:
    response = http.get(f"/v1/sessions/{session_id}/points", params={"format": kind})
    assert response.status_code == 200, response.text
    return response


def test_points_carry_the_probe_direction_of_their_pose(
    http: httpx.Client, session: tuple[int, list[dict[str, Any]]]
) -> None:
    _, points = session
    active = http.get("/v1/parameters/active").json()
    parameters = ParameterSet.from_dict(active["parameters"])
    q = np.array([p["q_deg"] for p in points])
    pose = probe_poses(parameters, q)
    shank = -pose[:, :3, 2]  # frame 6's z axis reversed: from the tip towards the arm
    assert np.allclose([p["ijk"] for p in points], shank, atol=1e-9)
    latest = http.get("/v1/points/latest").json()
    assert np.linalg.norm(latest["ijk"]) == pytest.approx(1.0)


def test_measured_csv(http: httpx.Client, session: tuple[int, list[dict[str, Any]]]) -> None:
    session_id, points = session
    response = export(http, session_id, "csv")
    assert response.headers["content-type"].startswith("text/csv")
    lines = response.text.splitlines()
    assert lines[0] == "x_mm,y_mm,z_mm,i,j,k,q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg"
    rows = np.loadtxt(io.StringIO(response.text), delimiter=",", skiprows=1)
    expected = [[p["x_mm"], p["y_mm"], p["z_mm"], *p["ijk"], *p["q_deg"]] for p in points]
    assert rows.tolist() == expected


def test_joints_file_is_what_verify_reads(
    http: httpx.Client, session: tuple[int, list[dict[str, Any]]], tmp_path: Path
) -> None:
    session_id, points = session
    path = tmp_path / "joints.csv"
    path.write_text(export(http, session_id, "joints").text)
    assert read_joints(path).tolist() == [p["q_deg"] for p in points]


def test_asc_and_ply(http: httpx.Client, session: tuple[int, list[dict[str, Any]]]) -> None:
    session_id, points = session
    rows = np.loadtxt(io.StringIO(export(http, session_id, "asc").text))
    expected = [[p["x_mm"], p["y_mm"], p["z_mm"], *p["ijk"]] for p in points]
    assert rows.shape == (3, 6) and np.allclose(rows, expected, atol=1e-6)
    header, body = export(http, session_id, "ply").text.split("end_header\n")
    assert "property double nx\nproperty double ny\nproperty double nz" in header
    vertices = [[float(v) for v in line.split()] for line in body.splitlines()]
    assert [v[3] for v in vertices] == [p["id"] for p in points]
    assert [v[4:] for v in vertices] == [p["ijk"] for p in points]


def test_observations_and_an_unknown_format(
    http: httpx.Client, session: tuple[int, list[dict[str, Any]]]
) -> None:
    session_id, _ = session
    text = export(http, session_id, "observations").text
    assert text == "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,x_mm,y_mm,z_mm\n"  # no references
    response = http.get(f"/v1/sessions/{session_id}/points", params={"format": "xyz"})
    assert response.status_code == 422


def test_points_stored_without_a_direction_get_the_one_of_their_set() -> None:
    from aacmm_daemon.services.exports import with_directions
    from aacmm_daemon.store import StoredPoint

    parameters = ParameterSet.nominal()
    q = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0)
    old = StoredPoint(
        source="manual", seq=0, counts=(0,) * 6, q_deg=q, device_time_us=0, host_time=0.0,
        x_mm=0.0, y_mm=0.0, z_mm=0.0, parameter_set_id=7, id=1, session_id=1, created=0.0,
    )  # fmt: skip
    [filled] = with_directions([old], {7: parameters}.__getitem__)
    assert np.allclose(filled.ijk, -probe_poses(parameters, [q])[0, :3, 2], atol=1e-12)


def test_a_probe_axis_from_the_library_turns_ijk(http: httpx.Client) -> None:
    """A stylus along frame 6's x axis: ijk is minus frame 6's x axis in the base frame."""
    body = {"name": "side", "offset_mm": [40.0, 0.0, 60.0], "ball_diameter_mm": 3.0}
    response = http.post("/v1/probes", json={**body, "axis": [2.0, 0.0, 0.0]})
    assert response.status_code == 201, response.text
    assert response.json()["probe"]["axis"] == [1.0, 0.0, 0.0]
    activated = http.post("/v1/probes/side/activate").json()["parameter_set"]
    move_to(http, POSES[1])
    latest = wait_for_point(http, POSES[1], parameter_set_id=activated["id"])
    parameters = ParameterSet.from_dict(activated["parameters"])
    expected = -probe_poses(parameters, [latest["q_deg"]])[0, :3, 0]
    assert np.allclose(latest["ijk"], expected, atol=1e-9)
    bad = http.post("/v1/probes", json={**body, "axis": [0.0, 0.0, 0.0]})
    assert bad.status_code == 422
