"""Calibration trust on seeded data: robust fit, warnings, full covariance against Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from aacmm_daemon.emulator import scenarios
from aacmm_daemon.kinematics import ParameterSet, identify, paper_truth, probe_points
from aacmm_daemon.kinematics.diagnostics import VarianceComponent
from aacmm_daemon.kinematics.report_warnings import inconsistent_weights
from aacmm_daemon.kinematics.workspace import DEFAULT_WORKSPACE

NOMINAL = ParameterSet.nominal()
TRUTH = paper_truth()
NOISE_MM = 0.005


def random_poses(rng: np.random.Generator, count: int) -> np.ndarray:
    return 180.0 - rng.uniform(0.0, 360.0, (count, 6))


def measured(q: np.ndarray, rng: np.random.Generator, noise: float = NOISE_MM) -> np.ndarray:
    return probe_points(TRUTH, q) + rng.normal(0.0, noise, (len(q), 3))


def codes(result: object) -> list[str]:
    return [w["code"] for w in result.warnings]  # type: ignore[attr-defined]


VALIDATION = random_poses(np.random.default_rng(100), 500)


def validation_rms(parameters: ParameterSet) -> float:
    errors = probe_points(parameters, VALIDATION) - probe_points(TRUTH, VALIDATION)
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_one_blunder_among_60_points_is_flagged_and_costs_at_most_20_percent(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = random_poses(rng, 60)
    clean = measured(q, rng)
    blunder = clean.copy()
    blunder[23] += [0.0, 1.0, 0.0]
    reference = validation_rms(identify(NOMINAL, q, clean, robust="off").parameters)
    robust = identify(NOMINAL, q, blunder)
    plain = identify(NOMINAL, q, blunder, robust="off")
    assert validation_rms(robust.parameters) <= 1.2 * reference
    assert validation_rms(plain.parameters) > 3.0 * reference
    flagged = [p["index"] for p in robust.points if p["outlier"]]
    assert flagged == [23] and robust.points[23]["weight"] == 0.0
    assert "outliers" in codes(robust) and "outliers" in codes(plain)
    assert robust.to_dict()["robust"]["applied"] is True
    assert 23 in [p["index"] for p in plain.points if p["outlier"]]
    assert plain.points[23]["weight"] == 1.0


def test_clean_data_are_not_reweighted_by_auto_and_huber_agrees() -> None:
    rng = np.random.default_rng(4)
    q = random_poses(rng, 60)
    points = measured(q, rng)
    auto = identify(NOMINAL, q, points)
    huber = identify(NOMINAL, q, points, robust="huber")
    assert auto.to_dict()["robust"]["applied"] is False and codes(auto) == []
    assert all(p["weight"] == 1.0 and not p["outlier"] for p in auto.points)
    assert validation_rms(huber.parameters) <= 1.2 * validation_rms(auto.parameters)


def test_joint_2_held_at_30_degrees_warns_and_names_joint_2() -> None:
    rng = np.random.default_rng(5)
    q = random_poses(rng, 50)
    q[:, 1] = 30.0 + rng.uniform(-1.0, 1.0, 50)
    result = identify(NOMINAL, q, measured(q, rng))
    weak = next(w for w in result.warnings if w["code"] == "weak_identifiability")
    assert weak["joints"] == [2] and "joint(s) 2" in weak["message"]
    assert weak["ratio"] > weak["threshold"]


def test_every_joint_within_5_degrees_of_one_pose_warns() -> None:
    rng = np.random.default_rng(6)
    q = random_poses(rng, 1) + rng.uniform(-5.0, 5.0, (50, 6))
    result = identify(NOMINAL, q, measured(q, rng))
    weak = next(w for w in result.warnings if w["code"] == "weak_identifiability")
    assert len(weak["joints"]) >= 3


@pytest.mark.parametrize("count", [9, 10, 11, 12])
def test_9_to_12_poses_warn_few_poses(count: int) -> None:
    rng = np.random.default_rng(count)
    q = random_poses(rng, count)
    result = identify(NOMINAL, q, measured(q, rng))
    few = next(w for w in result.warnings if w["code"] == "few_poses")
    assert few["identifiable"] == 23 and few["needed_equations"] == 69


def test_50_well_spread_poses_give_no_warning() -> None:
    rng = np.random.default_rng(7)
    q = random_poses(rng, 50)
    assert codes(identify(NOMINAL, q, measured(q, rng))) == []


def _bars(length_noise_mm: float, stated_mm: float) -> dict:
    rng = np.random.default_rng(8)
    placements = (
        ((700.0, 0.0, 50.0), (0.0, 1.0, 0.0)),
        ((650.0, 0.0, 250.0), (1.0, 0.0, 0.0)),
        ((500.0, 200.0, 150.0), (0.0, 0.6, 0.8)),
        ((600.0, -200.0, 300.0), (0.8, 0.0, 0.6)),
        ((550.0, 100.0, 0.0), (0.6, 0.8, 0.0)),
        ((450.0, -100.0, 200.0), (0.0, 0.0, 1.0)),
    )
    layout = scenarios.onsite_layout(
        TRUTH, rng, bar_placements=placements, seating_noise_mm=NOISE_MM, bar_touches=6
    )
    document = layout.to_observation_set()
    for distance in document["distances"]:
        distance["length_mm"] += rng.normal(0.0, length_noise_mm)
    document["uncertainty_mm"] = {"length": stated_mm, "seat": NOISE_MM}
    return document


def test_bars_stated_at_1_um_but_scattering_10_um_are_inconsistent_weights() -> None:
    result = identify(NOMINAL, observations=_bars(0.010, 0.001))
    warning = next(w for w in result.warnings if w["code"] == "inconsistent_weights")
    assert "length" in warning["kinds"]
    assert "the fit trusts this kind too much" in warning["message"]
    components = {c["kind"]: c for c in result.to_dict()["variance_components"]}
    assert components["length"]["estimated_mm"] > 3 * components["length"]["stated_mm"]
    # The over-weighted bars bend the geometry, so the seats scatter a little more too.
    assert components["seat"]["estimated_mm"] < 2 * components["seat"]["stated_mm"]
    honest = identify(NOMINAL, observations=_bars(0.001, 0.001))
    assert "inconsistent_weights" not in codes(honest)


def test_reference_uncertainty_stated_wrong_is_inconsistent_and_scales_the_unit_variance() -> None:
    rng = np.random.default_rng(9)
    q = random_poses(rng, 50)
    points = measured(q, rng, noise=0.020)
    result = identify(NOMINAL, q, points, uncertainty_mm=0.005)
    assert "inconsistent_weights" in codes(result)
    component = result.to_dict()["variance_components"][0]
    assert component["kind"] == "reference" and component["stated_mm"] == 0.005
    assert 0.016 < component["estimated_mm"] < 0.024
    # One kind: the covariance is scaled by the scatter found, so its uncertainties stand.
    warning = next(w for w in result.warnings if w["code"] == "inconsistent_weights")
    assert "the reported uncertainties come from the scatter found" in warning["message"]
    rescaled = identify(NOMINAL, q, points, uncertainty_mm=0.02)
    assert rescaled.uncertainties == pytest.approx(result.uncertainties, rel=1e-9)
    assert "inconsistent_weights" not in codes(identify(NOMINAL, q, points, uncertainty_mm=0.02))


def test_covariance_is_full_symmetric_and_its_diagonal_is_the_uncertainties() -> None:
    rng = np.random.default_rng(10)
    q = random_poses(rng, 50)
    report = identify(NOMINAL, q, measured(q, rng)).to_dict()
    covariance = report["covariance"]
    matrix = np.array(covariance["matrix_mm_deg"])
    assert covariance["parameters"] == report["identified"]
    assert np.allclose(matrix, matrix.T) and np.linalg.eigvalsh(matrix).min() > 0.0
    spread = [report["uncertainties"][n] for n in covariance["parameters"]]
    assert np.allclose(np.sqrt(np.diag(matrix)), spread, rtol=1e-9)
    correlation = matrix / np.outer(spread, spread)
    assert np.abs(correlation - np.eye(len(spread))).max() > 0.9  # strongly correlated pairs


def test_predicted_point_uncertainty_is_within_20_percent_of_monte_carlo() -> None:
    rng = np.random.default_rng(11)
    q = random_poses(rng, 50)
    exact = probe_points(TRUTH, q)
    sample = DEFAULT_WORKSPACE.sample(TRUTH)
    true_points = probe_points(TRUTH, sample)
    predicted, squared = [], []
    for _ in range(60):
        result = identify(NOMINAL, q, exact + rng.normal(0.0, NOISE_MM, exact.shape), robust="off")
        predicted.append(result.to_dict()["predicted_error_mm"]["rms"])
        errors = probe_points(result.parameters, sample) - true_points
        squared.append(np.mean(np.sum(errors**2, axis=1)))
    monte_carlo = float(np.sqrt(np.mean(squared)))
    assert abs(float(np.mean(predicted)) / monte_carlo - 1.0) < 0.2


def test_an_uncertainty_nobody_stated_is_called_assumed() -> None:
    rng = np.random.default_rng(4)
    q = random_poses(rng, 50)
    reference = measured(q, rng, 0.0005)
    unstated = identify(NOMINAL, q, reference).to_dict()
    (component,) = unstated["variance_components"]
    assert component["assumed"] is True and component["consistent"] is False
    # A lone kind nobody stated an uncertainty for: nothing is misweighted, nothing to warn.
    assert "inconsistent_weights" not in [w["code"] for w in unstated["warnings"]]
    stated = identify(NOMINAL, q, reference, uncertainty_mm=0.005).to_dict()
    assert stated["variance_components"][0]["assumed"] is False
    warning = next(w for w in stated["warnings"] if w["code"] == "inconsistent_weights")
    assert "reference: stated 5 µm" in warning["message"]
    document = _bars(0.001, 0.001)
    del document["uncertainty_mm"]["seat"]
    components = {
        c["kind"]: c
        for c in identify(NOMINAL, observations=document).to_dict()["variance_components"]
    }
    assert components["seat"]["assumed"] is True and components["length"]["assumed"] is False


def test_an_assumed_kind_among_others_is_warned_as_assumed() -> None:
    def component(kind: str, assumed: bool, estimated_mm: float) -> VarianceComponent:
        return VarianceComponent(kind, 90, 80.0, 8000.0, 0.005, estimated_mm, 1e-9, False, assumed)

    both = [component("seat", True, 0.05), component("length", False, 0.001)]
    warning = inconsistent_weights(both)
    assert warning is not None and warning["kinds"] == ["seat", "length"]
    assert "seat: assumed (none was stated) 5 µm" in warning["message"]
    assert "length: stated 5 µm" in warning["message"]
    assert inconsistent_weights([component("reference", True, 0.05)]) is None
