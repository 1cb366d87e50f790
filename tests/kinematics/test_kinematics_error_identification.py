"""Identifying model subsets: recovery of a known truth and what the analysis fixes, and why.

Truths: the audit's geometry families (tests/audit/geometries.py), each with manufacturing
errors, 5 arc-second harmonics on every joint and +5 K; data: 150 seeded poses.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "audit"))

from bridge import parameter_set
from geometries import FAMILIES, perturbed, uniform_poses

from aacmm_daemon.kinematics import (
    CalibrationError,
    ForwardModel,
    ParameterSet,
    identify,
    paper_truth,
)
from aacmm_daemon.kinematics.error_scenarios import thermal_block, with_errors

NOISE_MM = 0.005


def arm(family: str) -> tuple[ParameterSet, ParameterSet]:
    if family == "paper":
        nominal, truth = ParameterSet.nominal(), paper_truth()
    else:
        nominal = parameter_set(FAMILIES[family].geometry)
        truth = parameter_set(perturbed(FAMILIES[family], 7))
    nominal = with_errors(nominal, seed=0, thermal=thermal_block(), excess_k=5.0)
    truth = with_errors(truth, seed=3, harmonics_arcsec=5.0, thermal=thermal_block(), excess_k=5.0)
    return nominal, truth


def data(truth: ParameterSet, seed: int, noise: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = uniform_poses(seed, 150)
    exact = ForwardModel(truth).points_rad(np.radians(q))
    noisy = exact + np.random.default_rng(seed).normal(0.0, noise, exact.shape)
    return q, noisy, noisy - exact


def rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


@pytest.mark.parametrize("family", ["paper", "faro-like", "romer-like", "random-2", "inline-wrist"])
def test_extended_model_reaches_the_noise_floor_where_dh_cannot(family: str) -> None:
    nominal, truth = arm(family)
    q, ref, _ = data(truth, 1, 0.0)
    qv, refv, _ = data(truth, 2, 0.0)
    exact = identify(nominal, q, ref, validation=(qv, refv), model="dh+harmonics+thermal")
    assert exact.to_dict()["validation"]["after"]["distance"]["max_mm"] <= 1e-6
    q, ref, _ = data(truth, 3, NOISE_MM)
    qv, refv, noise = data(truth, 4, NOISE_MM)
    floor = rms(noise)
    ratios = {}
    for model in ("dh", "dh+harmonics+thermal"):
        result = identify(nominal, q, ref, validation=(qv, refv), model=model)
        ratios[model] = result.to_dict()["validation"]["after"]["distance"]["rms_mm"] / floor
    assert ratios["dh+harmonics+thermal"] <= 1.15, ratios
    assert ratios["dh"] >= 4.0, ratios


def test_compliance_is_identified_from_reference_points() -> None:
    nominal = with_errors(ParameterSet.nominal(), seed=0, compliance_urad_per_nm=0.0)
    truth = with_errors(paper_truth(), seed=5, harmonics_arcsec=10.0, compliance_urad_per_nm=20.0)
    q, ref, _ = data(truth, 5, 0.0)
    qv, refv, _ = data(truth, 6, 0.0)
    found = identify(nominal, q, ref, validation=(qv, refv), model="dh+harmonics+compliance")
    report = found.to_dict()
    assert report["model"] == "dh+harmonics+compliance"
    # The moment's lever follows the DH frames, which theta6/alpha6 (fixed at nominal while
    # the truth differs by 0.1°) re-parametrise: a few nm remain (error_model.py).
    assert report["validation"]["after"]["distance"]["max_mm"] <= 2e-5
    assert found.parameters.value("k2") == pytest.approx(20.0, rel=1e-3)
    assert "k1" in found.fixed
    without = identify(nominal, q, ref, validation=(qv, refv), model="dh+harmonics")
    assert without.to_dict()["validation"]["after"]["distance"]["rms_mm"] > 0.005


def test_analysis_names_each_fixed_term_and_why() -> None:
    nominal, truth = arm("inline-wrist")
    q, ref, _ = data(truth, 1, 0.0)
    nominal = with_errors(nominal, seed=0, compliance_urad_per_nm=0.0)
    result = identify(nominal, q, ref, model="dh+harmonics+compliance+thermal")
    reasons = {d["fixed"]: d["reason"] for d in result.to_dict()["dependencies"]}
    assert {"h6_c1", "h6_s1", "h6_c2", "h6_s2"} <= set(result.fixed)
    assert "does not move these observations" in reasons["h6_c1"]
    assert "no gravity moment" in reasons["k1"]
    assert "one temperature" in reasons["cte_link3"]
    entry = next(p for p in result.to_dict()["table"] if p["name"] == "cte_link3")
    assert entry["unit"] == "ppm/K" and entry["role"] == "fixed"
    assert result.to_dict()["temperatures_c"] == [25.0] * 7


def test_model_and_free_names_are_checked() -> None:
    nominal, truth = arm("paper")
    q, ref, _ = data(truth, 1, 0.0)
    with pytest.raises(CalibrationError, match="unknown block"):
        identify(nominal, q, ref, model="dh+gravity")
    with pytest.raises(CalibrationError, match="unknown parameter name"):
        identify(nominal, q, ref, free=["a1", "h1_c1"])
    with pytest.raises(CalibrationError, match="link masses"):
        identify(nominal, q, ref, model="dh+compliance")
    only = identify(nominal, q, ref, free=["a2", "h2_c1", "h2_s1"], model="dh+harmonics")
    assert set(only.identified) == {"a2", "h2_c1", "h2_s1"}


def test_data_at_several_temperatures_identify_the_expansion() -> None:
    """Reference points at 20, 26 and 32 °C: the CTEs separate from the lengths."""
    from aacmm_daemon.kinematics import ObservationSet
    from aacmm_daemon.kinematics.thermal import at_uniform

    nominal = with_errors(ParameterSet.nominal(), seed=0, thermal=thermal_block())
    base = with_errors(paper_truth(), seed=3, harmonics_arcsec=5.0, thermal=thermal_block())
    true_cte = {"cte_link3": 3.0, "cte_link5": 1.0, "cte_probe": 12.0}
    truth = base.with_values(true_cte)
    rows = []
    for k, celsius in enumerate((20.0, 26.0, 32.0)):
        q = uniform_poses(40 + k, 60)
        points = ForwardModel(at_uniform(truth, celsius)).points_rad(np.radians(q))
        rows += [
            {"q_deg": a.tolist(), "xyz_mm": b.tolist(), "temperatures_c": celsius}
            for a, b in zip(q, points, strict=True)
        ]
    data = ObservationSet.from_dict({"reference_points": rows})
    assert data.reference_points.to_list()[0]["temperatures_c"] == [20.0]
    result = identify(nominal, observations=data, model="dh+harmonics+thermal")
    assert {"cte_link3", "cte_link5", "cte_probe"} <= set(result.identified)
    # theta6 and alpha6 are held at nominal and the lengths absorb their 0.1° (eq. 7-8): exact
    # at one temperature, a part in 10^5 of the expansion apart across 12 K.
    assert result.to_dict()["residuals"]["after"]["distance"]["max_mm"] < 1e-4
    for name, value in true_cte.items():
        assert result.parameters.value(name) == pytest.approx(value, abs=1e-3)
    one = identify(nominal, observations={"reference_points": rows[:60]}, model="dh+thermal")
    assert "cte_link3" in one.fixed
