"""The probe direction (`ijk`) against the probe pose of the matrix formulation."""

from __future__ import annotations

import numpy as np
import pytest

from aacmm_daemon.kinematics import ParameterSet, paper_truth, probe_poses
from aacmm_daemon.kinematics.probe_axis import AXIS_EXTRA, AxisModel, probe_axis, unit_axis


def _poses(n: int) -> np.ndarray:
    return np.random.default_rng(1234).uniform(-180.0, 180.0, size=(n, 6))


@pytest.mark.parametrize("axis", [None, (0.0, 0.0, 1.0), (1.0, 2.0, -0.5)])
def test_ijk_is_minus_the_rotated_axis(axis: tuple[float, float, float] | None) -> None:
    params = paper_truth()
    if axis is not None:
        params = params.with_extras(**{AXIS_EXTRA: list(axis)})
    q = _poses(50)
    rotation = probe_poses(params, q)[:, :3, :3]
    expected = -(rotation @ np.asarray(probe_axis(params)))
    model = AxisModel(params)
    batched = model.ijk_rad(np.radians(q))
    scalar = np.array([model.ijk_deg(row) for row in q.tolist()])
    np.testing.assert_allclose(batched, expected, atol=1e-12)
    np.testing.assert_allclose(scalar, expected, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(batched, axis=1), 1.0, atol=1e-12)


def test_default_ijk_points_from_the_tip_towards_the_flange() -> None:
    """With the nominal probe along frame 6's z, ijk points from the tip back to joint 6."""
    params = ParameterSet.nominal()
    q = _poses(10)
    pose = probe_poses(params, q)
    flange = pose[:, :3, 3] - pose[:, :3, :3] @ np.asarray(params.probe_mm)
    towards = flange - pose[:, :3, 3]
    towards /= np.linalg.norm(towards, axis=1)[:, None]
    np.testing.assert_allclose(AxisModel(params).ijk_rad(np.radians(q)), towards, atol=1e-12)


def test_bad_axes_are_refused() -> None:
    with pytest.raises(ValueError):
        unit_axis((0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        unit_axis((1.0, float("nan"), 0.0))
    assert unit_axis((0.0, 3.0, 4.0)) == pytest.approx((0.0, 0.6, 0.8))


def test_compensation_gives_every_point_its_direction() -> None:
    """Batched path, scalar path and trigger path agree with the pose's rotation."""
    from aacmm_daemon.driver import ActiveModel, Compensator
    from firmware_protocol import SAMPLE_RECORD

    cpr = 1 << 24
    params = paper_truth().with_extras(**{AXIS_EXTRA: [0.0, 1.0, 1.0]})
    active = ActiveModel.build(3, params)
    compensator = Compensator((cpr,) * 6)
    for n in (3, 200):  # below and above the scalar path's limit
        records = np.zeros(n, dtype=SAMPLE_RECORD)
        records["counts"] = np.random.default_rng(n).integers(0, cpr, size=(n, 6))
        batch, refused = compensator.batch(records, np.zeros(n, np.int64), np.zeros(n), active)
        assert batch is not None and refused == 0
        rotation = probe_poses(params, batch.q_deg)[:, :3, :3]
        expected = -(rotation @ np.asarray(probe_axis(params)))
        np.testing.assert_allclose(batch.ijk, expected, atol=1e-12)
        assert batch.point(1).ijk == pytest.approx(tuple(expected[1]), abs=1e-12)
        assert batch.to_dicts()[1]["ijk"] == pytest.approx(list(expected[1]), abs=1e-12)
        one = compensator.point(0, 0, 0.0, records["counts"][1].tolist(), 0, active)
        assert one is not None and one.ijk == pytest.approx(tuple(expected[1]), abs=1e-12)
