"""An arm's joint ranges (`joint_ranges_deg` of its parameter set) bound its workspace: the
predicted error, the warnings and the guidance stay within them."""

from __future__ import annotations

import numpy as np
import pytest

from aacmm_daemon.kinematics import (
    ParameterSet,
    ParameterSetError,
    identify,
    paper_truth,
    probe_points,
)
from aacmm_daemon.kinematics.guidance import suggest_poses
from aacmm_daemon.kinematics.workspace import DEFAULT_WORKSPACE, workspace_of

NOMINAL = ParameterSet.nominal()
HINGES = [[-180, 180], [-120, 120], [-180, 180], [-150, 150], [-180, 180], [-110, 110]]
"""A portable arm's: swivel joints turn freely, hinges stop short of the base and the tubes."""
ARM = ParameterSet.from_dict({**NOMINAL.to_dict(), "joint_ranges_deg": HINGES})


def within(q: np.ndarray) -> bool:
    low, high = np.array(HINGES, dtype=float).T
    return bool(np.all((q >= low) & (q <= high)))


def test_the_ranges_make_the_workspace_and_travel_with_the_set() -> None:
    workspace = workspace_of(ARM)
    assert workspace.ranges_deg == tuple(tuple(map(float, r)) for r in HINGES)
    assert workspace_of(ARM) is workspace and workspace_of(NOMINAL) is DEFAULT_WORKSPACE
    assert within(workspace.sample(ARM))
    assert ParameterSet.from_dict(ARM.to_dict()).extras["joint_ranges_deg"] == HINGES


def test_guidance_and_the_report_stay_within_the_arms_joint_ranges() -> None:
    found = suggest_poses(ARM, None, count=30)
    poses = np.array([p for p, _ in found.suggestions])
    assert within(poses) and found.to_dict()["workspace"]["joint_ranges_deg"] == HINGES
    rng = np.random.default_rng(3)
    reference = probe_points(paper_truth(), poses) + rng.normal(0.0, 0.005, (len(poses), 3))
    report = identify(ARM, poses, reference).to_dict()
    assert report["predicted_error_mm"]["workspace"]["joint_ranges_deg"] == HINGES
    paper = identify(NOMINAL, poses, reference).to_dict()
    assert paper["predicted_error_mm"]["workspace"]["joint_ranges_deg"] == [[-180, 180]] * 6
    assert report["predicted_error_mm"]["rms"] != paper["predicted_error_mm"]["rms"]


def test_a_held_joint_is_warned_against_the_arms_own_range() -> None:
    rng = np.random.default_rng(4)
    low, high = np.array(HINGES, dtype=float).T
    q = low + (high - low) * rng.uniform(0.0, 1.0, (50, 6))
    q[:, 1] = 30.0 + rng.uniform(-1.0, 1.0, 50)
    reference = probe_points(paper_truth(), q) + rng.normal(0.0, 0.005, (50, 3))
    warning = next(
        w
        for w in identify(ARM, q, reference).to_dict()["warnings"]
        if w["code"] == "weak_identifiability"
    )
    assert 2 in warning["joints"] and "of -120..120°" in warning["message"]


@pytest.mark.parametrize(
    "bad",
    [
        HINGES[:5],
        [[-120, 120]] * 5 + [[10, 10]],
        [[-120, 120]] * 5 + [[-200, 200]],
        [[-120, 120]] * 5 + [[-400, 0]],
        [[-120, 120]] * 5 + [[0, float("nan")]],
        [[-120, 120]] * 5 + ["-120..120"],
        "±180",
    ],
)
def test_bad_joint_ranges_are_refused(bad: object) -> None:
    with pytest.raises(ParameterSetError, match="joint_ranges_deg"):
        ParameterSet.from_dict({**NOMINAL.to_dict(), "joint_ranges_deg": bad})
