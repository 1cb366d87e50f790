"""identify(): recovery, uncertainties, weights, the report, and every CalibrationError."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from aacmm_daemon.kinematics import (
    PAPER_PARAMETERS,
    PARAMETER_NAMES,
    CalibrationError,
    ObservationSet,
    ParameterSet,
    format_report,
    identify,
    probe_points,
    residual_statistics,
)

JOINTS_1_TO_5 = [f"{k}{i}" for k in ("a", "d", "theta", "alpha") for i in range(1, 6)]


def _largest_error(found: ParameterSet, truth: ParameterSet, names: list[str]) -> float:
    return max(abs(found.value(n) - truth.value(n)) for n in names)


def test_recovers_paper_truth_without_errors_on_joint_6_angles(paper: Any) -> None:
    truth = paper.truth.with_values({"theta6": 0.0, "alpha6": 90.0})
    result = identify(
        paper.nominal,
        paper.q_id,
        probe_points(truth, paper.q_id),
        validation=(paper.q_val, probe_points(truth, paper.q_val)),
    )
    assert result.converged and result.rank == 23
    assert result.fixed == ("theta6", "alpha6")
    assert _largest_error(result.parameters, truth, list(PARAMETER_NAMES)) < 1e-9
    assert abs(result.validation["after"]["distance"]["max_mm"]) < 1e-9
    assert result.validation["before"]["distance"]["max_mm"] > 1.0


def test_joint_6_absorbs_its_angle_errors_as_eq_7_8_say(paper: Any) -> None:
    result = identify(paper.nominal, paper.q_id, probe_points(paper.truth, paper.q_id))
    assert _largest_error(result.parameters, paper.truth, JOINTS_1_TO_5) < 1e-9
    length = paper.truth.value("probe_z")
    assert result.parameters.value("a6") == pytest.approx(
        0.5 + length * math.radians(0.1), abs=2e-3
    )
    assert result.parameters.value("d6") == pytest.approx(
        15.5 - length * math.radians(0.1), abs=2e-3
    )
    errors = probe_points(result.parameters, paper.q_val) - probe_points(paper.truth, paper.q_val)
    assert np.abs(errors).max() < 1e-9


def test_recovers_a_non_paper_arm_with_all_27_free(
    geometry: Callable[..., ParameterSet], poses: Callable
) -> None:
    nominal = geometry(51)
    rng = np.random.default_rng(52)
    truth = nominal.offset({n: rng.normal(0.0, 0.3) for n in PARAMETER_NAMES})
    q, q_val = poses(60, 53), poses(60, 54)
    result = identify(nominal, q, probe_points(truth, q), free=PARAMETER_NAMES)
    assert result.rank == 23 and len(result.fixed) == 4
    assert _largest_error(result.parameters, truth, JOINTS_1_TO_5) < 1e-8
    assert np.abs(probe_points(result.parameters, q_val) - probe_points(truth, q_val)).max() < 1e-9


@pytest.mark.parametrize(("length_mm", "angle_deg"), [(20.0, 8.0), (100.0, 40.0)])
def test_converges_from_a_poor_nominal(paper: Any, length_mm: float, angle_deg: float) -> None:
    rng = np.random.default_rng(int(length_mm))
    errors = {
        n: rng.normal(0.0, angle_deg if n.startswith(("theta", "alpha")) else length_mm)
        for n in PAPER_PARAMETERS
        if n not in ("theta6", "alpha6")
    }
    truth = paper.nominal.offset(errors)
    result = identify(paper.nominal, paper.q_id, probe_points(truth, paper.q_id))
    assert abs(result.residuals["after"]["distance"]["max_mm"]) < 1e-9
    assert _largest_error(result.parameters, truth, list(result.identified)) < 1e-9
    changes = [row["change"] for row in result.to_dict()["table"] if row["unit"] == "deg"]
    assert all(-180.0 < c <= 180.0 for c in changes)


def test_noise_gives_honest_uncertainties(paper: Any) -> None:
    rng = np.random.default_rng(61)
    reference = probe_points(paper.truth, paper.q_id) + rng.normal(0.0, 0.005, (50, 3))
    result = identify(paper.nominal, paper.q_id, reference)
    assert result.residual_sigma_mm == pytest.approx(0.005, rel=0.25)
    for name in JOINTS_1_TO_5:
        error = result.parameters.value(name) - paper.truth.value(name)
        assert abs(error) < 5 * result.uncertainties[name], name
    assert set(result.uncertainties) == set(result.identified)


def test_weights_silence_an_outlier(paper: Any) -> None:
    reference = probe_points(paper.truth, paper.q_id)
    reference[7] += [0.0, 0.0, 2.0]
    weights = np.ones(50)
    weights[7] = 0.0
    result = identify(paper.nominal, paper.q_id, reference, weights=weights)
    assert _largest_error(result.parameters, paper.truth, JOINTS_1_TO_5) < 1e-9
    assert result.residuals["after"]["z"]["max_mm"] == pytest.approx(-2.0, abs=1e-9)
    per_coordinate = identify(
        paper.nominal, paper.q_id, reference, weights=np.c_[weights, weights, weights]
    )
    assert (
        per_coordinate.parameters == result.parameters
        or _largest_error(per_coordinate.parameters, result.parameters, list(PARAMETER_NAMES))
        < 1e-12
    )


def test_subset_of_free_parameters(paper: Any) -> None:
    truth = paper.nominal.offset({"a2": 0.3, "theta3": 0.05})
    result = identify(paper.nominal, paper.q_id, probe_points(truth, paper.q_id), free="a2, theta3")
    assert result.free == ("a2", "theta3") and result.fixed == () and result.rank == 2
    assert _largest_error(result.parameters, truth, list(PARAMETER_NAMES)) < 1e-10


def test_report_document(paper: Any) -> None:
    result = identify(
        paper.nominal,
        paper.q_id,
        probe_points(paper.truth, paper.q_id),
        validation=(paper.q_val, probe_points(paper.truth, paper.q_val)),
    )
    report = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert ParameterSet.from_dict(report["parameters"]) == result.parameters
    assert report["parameters"]["name"] == "identified from 50 reference points"
    assert report["free"] == list(PAPER_PARAMETERS)
    assert report["fixed"] == ["theta6", "alpha6"]
    assert report["rank"] == 23 and report["parameter_count"] == 25
    assert len(report["singular_values"]) == 25
    assert report["dependencies"][0]["parameters"][-1] == "theta6"
    assert all("relation" in d for d in report["dependencies"])
    for section in ("residuals", "validation"):
        for when in ("before", "after"):
            stats = report[section][when]
            assert set(stats) == {"x", "y", "z", "distance"}
            assert all(
                set(v) == {"max_mm", "std_mm", "mean_abs_mm", "rms_mm"} for v in stats.values()
            )
    rows = {row["name"]: row for row in report["table"]}
    assert (
        len(rows) == 27
        and rows["theta6"]["role"] == "fixed"
        and rows["probe_x"]["role"] == "not free"
    )
    assert rows["a2"]["unit"] == "mm" and rows["alpha2"]["unit"] == "deg"
    assert rows["a2"]["change"] == pytest.approx(0.5)
    assert report["solver"]["converged"] is True
    text = format_report(report)
    assert "Rank 23 of 25" in text and "Δa6 ≈ +98 mm/rad·Δtheta6" in text
    assert "Residuals on the validation poses (100 poses)" in text
    assert (
        "validation"
        not in identify(paper.nominal, paper.q_id, probe_points(paper.truth, paper.q_id)).to_dict()
    )


def test_an_observation_set_of_reference_points_is_the_same_calibration(paper: Any) -> None:
    reference = probe_points(paper.truth, paper.q_id)
    arrays = identify(paper.nominal, paper.q_id, reference)
    document = {
        "reference_points": [
            {"q_deg": q.tolist(), "xyz_mm": r.tolist()}
            for q, r in zip(paper.q_id, reference, strict=True)
        ]
    }
    for observations in (document, ObservationSet.from_dict(document)):
        found = identify(paper.nominal, observations=observations)
        assert found.fixed == arrays.fixed and found.rank == arrays.rank == 23
        assert _largest_error(found.parameters, arrays.parameters, list(PARAMETER_NAMES)) < 1e-12
        before = found.residuals["before"]["distance"]
        assert before == pytest.approx(arrays.residuals["before"]["distance"], rel=1e-12)
    assert found.kinds == ("reference_points",) and found.artefacts == ()
    assert found.parameters.extras["name"] == "identified from 50 reference points"


def test_no_degrees_of_freedom_left_means_no_uncertainty(paper: Any) -> None:
    truth = paper.nominal.offset({"a1": 0.2, "d1": -0.1, "probe_z": 0.3})
    q = paper.q_id[:1]
    result = identify(paper.nominal, q, probe_points(truth, q), free=["a1", "d1", "probe_z"])
    assert result.uncertainties == {"a1": None, "d1": None, "probe_z": None}
    assert result.residual_sigma_mm is None
    report = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert "residual standard deviation - mm" in format_report(report)


def test_residual_statistics() -> None:
    errors = np.array([[1.0, -2.0, 0.0], [-3.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    stats = residual_statistics(errors)
    assert stats["x"] == {
        "max_mm": -3.0,
        "std_mm": pytest.approx(np.std([1, -3, 1], ddof=1)),
        "mean_abs_mm": pytest.approx(5 / 3),
        "rms_mm": pytest.approx(math.sqrt(11 / 3)),
    }
    assert stats["y"]["max_mm"] == -2.0
    assert stats["distance"]["max_mm"] == pytest.approx(math.sqrt(10))
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        residual_statistics(np.zeros((3, 2)))


def _bad(paper: Any, **change: Any) -> dict[str, Any]:
    q = paper.q_id.copy()
    reference = probe_points(paper.truth, q)
    arguments: dict[str, Any] = {"nominal": paper.nominal, "q_deg": q, "reference_mm": reference}
    arguments.update(change)
    return arguments


def _with(array: np.ndarray, index: tuple[int, int], value: float) -> np.ndarray:
    changed = np.array(array, dtype=float)
    changed[index] = value
    return changed


@pytest.mark.parametrize(
    ("case", "message"),
    [
        (
            "too few poses",
            r"7 poses give 21 equations, fewer than the 23 identifiable .* at least 8 poses",
        ),
        ("nan reference", r"pose 4: reference coordinate y is not a finite number \(nan\)"),
        ("inf reference", r"pose 2: reference coordinate z is not a finite number \(inf\)"),
        ("nan joint", r"pose 5: joint angle q3 is not a finite number"),
        ("duplicate", r"poses 3 and 11 are the same articulation"),
        ("wrapped duplicate", r"poses 3 and 11 are the same articulation"),
        ("joint shape", r"6 values per pose, got an array of shape \(50, 5\)"),
        ("reference shape", r"3 values per pose, got an array of shape \(50, 2\)"),
        ("count mismatch", r"50 poses but 49 reference points"),
        ("not numbers", r"joint angles \(degrees\) must be numbers"),
        ("unknown free", r"unknown parameter name\(s\) in the free list: 'a7', 'tilt'"),
        ("empty free", r"the free list is empty"),
        ("validation", r"validation must be a pair"),
        ("validation nan", r"validation poses: pose 1: reference coordinate x"),
        ("weights", r"weights must be one value per pose"),
        ("negative weights", r"weights must be finite, non-negative"),
    ],
)
def test_calibration_errors(paper: Any, case: str, message: str) -> None:
    q, ref = paper.q_id, probe_points(paper.truth, paper.q_id)
    duplicate = q.copy()
    duplicate[10] = duplicate[2]
    wrapped = duplicate.copy()
    wrapped[10] = duplicate[2] + [360.0, -360.0, 0.0, 0.0, 0.0, 720.0]
    arguments = {
        "too few poses": _bad(paper, q_deg=q[:7], reference_mm=ref[:7]),
        "nan reference": _bad(paper, reference_mm=_with(ref, (3, 1), math.nan)),
        "inf reference": _bad(paper, reference_mm=_with(ref, (1, 2), math.inf)),
        "nan joint": _bad(paper, q_deg=_with(q, (4, 2), math.nan)),
        "duplicate": _bad(paper, q_deg=duplicate),
        "wrapped duplicate": _bad(paper, q_deg=wrapped),
        "joint shape": _bad(paper, q_deg=q[:, :5]),
        "reference shape": _bad(paper, reference_mm=ref[:, :2]),
        "count mismatch": _bad(paper, reference_mm=ref[:49]),
        "not numbers": _bad(paper, q_deg=[["a"] * 6] * 50),
        "unknown free": _bad(paper, free=["a1", "a7", "tilt"]),
        "empty free": _bad(paper, free=[]),
        "validation": _bad(paper, validation=(q,)),
        "validation nan": _bad(paper, validation=(q, _with(ref, (0, 0), math.nan))),
        "weights": _bad(paper, weights=np.ones(49)),
        "negative weights": _bad(paper, weights=-np.ones(50)),
    }[case]
    with pytest.raises(CalibrationError, match=message) as caught:
        identify(**arguments)
    assert isinstance(caught.value, ValueError)


def test_poses_that_keep_a_joint_still_name_the_parameters(paper: Any) -> None:
    q = paper.q_id.copy()
    q[:, 1] = 12.0
    with pytest.raises(CalibrationError, match=r"the poses cannot identify \w+") as caught:
        identify(paper.nominal, q, probe_points(paper.truth, q))
    message = str(caught.value)
    assert "joint(s) whose angle hardly varies over these poses: 2 (0°)" in message
    assert "below 0.0001" in message


def test_nearly_parallel_axes_are_a_geometry_problem(
    geometry: Callable[..., ParameterSet], poses: Callable
) -> None:
    nominal = geometry(71, alphas=[0.001, -90.0, 60.0, -70.0, 110.0, 90.0])
    q = poses(40, 72)
    with pytest.raises(CalibrationError, match=r"the nominal geometry itself cannot separate d\d"):
        identify(nominal, q, probe_points(nominal, q))


def test_a_solver_that_does_not_converge_says_so(paper: Any) -> None:
    with pytest.raises(CalibrationError, match="did not converge in 1 iterations"):
        identify(paper.nominal, paper.q_id, probe_points(paper.truth, paper.q_id), max_iterations=1)
