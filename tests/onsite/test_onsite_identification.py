"""identify() from artefacts: what each kind can determine, recovery up to a rigid motion,
the refusal without a length, weighting, uncertainties and the report."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from onsite_alignment import aligned_rms_mm

from aacmm_daemon.emulator import scenarios
from aacmm_daemon.kinematics import (
    PAPER_PARAMETERS,
    PARAMETER_NAMES,
    CalibrationError,
    ParameterSet,
    analyse_structure,
    format_report,
    identify,
    probe_points,
)
from aacmm_daemon.kinematics.observation_set import ObservationSet

JOINTS_2_TO_5 = [f"{k}{i}" for k in ("a", "d", "theta", "alpha") for i in range(2, 6)]
RIGID = "rigid motion of the arm on its base"


def _largest_error(found: ParameterSet, truth: ParameterSet, names: list[str]) -> float:
    return max(abs(found.value(n) - truth.value(n)) for n in names)


def test_cones_and_bars_recover_the_truth_up_to_a_rigid_motion(
    nominal: ParameterSet,
    truth: ParameterSet,
    document: dict[str, Any],
    validation_poses: np.ndarray,
) -> None:
    result = identify(nominal, observations=document)
    assert result.converged and result.kinds == ("fixed_points+distances",)
    assert result.fixed == ("d1", "theta1", "theta6", "alpha6") and result.rank == 21
    reasons = {d.fixed: d for d in result.dependencies}
    for name in ("d1", "theta1"):
        assert reasons[name].reason.startswith(RIGID) and reasons[name].coefficients == {}
        assert "unobservable without reference coordinates" in reasons[name].relation
    assert "along joint 1's axis" in reasons["d1"].reason
    assert "about joint 1's axis" in reasons["theta1"].reason
    assert reasons["theta6"].relation == "Δa6 ≈ +98 mm/rad·Δtheta6" and not reasons["theta6"].reason
    assert aligned_rms_mm(result.parameters, truth, validation_poses) < 1e-8
    # Joints 2 to 5 do not depend on where the arm stands: they come out exactly.
    assert _largest_error(result.parameters, truth, JOINTS_2_TO_5) < 1e-8
    assert result.parameters.value("d1") == nominal.value("d1")
    assert result.structure.unobservable == ("base_shift", "base_turn")
    seats = {a["id"]: a for a in result.artefacts}
    assert len(seats) == 8 and all(a["kind"] == "fixed_point" for a in seats.values())
    # The seats are where the truth put them, up to the same rigid motion: the bar is 600 mm.
    ends = [np.array(seats[f"bar-1-{e}"]["position_mm"]) for e in "ab"]
    assert np.linalg.norm(ends[0] - ends[1]) == pytest.approx(600.0, abs=1e-9)
    assert seats["cone-A"]["position_mm"][2] == pytest.approx(-0.5, abs=1e-8)  # d1 held: -0.5


def test_full_probe_offset_fixes_its_joint_6_partners_too(
    nominal: ParameterSet, document: dict[str, Any]
) -> None:
    result = identify(nominal, observations=document, free=PARAMETER_NAMES)
    assert result.fixed == ("d1", "probe_x", "probe_y", "theta1", "theta6", "alpha6")
    assert result.rank == 21


def test_cones_alone_are_refused_for_want_of_a_length(
    nominal: ParameterSet, document: dict[str, Any]
) -> None:
    cones_only = {"fixed_points": document["fixed_points"]}
    with pytest.raises(CalibrationError) as caught:
        identify(nominal, observations=cones_only)
    message = str(caught.value)
    assert "contain no length" in message and "measure a length bar" in message
    assert "scale direction lies in the null space" in message
    blocks = ObservationSet.from_dict(cones_only).blocks()
    structure = analyse_structure(blocks, nominal, PAPER_PARAMETERS)
    assert structure.unobservable == ("base_shift", "base_turn", "scale")
    # Holding one length at its nominal value fixes the scale: then it is accepted.
    held = [n for n in PAPER_PARAMETERS if n != "d3"]
    result = identify(nominal, observations=cones_only, free=held)
    assert result.fixed == ("d1", "theta1", "theta6", "alpha6")


def test_spheres_alone_fix_the_scale_but_not_the_placement(
    nominal: ParameterSet,
    truth: ParameterSet,
    spheres: scenarios.Scenario,
    validation_poses: np.ndarray,
) -> None:
    result = identify(nominal, observations=spheres.to_observation_set())
    assert result.kinds == ("spheres",)
    assert result.fixed == ("d1", "theta1", "theta6", "alpha6")
    assert result.structure.scale_observable
    assert aligned_rms_mm(result.parameters, truth, validation_poses) < 1e-7
    centres = [np.array(a["position_mm"]) for a in result.artefacts]
    assert np.linalg.norm(centres[0] - centres[1]) == pytest.approx(
        np.linalg.norm(np.subtract(*[s.center_mm for s in spheres.spheres[:2]])), abs=1e-8
    )
    radial = result.residuals["by_kind"]["spheres"]
    assert abs(radial["before"]["max_mm"]) > 0.1 and abs(radial["after"]["max_mm"]) < 1e-9


def test_a_sphere_radius_is_the_length_that_cones_lack(
    nominal: ParameterSet,
    truth: ParameterSet,
    document: dict[str, Any],
    spheres: scenarios.Scenario,
    validation_poses: np.ndarray,
) -> None:
    mixed = {
        "fixed_points": document["fixed_points"][:4],
        "spheres": spheres.to_observation_set()["spheres"][:1],
    }
    result = identify(nominal, observations=mixed)
    assert result.kinds == ("fixed_points", "spheres")
    assert result.fixed == ("d1", "theta1", "theta6", "alpha6")
    assert aligned_rms_mm(result.parameters, truth, validation_poses) < 1e-7


def test_reference_points_make_the_placement_observable(
    nominal: ParameterSet, truth: ParameterSet, document: dict[str, Any]
) -> None:
    q = 180.0 - np.random.default_rng(11).uniform(0.0, 360.0, (6, 6))
    document["reference_points"] = [
        {"q_deg": a.tolist(), "xyz_mm": b.tolist()}
        for a, b in zip(q, probe_points(truth, q), strict=True)
    ]
    result = identify(nominal, observations=document)
    assert result.fixed == ("theta6", "alpha6") and not result.structure.unobservable
    joints_1_to_5 = [f"{k}{i}" for k in ("a", "d", "theta", "alpha") for i in range(1, 6)]
    assert _largest_error(result.parameters, truth, joints_1_to_5) < 1e-8
    assert set(result.residuals["by_kind"]) == {"reference_points", "fixed_points", "distances"}


def test_noise_gives_honest_uncertainties_for_arm_and_seats(
    nominal: ParameterSet, truth: ParameterSet
) -> None:
    noisy = scenarios.onsite_layout(truth, np.random.default_rng(21), seating_noise_mm=0.005)
    result = identify(nominal, observations=noisy.to_observation_set())
    # The stated 5 µm seating matches the noise: unit variance 1, and the residual standard
    # deviation is that of a seat touch (the kind with the most equations).
    assert result.unit_variance == pytest.approx(1.0, rel=0.3)
    assert result.residual_sigma_mm == pytest.approx(0.005, rel=0.15)
    for name in JOINTS_2_TO_5:
        error = result.parameters.value(name) - truth.value(name)
        assert abs(error) < 5 * result.uncertainties[name], name
    for artefact in result.artefacts:
        assert all(0.0 < u < 0.02 for u in artefact["uncertainty_mm"])


def test_a_stated_uncertainty_silences_a_bad_seat(
    nominal: ParameterSet,
    truth: ParameterSet,
    onsite: scenarios.Scenario,
    validation_poses: np.ndarray,
) -> None:
    document = onsite.to_observation_set()
    bad = document["fixed_points"][0]
    bad["q_deg"] = (
        np.array(bad["q_deg"])
        + [0.0, 0.05, 0.0, 0.0, 0.0, 0.0] * np.r_[np.zeros((6, 1)), np.ones((6, 1))]
    ).tolist()
    plain = identify(nominal, observations=document, robust="off")
    robust = identify(nominal, observations=document)
    bad["uncertainty_mm"] = 50.0
    weighted = identify(nominal, observations=document, robust="off")
    fits = (plain, weighted, robust)
    errors = [aligned_rms_mm(r.parameters, truth, validation_poses) for r in fits]
    assert errors[0] > 1e-3 and errors[1] < errors[0] / 100.0
    # Without the stated uncertainty, the robust fit rejects the six shifted touches itself.
    assert errors[2] < errors[0] / 100.0
    rejected = [p["index"] for p in robust.points if p["outlier"]]
    assert rejected == list(range(6, 12))


def test_report_keeps_the_interface_and_adds_each_kind(
    nominal: ParameterSet, document: dict[str, Any], spheres: scenarios.Scenario
) -> None:
    result = identify(nominal, observations=document, validation=spheres.to_observation_set())
    report = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    for key in ("parameters", "free", "fixed", "rank", "parameter_count", "singular_values"):
        assert key in report
    assert report["parameter_count"] == 25 and len(report["singular_values"]) == 25
    assert report["equations"] == 3 * 96 + 2 and report["poses"] == 96
    assert report["observation_summary"] == "96 touches of 8 fixed points, 2 distances"
    assert all({"parameters", "relation", "reason"} <= set(d) for d in report["dependencies"])
    for section in (report["residuals"], report["validation"]):
        assert set(section["before"]) == set(section["after"]) == {"x", "y", "z", "distance"}
    by_kind = report["residuals"]["by_kind"]
    assert by_kind["fixed_points"]["seats"] == 8 and len(by_kind["fixed_points"]["per_seat"]) == 8
    assert by_kind["distances"]["items"][0]["between"] == ["bar-1-a", "bar-1-b"]
    assert abs(by_kind["distances"]["after"]["max_mm"]) < 1e-9
    assert abs(report["validation"]["by_kind"]["spheres"]["after"]["max_mm"]) < 1e-8
    assert report["validation"]["poses"] == 100
    assert report["structure"]["unobservable"][0]["motion"] == "base_shift"
    text = format_report(report)
    assert "Fixed at nominal, with the reason:" in text and RIGID in text
    assert "fixed points: deviation from the fitted seat" in text and "cone-A" in text
    assert "Validation per kind" in text and "spheres: radial error" in text


def test_spinning_the_probe_in_each_seat_is_named_as_too_weak(
    nominal: ParameterSet, document: dict[str, Any]
) -> None:
    """Touches that only turn joint 6 about the probe leave the tip, and the arm, unmoved."""
    for seat in document["fixed_points"]:
        first = np.array(seat["q_deg"][0])
        spun = np.tile(first, (12, 1))
        spun[:, 5] += np.linspace(0.0, 330.0, 12)
        seat["q_deg"] = spun.tolist()
    with pytest.raises(CalibrationError, match=r"the poses cannot identify \w+") as caught:
        identify(nominal, observations=document)
    assert "in more, clearly different articulations" in str(caught.value)
