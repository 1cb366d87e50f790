"""What identify() reuses instead of recomputing gives what recomputing gives.

The Jacobian's per-thread scratch and its chunks, the kept sines of the poses, the errors a
reference block keeps (by geometry), the start the solver takes over, the report's statistics in
one pass, and the kinds as integer codes.
"""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

from aacmm_daemon.emulator import scenarios
from aacmm_daemon.kinematics import ObservationSet, ParameterSet, paper_truth, probe_points
from aacmm_daemon.kinematics import jacobian as jacobian_module
from aacmm_daemon.kinematics.diagnostics import variance_components
from aacmm_daemon.kinematics.forward import ForwardModel
from aacmm_daemon.kinematics.jacobian import internal_vector, point_jacobian
from aacmm_daemon.kinematics.observations import ReferencePoints
from aacmm_daemon.kinematics.robust import observation_groups
from aacmm_daemon.kinematics.solver import accumulate, solve
from aacmm_daemon.kinematics.statistics import paired_statistics, residual_statistics
from aacmm_daemon.kinematics.trigonometry import joint_trigonometry

from .conftest import uniform_poses

TRUTH = paper_truth()


def _one_by_one(vector: np.ndarray, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    found = [point_jacobian(vector, q_rad[k : k + 1]) for k in range(len(q_rad))]
    return np.concatenate([p for p, _ in found], axis=1), np.concatenate([j for _, j in found], 2)


def test_jacobian_in_chunks_is_the_jacobian_pose_by_pose(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(jacobian_module, "_CHUNK", 16)  # several chunks, the last one short
    q = np.radians(uniform_poses(np.random.default_rng(1), 37))
    vector = internal_vector(TRUTH)
    points, jac = point_jacobian(vector, q)
    alone_points, alone = _one_by_one(vector, q)
    assert np.array_equal(points, alone_points) and np.array_equal(jac, alone)
    assert np.allclose(points.T, ForwardModel(TRUTH).points_rad(q), atol=1e-9)


def test_each_thread_has_its_own_scratch() -> None:
    vector = internal_vector(TRUTH)
    poses = [np.radians(uniform_poses(np.random.default_rng(s), 300 + 50 * s)) for s in range(4)]
    expected = [point_jacobian(vector, q)[1] for q in poses]
    found: dict[int, bool] = {}
    start = threading.Barrier(len(poses))

    def work(k: int) -> None:
        start.wait(timeout=30)
        found[k] = all(
            np.array_equal(point_jacobian(vector, poses[k])[1], expected[k]) for _ in range(20)
        )

    threads = [threading.Thread(target=work, args=(k,)) for k in range(len(poses))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert found == dict.fromkeys(range(len(poses)), True)


def test_reference_errors_are_kept_by_geometry_not_by_object() -> None:
    rng = np.random.default_rng(3)
    q = uniform_poses(rng, 40)
    block = ReferencePoints(q, probe_points(TRUTH, q) + rng.normal(0.0, 0.01, (40, 3)))
    nominal = ParameterSet.nominal()
    first = block.errors(nominal)
    renamed = replace(nominal, extras={"name": "the same geometry"})
    assert block.errors(renamed) is first
    moved = nominal.with_values({"a2": nominal.value("a2") + 0.1})
    assert not np.allclose(block.errors(moved), first)
    assert np.array_equal(block.errors(moved), probe_points(moved, q) - block.reference_mm)
    with pytest.raises(ValueError):
        first[0, 0] = 1.0  # kept: read-only


def test_errors_a_linearisation_keeps_are_those_of_a_forward_pass() -> None:
    rng = np.random.default_rng(4)
    q = uniform_poses(rng, 30)
    block = ReferencePoints(q, probe_points(TRUTH, q))
    nominal = ParameterSet.nominal()
    residuals, _, _ = block.linearise(nominal, np.zeros(0))
    kept = block.errors(nominal)
    assert np.allclose(kept, probe_points(nominal, q) - block.reference_mm, atol=1e-9)
    assert np.array_equal(kept.T.reshape(-1), residuals)


def test_solve_takes_over_the_start_and_finds_the_same_optimum() -> None:
    rng = np.random.default_rng(5)
    q = uniform_poses(rng, 60)
    block = ReferencePoints(q, probe_points(TRUTH, q) + rng.normal(0.0, 0.005, (60, 3)))
    nominal = ParameterSet.nominal()
    kept = [i for i in range(27) if i not in (17, 23, 24, 25)]
    start = [block.linearise(nominal, np.zeros(0))]
    given = solve([block], nominal, kept, initial=start, summed=accumulate(start))
    assert start == []  # emptied: its Jacobians are freed once the solver moves on
    fresh = solve([block], nominal, kept)
    assert given.converged and fresh.converged
    assert given.parameters == fresh.parameters and given.cost == fresh.cost


def test_paired_statistics_are_each_set_alone() -> None:
    rng = np.random.default_rng(6)
    before, after = rng.normal(0.0, 1.0, (50, 3)), rng.normal(0.0, 0.01, (50, 3))
    pair = paired_statistics(before, np.asfortranarray(after))
    assert pair == (residual_statistics(before), residual_statistics(after))
    alone = residual_statistics(after)
    assert alone["distance"]["max_mm"] == pytest.approx(np.linalg.norm(after, axis=1).max())
    assert alone["x"]["std_mm"] == pytest.approx(np.std(after[:, 0], ddof=1), rel=1e-13)
    assert alone["z"]["rms_mm"] == pytest.approx(np.sqrt(np.mean(after[:, 2] ** 2)), rel=1e-13)
    assert alone["y"]["max_mm"] == after[np.argmax(np.abs(after[:, 1])), 1]
    one = residual_statistics(np.array([[0.1, -0.2, 0.3]]))
    assert one["x"]["std_mm"] == 0.0 and one["y"]["max_mm"] == -0.2


def test_kind_codes_follow_the_kinds_in_order_of_appearance() -> None:
    rng = np.random.default_rng(7)
    placements = (((700.0, 0.0, 50.0), (0.0, 1.0, 0.0)), ((500.0, 200.0, 150.0), (0.0, 0.6, 0.8)))
    layout = scenarios.onsite_layout(TRUTH, rng, bar_placements=placements, bar_touches=4)
    document = layout.to_observation_set()
    q = uniform_poses(rng, 5)
    points = probe_points(TRUTH, q)
    document["reference_points"] = [
        {"q_deg": a.tolist(), "xyz_mm": b.tolist()} for a, b in zip(q, points, strict=True)
    ]
    blocks = ObservationSet.coerce(document).blocks()
    groups = observation_groups(blocks)
    assert set(groups.kinds) == {"seat", "length", "reference"}
    assert list(groups.kinds) == list(dict.fromkeys(groups.kind))
    assert [groups.kinds[c] for c in groups.code] == list(groups.kind)
    assert groups.rejectable.tolist() == [k != "length" for k in groups.kind]
    residuals = np.random.default_rng(8).normal(0.0, 0.01, groups.rows.size)
    weights = np.ones(groups.rows.size)
    components = variance_components(
        residuals, weights, {"seat": 3.0, "length": 0.5, "reference": 2.0}, groups, 0.01, {}
    )
    for component in components:
        mine = np.array(groups.kind)[groups.rows] == component.kind
        assert component.rows == int(np.count_nonzero(mine))
        assert component.chi_square == pytest.approx(float(np.sum((residuals[mine] / 0.01) ** 2)))
        if component.p_value is not None:
            below = chi2.cdf(component.chi_square, component.redundancy)
            assert component.p_value == pytest.approx(min(1.0, 2.0 * min(below, 1.0 - below)))


def test_kept_sines_follow_the_poses_by_value() -> None:
    q = np.radians(uniform_poses(np.random.default_rng(9), 25))
    cos_q, sin_q = joint_trigonometry(q)
    assert np.array_equal(cos_q, np.cos(q.T)) and np.array_equal(sin_q, np.sin(q.T))
    assert joint_trigonometry(q.copy())[0] is cos_q  # equal poses: the kept ones
    changed = q.copy()
    changed[3, 2] += 1e-9
    assert np.array_equal(joint_trigonometry(changed)[1], np.sin(changed.T))
    model = ForwardModel(TRUTH)
    by_sum = model.points_trig(*joint_trigonometry(q), out=np.empty((25, 3)))
    assert model.plain and np.allclose(by_sum, model.points_rad(q), rtol=0.0, atol=1e-11)
