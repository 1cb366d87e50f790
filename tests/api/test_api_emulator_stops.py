"""An emulated arm with joint stops (its truth's `joint_ranges_deg`), through the daemon: a pose
beyond them is a 422 and the arm stays put; what guidance suggests for an active set stating
the same ranges, and what a scenario plans, the arm takes."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from api_helpers import problem

from aacmm_daemon.kinematics import ParameterSet, paper_truth

STOPS = [[-180, 180], [-120, 60], [-180, 180], [-30, 150], [-180, 180], [-110, 110]]


@pytest.fixture(scope="module")
def emulator_options(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, ...]:
    truth = ParameterSet.from_dict({**paper_truth().to_dict(), "joint_ranges_deg": STOPS})
    path = Path(tmp_path_factory.mktemp("truth")) / "truth.json"
    path.write_text(json.dumps(truth.to_dict()), encoding="utf-8")
    return ("--truth", str(path))


@pytest.fixture
def stated(http: httpx.Client) -> Iterator[None]:
    """The arm's stops stated in the active parameter set, as a technician would state them."""
    active = http.get("/v1/parameters/active").json()
    uploaded = http.post("/v1/parameters", json={**active["parameters"], "joint_ranges_deg": STOPS})
    assert uploaded.status_code == 201, uploaded.text
    assert http.post(f"/v1/parameters/{uploaded.json()['id']}/activate").status_code == 200
    try:
        yield
    finally:
        http.post(f"/v1/parameters/{active['id']}/activate")


def within_stops(poses: np.ndarray) -> bool:
    low, high = np.array(STOPS, dtype=float).T
    return bool(np.all((poses >= low) & (poses <= high)))


def test_a_pose_beyond_the_stops_is_refused_and_the_arm_stays(http: httpx.Client) -> None:
    assert http.post("/v1/emulator/pose", json={"q_deg": [0, 50, 0, 90, 0, 0]}).status_code == 200
    refused = problem(http.post("/v1/emulator/pose", json={"q_deg": [0, 80, 0, -60, 0, 0]}), 422)
    assert "joint 2 at 80° (it turns from -120° to 60°)" in refused["detail"]
    assert "joint 4 at -60°" in refused["detail"]
    assert http.get("/v1/emulator/pose").json()["q_deg"] == [0, 50, 0, 90, 0, 0]


def test_the_arm_takes_every_pose_guidance_suggests_within_the_stated_stops(
    http: httpx.Client, stated: None
) -> None:
    session = http.post("/v1/sessions", json={"name": "guided within stops"}).json()["id"]
    found = http.get(f"/v1/sessions/{session}/guidance", params={"count": 25}).json()
    poses = np.array([s["q_deg"] for s in found["suggestions"]])
    assert len(poses) == 25 and within_stops(poses)
    for q in poses.tolist():
        moved = http.post("/v1/emulator/pose", json={"q_deg": q})
        assert moved.status_code == 200, moved.text


def test_a_scenario_plans_articulations_within_the_stops(http: httpx.Client) -> None:
    body = {"kind": "cone", "position_mm": [600.0, 200.0, 150.0], "count": 10, "seed": 2}
    plan = http.post("/v1/emulator/scenario", json=body)
    assert plan.status_code == 200, plan.text
    poses = np.array([p["q_deg"] for p in plan.json()["poses"]])
    assert len(poses) == 10 and within_stops(poses)
    for q in poses.tolist():
        assert http.post("/v1/emulator/pose", json={"q_deg": q}).status_code == 200


def test_guidance_unaware_of_the_stops_suggests_poses_the_arm_refuses(http: httpx.Client) -> None:
    """Without the ranges stated, guidance covers every joint's full turn; the arm's refusal
    says what to state."""
    session = http.post("/v1/sessions", json={"name": "guided, stops unknown"}).json()["id"]
    found = http.get(f"/v1/sessions/{session}/guidance", params={"count": 25}).json()
    answers = [
        http.post("/v1/emulator/pose", json={"q_deg": s["q_deg"]}) for s in found["suggestions"]
    ]
    refused = [r for r in answers if r.status_code != 200]
    assert refused and "joint_ranges_deg" in problem(refused[0], 422)["detail"]
