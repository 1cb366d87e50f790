"""The error-model blocks: documents, forward kinematics against an independent formulation,
the Jacobian against central differences."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from aacmm_daemon.kinematics import ForwardModel, ParameterSet, paper_truth, probe_poses
from aacmm_daemon.kinematics.error_model import (
    EXTENSION_NAMES,
    GRAVITY_M_S2,
    ErrorModelError,
    parse_model,
)
from aacmm_daemon.kinematics.error_scenarios import thermal_block, with_errors
from aacmm_daemon.kinematics.jacobian import probe_jacobian
from aacmm_daemon.kinematics.parameters import ParameterSetError
from aacmm_daemon.kinematics.thermal import at_temperatures


def full_arm(k: float = 20.0) -> ParameterSet:
    return with_errors(
        paper_truth(),
        seed=4,
        harmonics_arcsec=30.0,
        compliance_urad_per_nm=k,
        thermal=thermal_block(),
        excess_k=5.0,
    )


def test_document_round_trip_keeps_model_dh() -> None:
    arm = at_temperatures(full_arm(), [21.0, 22.5, 23.0, 24.0, 25.0, 26.0])
    document = json.loads(json.dumps(arm.to_dict()))
    assert document["model"] == "dh"
    assert set(document) >= {"harmonics", "compliance", "thermal"}
    again = ParameterSet.from_dict(document)
    assert again == arm
    assert again.names[27:] == EXTENSION_NAMES
    assert again.terms.thermal is not None
    # One sensor per joint; the probe reads the last one.
    assert again.terms.thermal.temperatures_c == (21.0, 22.5, 23.0, 24.0, 25.0, 26.0, 26.0)


def test_materials_and_defaults() -> None:
    document = {
        **ParameterSet.nominal().to_dict(),
        "thermal": {
            "materials": {"tube": 1.5},
            "links": [{"material": "aluminium"}] * 2 + [{"material": "tube"}] * 4,
        },
        "harmonics": {"joints": [{"c1_deg": 0.001}] + [{}] * 5},
    }
    arm = ParameterSet.from_dict(document)
    assert arm.value("cte_link1") == pytest.approx(23.1)
    assert arm.value("cte_link3") == 1.5
    assert arm.value("cte_probe") == 0.0
    assert arm.value("h1_c1") == 0.001
    assert arm.value("h2_s2") == 0.0


@pytest.mark.parametrize(
    ("block", "value", "message"),
    [
        ("harmonics", {"joints": [{}] * 5}, "harmonics.joints: expected a list of 6"),
        ("harmonics", {"joints": [{"c1_deg": "x"}] + [{}] * 5}, "expected a number"),
        ("compliance", {"joints": [{"mass_kg": -1}] + [{}] * 5}, "must not be negative"),
        ("compliance", {"joints": [{}] * 6, "gravity": [0, 0, 0]}, "gravity"),
        ("thermal", {"links": [{"material": "gold"}] * 6}, "unknown material 'gold'"),
        ("thermal", {"links": [{"sensor": -1}] * 6}, "sensor index"),
    ],
)
def test_bad_blocks_are_refused_with_the_place(block: str, value: object, message: str) -> None:
    with pytest.raises(ParameterSetError, match=message):
        ParameterSet.from_dict({**ParameterSet.nominal().to_dict(), block: value})


def test_terms_of_missing_blocks_name_the_block() -> None:
    with pytest.raises(ParameterSetError, match="'harmonics' block"):
        ParameterSet.nominal().value("h3_c1")
    assert parse_model("dh+thermal+harmonics") == ("harmonics", "thermal")
    for bad in ("harmonics", "dh+gravity", ""):
        with pytest.raises(ErrorModelError):
            parse_model(bad)


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def independent_point(arm: ParameterSet, q_deg: np.ndarray) -> np.ndarray:
    """4x4 matrices, the harmonic formula, scaled lengths, base-frame moments by cross products."""
    terms = arm.terms
    thermal = terms.thermal
    factors = np.ones(7)
    if thermal is not None and thermal.temperatures_c is not None:
        excess = np.array(thermal.temperatures_c) - thermal.reference_c
        factors = 1 + 1e-6 * np.array(thermal.cte_ppm_per_k) * excess
    a = np.array(arm.a_mm) * factors[:6]
    d = np.array(arm.d_mm) * factors[:6]
    probe = np.array(arm.probe_mm) * factors[6]
    q = np.radians(q_deg)
    if terms.harmonics is not None:
        c = np.radians(np.array(terms.harmonics.coefficients_deg))
        q = q + (
            c[:, 0] * np.cos(q)
            + c[:, 1] * np.sin(q)
            + c[:, 2] * np.cos(2 * q)
            + c[:, 3] * np.sin(2 * q)
        )
    theta, alpha = np.radians(arm.theta_deg), np.radians(arm.alpha_deg)

    def chain(angles: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        frames = [np.eye(4)]
        for i in range(6):
            frames.append(frames[-1] @ _dh(angles[i] + theta[i], d[i], a[i], alpha[i]))
        tip = frames[-1][:3, :3] @ probe + frames[-1][:3, 3]
        return frames, tip

    frames, tip = chain(q)
    compliance = terms.compliance
    if compliance is not None:
        g = np.array(compliance.gravity) * GRAVITY_M_S2
        bodies = [
            ((frames[j][:3, 3] + frames[j + 1][:3, 3]) / 2, compliance.masses_kg[j], j)
            for j in range(6)
        ] + [(tip, compliance.probe_mass_kg, 6)]
        deflection = np.zeros(6)
        for i in range(6):
            axis, origin = frames[i][:3, 2], frames[i][:3, 3]
            moment = sum(
                np.cross((c - origin) / 1000.0, m * g) @ axis for c, m, j in bodies if j >= i
            )
            deflection[i] = 1e-6 * compliance.k_urad_per_nm[i] * moment
        _, tip = chain(q + deflection)
    return tip


@pytest.mark.parametrize("k", [0.0, 20.0, 150.0])
def test_forward_matches_an_independent_formulation(k: float, poses) -> None:
    arm = full_arm(k)
    q = poses(40, 31)
    expected = np.array([independent_point(arm, row) for row in q])
    model = ForwardModel(arm)
    assert np.abs(model.points_rad(np.radians(q)) - expected).max() < 1e-9
    assert np.abs(np.array([model.point_deg(row) for row in q[:5]]) - expected[:5]).max() < 1e-9
    assert np.abs(probe_poses(arm, q)[:, :3, 3] - expected).max() < 1e-9


def test_every_block_moves_the_probe(poses) -> None:
    q = poses(20, 5)
    rigid = ForwardModel(paper_truth()).points_rad(np.radians(q))
    for arm in (
        with_errors(paper_truth(), seed=1, harmonics_arcsec=5.0),
        with_errors(paper_truth(), seed=1, compliance_urad_per_nm=20.0),
        with_errors(paper_truth(), seed=1, thermal=thermal_block(), excess_k=5.0),
    ):
        moved = np.linalg.norm(ForwardModel(arm).points_rad(np.radians(q)) - rigid, axis=1)
        assert 1e-3 < moved.max() < 1.0


STEPS = {"deg": 1e-5, "mm": 1e-5, "urad/N·m": 1.0, "ppm/K": 1.0}


def central_differences(arm: ParameterSet, q: np.ndarray) -> np.ndarray:
    from aacmm_daemon.kinematics.forward import probe_points
    from aacmm_daemon.kinematics.parameters import external_unit

    columns = []
    for name in arm.names:
        step = STEPS[external_unit(name)]
        up = probe_points(arm.offset({name: step}), q)
        down = probe_points(arm.offset({name: -step}), q)
        columns.append((up - down) / (2 * step))
    return np.stack(columns, axis=-1)


def test_jacobian_of_every_block_matches_central_differences(poses) -> None:
    arm = full_arm(k=0.0)  # compliance present, no deflection: every column exact
    q = poses(25, 9)
    analytic = probe_jacobian(arm, q, arm.names)
    numeric = central_differences(arm, q)
    scale = np.maximum(np.abs(numeric).max(axis=(0, 1)), 1e-3)
    error = np.abs(analytic - numeric).max(axis=(0, 1)) / scale
    assert error.max() < 1e-6, dict(zip(arm.names, error, strict=True))


def test_jacobian_under_deflection_within_the_stated_approximation(poses) -> None:
    """The DH columns (and the CTEs, which act through the lengths) leave out k dM/dp
    (model_jacobian.py); the stiffness columns stay exact."""
    arm = full_arm(k=20.0)
    q = poses(25, 10)
    analytic = probe_jacobian(arm, q, arm.names)
    numeric = central_differences(arm, q)
    scale = np.maximum(np.abs(numeric).max(axis=(0, 1)), 1e-3)
    error = dict(zip(arm.names, np.abs(analytic - numeric).max(axis=(0, 1)) / scale, strict=True))
    assert max(error.values()) < 5e-3
    assert max(v for n, v in error.items() if n.startswith("k")) < 1e-5


def test_temperature_scales_lengths_only_where_the_block_says(poses) -> None:
    arm = with_errors(paper_truth(), seed=1, thermal=thermal_block(), excess_k=0.0)
    warm = at_temperatures(arm, [30.0] * 6)
    q = poses(5, 2)
    assert np.allclose(
        ForwardModel(arm).points_rad(np.radians(q)), probe_poses(paper_truth(), q)[:, :3, 3]
    )
    grown = np.linalg.norm(ForwardModel(warm).points_rad(np.radians(q)), axis=1)
    assert np.all(grown > np.linalg.norm(ForwardModel(arm).points_rad(np.radians(q)), axis=1))
    assert replace(warm, terms=replace(warm.terms, thermal=None)) == replace(
        arm, terms=replace(arm.terms, thermal=None)
    )


def test_length_bars_expand_with_their_temperature() -> None:
    from aacmm_daemon.kinematics import CalibrationError, DistanceObservation

    bar = DistanceObservation(("a", "b"), 600.0, None, 11.5, 25.0)
    assert bar.effective_length_mm == pytest.approx(600.0 * (1 + 11.5e-6 * 5))
    assert bar.to_dict() == {
        "between": ["a", "b"],
        "length_mm": 600.0,
        "cte_ppm_per_k": 11.5,
        "temperature_c": 25.0,
    }
    assert DistanceObservation(("a", "b"), 600.0).effective_length_mm == 600.0
    with pytest.raises(CalibrationError, match="temperature_c"):
        DistanceObservation(("a", "b"), 600.0, None, 11.5, 300.0)
