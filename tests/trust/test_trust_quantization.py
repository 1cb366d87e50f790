"""Encoder quantization is not an outlier: exact references, quantized joint angles."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from aacmm_daemon.cli import calibrate
from aacmm_daemon.kinematics import (
    CalibrationError,
    ParameterSet,
    identify,
    paper_truth,
    probe_points,
)
from aacmm_daemon.kinematics.jacobian import INDEX, internal_vector, point_jacobian
from aacmm_daemon.kinematics.workspace import DEFAULT_WORKSPACE
from aacmm_daemon.observations_io import OBSERVATION_COLUMNS

NOMINAL, TRUTH = ParameterSet.nominal(), paper_truth()
STEP_DEG = 360.0 / 2**24
"""The emulator's encoders (and a typical arm's): 24 bits a revolution."""


def exact_references(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Reachable poses read through the encoders, with the true points of the true poses:
    the residuals are the quantization alone (0.1-0.3 µm, growing with the lever arm)."""
    rng = np.random.default_rng(seed)
    q = DEFAULT_WORKSPACE.draw(3 * count, rng)
    q = q[probe_points(NOMINAL, q)[:, 2] >= 0.0][:count]
    return np.round(q / STEP_DEG) * STEP_DEG, probe_points(TRUTH, q)


def flagged(q: np.ndarray, reference: np.ndarray, resolution: float | None) -> int:
    result = identify(NOMINAL, q, reference, robust="off", joint_resolution_deg=resolution)
    return int(result.to_dict()["robust"]["outliers"])


def test_the_theta_columns_are_the_joint_angle_derivatives() -> None:
    """What the rule relies on: d(point)/d(theta_j) is d(point)/d(q_j)."""
    q = np.radians(exact_references(20, 1)[0])
    _, jac = point_jacobian(internal_vector(NOMINAL), q)
    h = 1e-6
    for j in range(6):
        step = np.zeros(6)
        step[j] = h
        up, down = (probe_points(NOMINAL, np.degrees(q + sign * step)) for sign in (1, -1))
        central = (up - down) / (2 * h)
        assert np.allclose(jac[INDEX[f"theta{j + 1}"]].T, central, atol=1e-6)


def test_quantized_poses_on_exact_references_are_not_outliers_given_the_resolution() -> None:
    sets = [exact_references(count, seed) for count in (30, 50, 100) for seed in range(12)]
    without = sum(flagged(q, r, None) > 0 for q, r in sets)
    assert without >= 2  # the Gaussian rule on heteroscedastic quantization: false flags
    assert [flagged(q, r, STEP_DEG) for q, r in sets] == [0] * len(sets)


def test_a_2_um_blunder_is_still_flagged_and_the_report_states_the_resolution() -> None:
    q, reference = exact_references(60, 5)
    reference[7, 0] += 0.002
    report = identify(NOMINAL, q, reference, joint_resolution_deg=[STEP_DEG] * 6).to_dict()
    assert [p["index"] for p in report["points"] if p["outlier"]] == [7]
    assert report["robust"]["joint_resolution_deg"] == pytest.approx([STEP_DEG] * 6)
    plain = identify(NOMINAL, q, reference, joint_resolution_deg=0.0).to_dict()
    assert plain["robust"]["joint_resolution_deg"] is None


@pytest.mark.parametrize("bad", [-1e-5, 361.0, float("nan"), [STEP_DEG] * 5, "fine", [[STEP_DEG]]])
def test_a_bad_joint_resolution_is_refused(bad: object) -> None:
    q, reference = exact_references(30, 2)
    with pytest.raises(CalibrationError, match="joint_resolution_deg"):
        identify(NOMINAL, q, reference, joint_resolution_deg=bad)  # type: ignore[arg-type]


def test_calibrate_takes_the_joint_resolution(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    q, reference = exact_references(50, 0)
    rows = [",".join(OBSERVATION_COLUMNS)]
    rows += [",".join(repr(float(v)) for v in (*a, *b)) for a, b in zip(q, reference, strict=True)]
    observations = tmp_path / "obs.csv"
    observations.write_text("\n".join(rows) + "\n", encoding="utf-8")
    nominal = tmp_path / "nominal.json"
    nominal.write_text(json.dumps(NOMINAL.to_dict()), encoding="utf-8")
    parser = argparse.ArgumentParser()
    calibrate.add_arguments(parser)
    out = tmp_path / "r.json"
    base = ["--nominal", str(nominal), "--observations", str(observations), "--out", str(out)]
    assert calibrate.run(parser.parse_args([*base, "--joint-resolution", repr(STEP_DEG)])) == 0
    report = json.loads(out.read_text())
    assert report["robust"]["joint_resolution_deg"] == pytest.approx([STEP_DEG] * 6)
    assert report["robust"]["outliers"] == 0
    assert calibrate.run(parser.parse_args([*base, "--joint-resolution", "fine"])) == 2
    assert "--joint-resolution" in capsys.readouterr().err


def test_a_coarse_encoder_is_allowed_for_and_refuses_nothing() -> None:
    """A 360-count encoder (1° steps, allowed by the wire protocol) quantizes the point by
    millimetres: that is its scatter, not a blunder."""
    rng = np.random.default_rng(6)
    q = DEFAULT_WORKSPACE.draw(150, rng)
    q = q[probe_points(NOMINAL, q)[:, 2] >= 0.0][:60]
    reference = probe_points(TRUTH, q)
    report = identify(NOMINAL, np.round(q), reference, joint_resolution_deg=1.0).to_dict()
    assert report["robust"]["outliers"] == 0
