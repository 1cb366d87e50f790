"""Compensation: counts to wrapped angles, vectorised and scalar paths, encoder errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from aacmm_daemon.driver import ActiveModel, CompensationError, Compensator
from aacmm_daemon.kinematics import ParameterSet, paper_truth, probe_points
from firmware_protocol import SAMPLE_RECORD

CPR = 1 << 24


def records(counts: np.ndarray, flags: np.ndarray | None = None) -> np.ndarray:
    n = counts.shape[0]
    out = np.zeros(n, dtype=SAMPLE_RECORD)
    out["seq"] = np.arange(n) & 0xFF
    out["time"] = np.arange(n) * 1000
    out["counts"] = counts
    out["flags"] = 0 if flags is None else flags
    return out


def compute(compensator: Compensator, rec: np.ndarray, active: ActiveModel):
    n = rec.shape[0]
    return compensator.batch(rec, np.arange(n, dtype=np.int64), np.zeros(n), active)


def test_angles_wrap_to_the_half_open_interval() -> None:
    compensator = Compensator((CPR,) * 6)
    counts = np.array([[0, CPR // 2, CPR // 2 + 1, CPR - 1, CPR // 4, 3 * CPR // 4]])
    q = compensator.joint_angles(counts)[0]
    assert q[0] == 0.0
    assert q[1] == 180.0
    assert -180.0 < q[2] < -179.9999
    assert -1e-4 < q[3] < 0.0
    assert q[4] == 90.0 and q[5] == -90.0


def test_counts_per_rev_may_differ_per_joint() -> None:
    cpr = (3600, 7200, 36000, 1000, 4096, 10_000)
    compensator = Compensator(cpr)
    counts = np.array([[900, 7200 + 1800, 18000, 750, 1024, 2500]])
    assert compensator.joint_angles(counts)[0].tolist() == [90.0, 90.0, 180.0, -90.0, 90.0, 90.0]


@pytest.mark.parametrize("n", [1, 3, 12, 13, 500])
def test_points_equal_probe_points_on_both_paths(n: int) -> None:
    rng = np.random.default_rng(n)
    counts = rng.integers(0, CPR, size=(n, 6))
    active = ActiveModel.build(9, paper_truth())
    batch, refused = compute(Compensator((CPR,) * 6), records(counts), active)
    assert refused == 0 and len(batch) == n and batch.parameter_set_id == 9
    q = counts / CPR * 360.0
    q[q > 180.0] -= 360.0
    np.testing.assert_allclose(batch.q_deg, q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch.xyz_mm, probe_points(paper_truth(), q), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(batch.counts, counts)


@pytest.mark.parametrize("n", [3, 500])
def test_a_set_that_overflows_gives_non_finite_points_without_warnings(n: int) -> None:
    """The stream and the API refuse and count such points; numpy need not warn per batch."""
    document = paper_truth().to_dict()
    for joint in document["joints"][:3]:
        joint["a_mm"] = joint["d_mm"] = 1.7e308
    active = ActiveModel.build(2, ParameterSet.from_dict(document))
    counts = np.random.default_rng(n).integers(0, CPR, size=(n, 6))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        batch, _ = compute(Compensator((CPR,) * 6), records(counts), active)
    assert not np.isfinite(batch.xyz_mm).all()


def test_encoder_error_frames_yield_no_point() -> None:
    counts = np.arange(60).reshape(10, 6) * 1000
    flags = np.zeros(10, dtype=np.uint16)
    flags[[2, 7]] = 1 << 10
    flags[5] = 1 << 13
    flags[6] = 0x0007  # probe and buttons are not errors
    active = ActiveModel.build(1, paper_truth())
    for scalar_max in (0, 100):
        compensator = Compensator((CPR,) * 6, scalar_max=scalar_max)
        batch, refused = compute(compensator, records(counts, flags), active)
        assert refused == 3
        assert batch.seq.tolist() == [0, 1, 3, 4, 6, 8, 9]
        assert batch.device_time_us.tolist() == [0, 1, 3, 4, 6, 8, 9]
        assert batch.flags.tolist() == [0, 0, 0, 0, 7, 0, 0]
    all_bad = records(counts[:2], np.full(2, 1 << 8, dtype=np.uint16))
    assert compute(Compensator((CPR,) * 6), all_bad, active) == (None, 2)


def test_a_single_point_for_a_trigger() -> None:
    compensator = Compensator((CPR,) * 6)
    active = ActiveModel.build(4, paper_truth())
    counts = (CPR // 8, CPR // 3, 5, CPR - 5, CPR // 2, 0)
    point = compensator.point(17, 123, 4.5, counts, 1, active)
    q = compensator.joint_angles(np.array([counts]))
    assert point.q_deg == tuple(q[0])
    expected = probe_points(paper_truth(), q)[0]
    assert np.allclose((point.x_mm, point.y_mm, point.z_mm), expected, rtol=0, atol=1e-9)
    assert (point.seq, point.device_time_us, point.parameter_set_id, point.flags) == (17, 123, 4, 1)
    assert compensator.point(17, 123, 4.5, counts, 1 | (1 << 9), active) is None


@pytest.mark.parametrize("cpr", [(CPR,) * 5, (CPR, CPR, CPR, CPR, CPR, 0)])
def test_broken_counts_per_rev_is_refused(cpr: tuple[int, ...]) -> None:
    with pytest.raises(CompensationError, match="counts per revolution"):
        Compensator(cpr)
