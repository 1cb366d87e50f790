"""Pose guidance: suggestions lower the predicted error and fix a narrow pose set."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aacmm_daemon.cli import main
from aacmm_daemon.kinematics import (
    CalibrationError,
    ParameterSet,
    identify,
    paper_truth,
    probe_points,
)
from aacmm_daemon.kinematics.guidance import suggest_poses

NOMINAL = ParameterSet.nominal()


def test_suggestions_lower_the_predicted_error_in_order_and_stay_reachable() -> None:
    rng = np.random.default_rng(1)
    q = 180.0 - rng.uniform(0.0, 360.0, (12, 6))
    found = suggest_poses(NOMINAL, q, count=8)
    errors = [e["rms"] for _, e in found.suggestions]
    assert found.predicted_now is not None and errors[0] < found.predicted_now["rms"]
    assert errors == sorted(errors, reverse=True)
    poses = np.array([p for p, _ in found.suggestions])
    assert (probe_points(NOMINAL, poses)[:, 2] >= 0.0).all()
    assert np.abs(poses).max() <= 180.0
    assert found.to_dict()["suggestions"][0]["q_deg"] == poses[0].tolist()


def test_guided_poses_cure_a_held_joint_2() -> None:
    rng = np.random.default_rng(2)
    truth = paper_truth()
    q = 180.0 - rng.uniform(0.0, 360.0, (40, 6))
    q[:, 1] = 30.0 + rng.uniform(-1.0, 1.0, 40)
    guided = np.array([p for p, _ in suggest_poses(NOMINAL, q, count=10).suggestions])
    assert np.ptp(guided[:, 1]) > 90.0
    both = np.vstack([q, guided])
    reference = probe_points(truth, both) + rng.normal(0.0, 0.005, (len(both), 3))
    weak = identify(NOMINAL, q, reference[:40])
    cured = identify(NOMINAL, both, reference)
    assert "weak_identifiability" in [w["code"] for w in weak.warnings]
    assert "weak_identifiability" not in [w["code"] for w in cured.warnings]
    before = weak.to_dict()["predicted_error_mm"]["rms"]
    after = cured.to_dict()["predicted_error_mm"]["rms"]
    assert after < before / 10


def test_bad_requests_are_refused() -> None:
    with pytest.raises(CalibrationError, match="count"):
        suggest_poses(NOMINAL, None, count=0)
    with pytest.raises(CalibrationError, match="uncertainty"):
        suggest_poses(NOMINAL, None, uncertainty_mm=-1.0)


def test_guide_cli_writes_the_poses(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    nominal = tmp_path / "nominal.json"
    nominal.write_text(json.dumps(NOMINAL.to_dict()))
    out = tmp_path / "next.csv"
    code = main(["guide", "--parameters", str(nominal), "--count", "4", "--out", str(out)])
    printed = json.loads(capsys.readouterr().out)
    assert code == 0 and printed["poses"] == 0 and len(printed["suggestions"]) == 4
    lines = out.read_text().splitlines()
    assert lines[0] == "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg" and len(lines) == 5
    assert main(["guide", "--parameters", str(tmp_path / "none.json")]) == 2
