"""The seat and sphere residual blocks: Jacobians against central differences, and the motions
that the structural analysis relies on (J v = z0 x r for a turn of the arm with its seats)."""

from __future__ import annotations

import numpy as np
import pytest

from aacmm_daemon.emulator import scenarios
from aacmm_daemon.kinematics import ObservationSet, ParameterSet, probe_points
from aacmm_daemon.kinematics.jacobian import (
    INDEX,
    PARAMETER_COUNT,
    from_internal,
    internal_vector,
)
from aacmm_daemon.kinematics.observations import ReferencePoints
from aacmm_daemon.kinematics.parameters import PARAMETER_NAMES, is_angle
from aacmm_daemon.kinematics.robust import Reweighted

LENGTH_STEP, ANGLE_STEP = 1e-4, 1e-6
"""mm and rad: a µm-sized move of the probe, so that rounding (1e-13 mm) and the curvature of a
15 mm sphere both stay near 1e-9 of a column."""


def _block(scenario: scenarios.Scenario):
    (block,) = ObservationSet.from_dict(scenario.to_observation_set()).blocks()
    return block


def _numerical(block, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
    """(m, 27 + k) central differences of the weighted residuals, internal units."""
    base = internal_vector(parameters)
    columns = []
    for j, name in enumerate(PARAMETER_NAMES):
        step, ends = ANGLE_STEP if is_angle(name) else LENGTH_STEP, []
        for sign in (1.0, -1.0):
            moved = base.copy()
            moved[j] += sign * step
            ends.append(block.linearise(from_internal(parameters, moved), nuisance)[0])
        columns.append((ends[0] - ends[1]) / (2 * step))
    for j in range(nuisance.size):
        ends = []
        for sign in (1.0, -1.0):
            moved = nuisance.copy()
            moved[j] += sign * LENGTH_STEP
            ends.append(block.linearise(parameters, moved)[0])
        columns.append((ends[0] - ends[1]) / (2 * LENGTH_STEP))
    return np.column_stack(columns)


@pytest.mark.parametrize("kind", ["fixed points with distances", "spheres"])
def test_jacobian_matches_central_differences(
    kind: str, onsite: scenarios.Scenario, spheres: scenarios.Scenario, nominal: ParameterSet
) -> None:
    scenario = onsite if kind == "fixed points with distances" else spheres
    block = _block(scenario)
    # Away from any fit, so that nothing cancels: the nominal arm, artefacts moved by a mm.
    nuisance = block.nuisance_start(nominal) + np.random.default_rng(7).normal(
        0.0, 1.0, len(block.nuisance_names)
    )
    _, arm, own = block.linearise(nominal, nuisance)
    analytic = np.hstack([arm, own])
    numeric = _numerical(block, nominal, nuisance)
    scale = np.abs(analytic).max(axis=0)
    scale[scale == 0.0] = 1.0
    assert np.abs(analytic - numeric).max(axis=0) / scale == pytest.approx(0.0, abs=1e-7)
    assert np.any(own != 0.0) and analytic.shape == (block.equations, 27 + nuisance.size)


def _turn_and_scale(parameters: ParameterSet, nuisance: np.ndarray):
    xyz = nuisance.reshape(-1, 3)
    turn = np.zeros(PARAMETER_COUNT + nuisance.size)
    turn[INDEX["theta1"]] = 1.0
    turn[PARAMETER_COUNT:] = np.column_stack([-xyz[:, 1], xyz[:, 0], 0 * xyz[:, 0]]).ravel()
    scale = np.zeros_like(turn)
    scale[:PARAMETER_COUNT] = [0.0 if is_angle(n) else parameters.value(n) for n in PARAMETER_NAMES]
    scale[PARAMETER_COUNT:] = nuisance
    return turn, scale


def _motions_at_nominal(scenario: scenarios.Scenario, nominal: ParameterSet):
    """The block, its residuals, Jacobian and the turn and scale motions at the nominal arm."""
    block = _block(scenario)
    nuisance = block.nuisance_start(nominal)
    residuals, arm, own = block.linearise(nominal, nuisance)
    return (block, residuals, np.hstack([arm, own]), *_turn_and_scale(nominal, nuisance))


def test_a_turn_of_arm_and_seats_leaves_only_z0_cross_r(
    onsite: scenarios.Scenario, nominal: ParameterSet
) -> None:
    """The rigid motion is a null vector only for consistent observations: J v = z0 x r."""
    block, residuals, jacobian, turn, scale = _motions_at_nominal(onsite, nominal)
    touches = 3 * block.poses
    r = residuals[:touches].reshape(3, -1)
    expected = np.concatenate([-r[1], r[0], np.zeros(block.poses)])
    assert np.abs(r).max() > 1e-3  # nominal against the truth's touches: inconsistent
    np.testing.assert_allclose((jacobian @ turn)[:touches], expected, atol=1e-9)
    np.testing.assert_allclose((jacobian @ turn)[touches:], 0.0, atol=1e-9)
    # Scaling every length and seat reproduces the touch residuals; a bar's row sees L.
    np.testing.assert_allclose((jacobian @ scale)[:touches], residuals[:touches], atol=1e-9)
    # A bar's row sees w |X_a - X_b| = r + w L, with w = 5 µm / 1 µm (seat against length).
    lengths = 5.0 * np.array([bar.length_mm for bar in onsite.bars])
    np.testing.assert_allclose((jacobian @ scale)[touches:], residuals[touches:] + lengths)


def test_a_turn_leaves_sphere_residuals_alone_and_the_radius_fixes_scale(
    spheres: scenarios.Scenario, nominal: ParameterSet
) -> None:
    _, residuals, jacobian, turn, scale = _motions_at_nominal(spheres, nominal)
    np.testing.assert_allclose(jacobian @ turn, 0.0, atol=1e-9)
    # J v_scale = |P - C| = r + R: never zero, so the radius makes the scale observable.
    # Every sphere has the default uncertainty, which is then the unit: the weights are 1.
    radii = np.concatenate([[s.center_radius_mm] * len(s.q_deg) for s in spheres.spheres])
    np.testing.assert_allclose(jacobian @ scale, residuals + radii, atol=1e-9)


@pytest.mark.parametrize("kind", ["fixed points with distances", "spheres", "reference points"])
def test_forward_only_residuals_are_those_of_the_linearisation(
    kind: str,
    onsite: scenarios.Scenario,
    spheres: scenarios.Scenario,
    nominal: ParameterSet,
    truth: ParameterSet,
) -> None:
    """The solver judges its last step on `residuals` alone: they must be `linearise`'s, for
    every kind, with robust weights too (a different formulation: 1e-12 mm, not bitwise)."""
    rng = np.random.default_rng(8)
    if kind == "reference points":
        q = rng.uniform(-150.0, 150.0, (40, 6))
        block = ReferencePoints(q, probe_points(truth, q), rng.uniform(0.5, 2.0, 40))
    else:
        block = _block(onsite if kind == "fixed points with distances" else spheres)
    nuisance = block.nuisance_start(nominal) + rng.normal(0.0, 1.0, len(block.nuisance_names))
    weighted = Reweighted(block, rng.uniform(0.0, 1.0, block.equations))
    for each in (block, weighted):
        expected = each.linearise(nominal, nuisance)[0]
        assert np.abs(each.residuals(nominal, nuisance) - expected).max() < 1e-10
