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
