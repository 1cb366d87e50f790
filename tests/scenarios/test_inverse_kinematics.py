"""Inverse kinematics: Jacobian, convergence, diversity of articulations, and refusals."""

from __future__ import annotations

import numpy as np
import pytest

from aacmm_daemon.kinematics import ParameterSet, paper_truth, probe_points
from aacmm_daemon.kinematics.inverse import (
    Approach,
    InverseKinematicsError,
    articulations,
    joint_spread_deg,
    position_jacobian,
    probe_axes,
    smallest_singular_values,
    solve,
    wrap_deg,
)


def random_geometry(seed: int) -> ParameterSet:
    """A 6-joint arm that is not the paper's: other lengths, twists, offsets and probe."""
    rng = np.random.default_rng(seed)
    return ParameterSet(
        a_mm=tuple(rng.uniform(0.0, 120.0, 6)),
        d_mm=(
            300.0,
            *rng.uniform(-40.0, 40.0, 1),
            650.0,
            *rng.uniform(-40.0, 40.0, 1),
            420.0,
            20.0,
        ),
        theta_deg=tuple(rng.uniform(-30.0, 30.0, 6)),
        alpha_deg=tuple(rng.choice([-90.0, 90.0], 6) + rng.uniform(-5.0, 5.0, 6)),
        probe_mm=(*rng.uniform(-15.0, 15.0, 2), 120.0),
    )


GEOMETRIES = {"paper truth": paper_truth(), "random arm": random_geometry(7)}


@pytest.mark.parametrize("name", GEOMETRIES)
def test_position_jacobian_matches_central_differences(name: str) -> None:
    parameters = GEOMETRIES[name]
    q = np.random.default_rng(1).uniform(-180.0, 180.0, (5, 6))
    jacobian = position_jacobian(parameters, q)
    step = 1e-6  # radians
    for i in range(6):
        delta = np.zeros(6)
        delta[i] = np.degrees(step)
        numeric = (probe_points(parameters, q + delta) - probe_points(parameters, q - delta)) / (
            2.0 * step
        )
        np.testing.assert_allclose(jacobian[:, :, i], numeric, atol=1e-5)


def test_wrap_is_half_open_at_minus_180() -> None:
    np.testing.assert_array_equal(
        wrap_deg(np.array([180.0, -180.0, 190.0, -190.0, 540.0, 0.0])),
        [180.0, 180.0, -170.0, 170.0, 180.0, 0.0],
    )


@pytest.mark.parametrize("name", GEOMETRIES)
def test_solve_converges_to_1e_10_mm_from_random_starts(name: str) -> None:
    parameters = GEOMETRIES[name]
    rng = np.random.default_rng(2)
    target = probe_points(parameters, rng.uniform(-120.0, 120.0, 6))[0]
    solution = solve(parameters, target, rng.uniform(-180.0, 180.0, (40, 6)))
    assert solution.converged.mean() > 0.9
    reached = probe_points(parameters, solution.q_deg[solution.converged])
    assert np.abs(reached - target).max() < 1e-10
    assert np.all(solution.q_deg > -180.0) and np.all(solution.q_deg <= 180.0)


def test_solve_with_a_fixed_probe_axis() -> None:
    parameters = paper_truth()
    axis = np.array([0.3, -0.2, -1.0])
    rng = np.random.default_rng(3)
    solution = solve(parameters, [750.0, 100.0, 50.0], rng.uniform(-180, 180, (30, 6)), axis=axis)
    good = solution.q_deg[solution.converged]
    assert len(good) >= 5
    np.testing.assert_allclose(
        probe_axes(parameters, good),
        np.tile(axis / np.linalg.norm(axis), (len(good), 1)),
        atol=1e-10,
    )


@pytest.mark.parametrize("name", GEOMETRIES)
def test_articulations_are_different_well_conditioned_and_exact(name: str) -> None:
    parameters = GEOMETRIES[name]
    rng = np.random.default_rng(4)
    target = probe_points(parameters, rng.uniform(-100.0, 100.0, 6))[0]
    q = articulations(parameters, target, 16, rng, min_spread_deg=20.0, min_sigma_mm=40.0)
    assert q.shape == (16, 6)
    assert np.abs(probe_points(parameters, q) - target).max() < 1e-10
    spread = joint_spread_deg(q[:, None, :], q[None, :, :])
    assert spread[~np.eye(16, dtype=bool)].min() >= 20.0
    assert smallest_singular_values(parameters, q).min() >= 40.0
    # Genuinely diverse: the elbow (joint 3) and wrist (joint 5) take widely different angles.
    assert np.ptp(q[:, 2]) > 90.0 and np.ptp(q[:, 4]) > 90.0


def test_articulations_respect_the_approach_cone() -> None:
    parameters = paper_truth()
    rng = np.random.default_rng(5)
    q = articulations(
        parameters,
        np.array([700.0, -200.0, 0.0]),
        12,
        rng,
        approach=Approach((0.0, 0.0, -2.0), 30.0),
    )
    tilt = np.degrees(np.arccos(-probe_axes(parameters, q)[:, 2]))
    assert tilt.max() <= 30.0 + 1e-9


def test_same_seed_gives_the_same_articulations() -> None:
    target = np.array([600.0, 200.0, 100.0])
    first = articulations(paper_truth(), target, 6, np.random.default_rng(9))
    second = articulations(paper_truth(), target, 6, np.random.default_rng(9))
    np.testing.assert_array_equal(first, second)


def test_unreachable_target_is_refused_with_the_reach() -> None:
    with pytest.raises(InverseKinematicsError, match="reaches at most"):
        articulations(paper_truth(), np.array([3000.0, 0.0, 0.0]), 3, np.random.default_rng(0))


def test_target_just_beyond_the_true_reach_reports_the_nearest_approach() -> None:
    # Inside the crude link-length bound but outside what the chain can stretch to.
    with pytest.raises(InverseKinematicsError, match="out of reach"):
        articulations(
            paper_truth(),
            np.array([1450.0, 0.0, 376.0]),
            2,
            np.random.default_rng(0),
            max_attempts=64,
        )


def test_too_many_articulations_for_the_spread_is_explained() -> None:
    with pytest.raises(InverseKinematicsError, match="sufficiently different"):
        articulations(
            paper_truth(),
            np.array([700.0, 0.0, 0.0]),
            6,
            np.random.default_rng(0),
            approach=Approach((0.0, 0.0, -1.0), 0.0),
            min_spread_deg=170.0,
            max_attempts=200,
        )


@pytest.mark.parametrize("bad", [[np.nan, 0.0, 0.0], [1.0, 2.0]])
def test_bad_targets_are_refused(bad: list[float]) -> None:
    with pytest.raises(InverseKinematicsError, match="target"):
        articulations(paper_truth(), np.array(bad), 2, np.random.default_rng(0))


def with_ranges(parameters: ParameterSet, ranges: list[list[float]]) -> ParameterSet:
    return ParameterSet.from_dict({**parameters.to_dict(), "joint_ranges_deg": ranges})


def test_articulations_stay_within_the_arms_joint_ranges() -> None:
    """An arm's stops (its `joint_ranges_deg`) hold for every articulation, each angle given as
    in its range (joint 5's [0, 300] is not wrapped to ±180)."""
    ranges = [[-170, 170], [-90, 30], [-150, 150], [10, 200], [0, 300], [-180, 180]]
    arm = with_ranges(paper_truth(), ranges)
    target = np.array([650.0, 250.0, 300.0])
    poses = articulations(arm, target, 12, np.random.default_rng(3))
    low, high = np.array(ranges, dtype=float).T
    assert np.all((poses >= low) & (poses <= high))
    assert np.abs(probe_points(arm, poses) - target).max() < 1e-8


def test_a_target_reachable_only_beyond_the_stops_is_refused_as_such() -> None:
    """Shoulder, elbow and wrist held within ±5° of straight: the arm can reach a point 500 mm
    from its shoulder only by bending beyond its stops, and the refusal says so."""
    ranges = [[-180, 180], [-5, 5], [-180, 180], [-5, 5], [-180, 180], [-180, 180]]
    arm = with_ranges(paper_truth(), ranges)
    with pytest.raises(InverseKinematicsError, match="out of reach within the arm's joint ranges"):
        articulations(arm, np.array([500.0, 0.0, 376.0]), 3, np.random.default_rng(1))
