"""The live point tells when it is stale, and a capture takes a frame from after the request."""

from __future__ import annotations

import httpx
from api_helpers import RunningDaemon, angle_error, move_to, problem, wait_until

POSES = [[10.0 * k, -5.0 * k, 3.0 * k, 20.0 - k, 2.0 * k, -k] for k in range(20)]


def test_the_latest_point_is_fresh_while_the_arm_streams(http: httpx.Client) -> None:
    move_to(http, POSES[1])
    latest = http.get("/v1/points/latest").json()
    assert latest["stale"] is False and 0 <= latest["age_ms"] < 60_000


def test_a_capture_right_after_a_move_records_the_new_pose(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    """Each capture is asked for the moment the move is acknowledged, without waiting for the
    new pose to show on points/latest: the stored pose is the new one, every time."""
    session = http.post("/v1/sessions", json={"name": "capture now"}).json()["id"]
    for pose in POSES:
        assert http.post("/v1/emulator/pose", json={"q_deg": pose}).status_code == 200
        captured = http.post(f"/v1/sessions/{session}/points")
        assert captured.status_code == 201, captured.text
        assert angle_error(captured.json()["q_deg"], pose) < 1e-4, (pose, captured.json())


def test_an_arm_that_stops_streaming_makes_the_point_stale_and_capture_refused(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    arm = emulated.context.emulator
    session = http.post("/v1/sessions", json={"name": "stale"}).json()["id"]
    arm.set_error_code(9)  # a fault: the arm stops sampling, the link stays up (IDLE)
    try:
        wait_until(lambda: http.get("/v1/points/latest").json()["stale"], 30.0)
        latest = http.get("/v1/points/latest").json()
        assert latest["stale"] is True and latest["age_ms"] >= 0
        refused = problem(http.post(f"/v1/sessions/{session}/points"), 503)
        assert "not connected and streaming" in refused["detail"]
    finally:
        arm.set_error_code(0)
    assert emulated.context.link.wait_connected(30.0)
    wait_until(lambda: not http.get("/v1/points/latest").json()["stale"], 30.0)
    assert http.post(f"/v1/sessions/{session}/points").status_code == 201
