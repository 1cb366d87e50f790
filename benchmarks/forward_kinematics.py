"""Forward-kinematics throughput against a naive 4x4-matrix numpy implementation, same run.

Batched: probe_points over 1,000,000 poses (degrees in, mm out) on one core, against building
eq. (1)'s six (N, 4, 4) matrices and multiplying them. Single pose: ForwardModel.point_deg (the
real-time path) against the same 4x4 product for one pose. Also the analytic Jacobian's rate,
and the cost of each error-model block (harmonics, compliance, thermal, all three) as a ratio
to the plain DH model, batched, single pose and Jacobian.

    python benchmarks/forward_kinematics.py
"""

from __future__ import annotations

import os
import timeit

import numpy as np

from aacmm_daemon.kinematics import ForwardModel, ParameterSet, paper_truth, probe_points
from aacmm_daemon.kinematics.error_scenarios import thermal_block, with_errors
from aacmm_daemon.kinematics.jacobian import internal_vector, point_jacobian
from aacmm_daemon.kinematics.model_jacobian import model_jacobian

BATCH = 1_000_000
SINGLE = 200_000


def naive_points(parameters: ParameterSet, q_deg: np.ndarray) -> np.ndarray:
    """Eq. (1)-(3) as written: T_06 = T_01 ... T_56 as (N, 4, 4) products, P = T_06 [p, 1]."""
    n = q_deg.shape[0]
    total = np.broadcast_to(np.eye(4), (n, 4, 4))
    for i in range(6):
        phi = np.radians(q_deg[:, i] + parameters.theta_deg[i])
        alpha = np.radians(parameters.alpha_deg[i])
        c, s, ca, sa = np.cos(phi), np.sin(phi), np.cos(alpha), np.sin(alpha)
        t = np.zeros((n, 4, 4))
        t[:, 0, 0], t[:, 0, 1], t[:, 0, 2], t[:, 0, 3] = c, -s * ca, s * sa, parameters.a_mm[i] * c
        t[:, 1, 0], t[:, 1, 1], t[:, 1, 2], t[:, 1, 3] = s, c * ca, -c * sa, parameters.a_mm[i] * s
        t[:, 2, 1], t[:, 2, 2], t[:, 2, 3], t[:, 3, 3] = sa, ca, parameters.d_mm[i], 1.0
        total = total @ t
    return total[:, :3, :3] @ np.asarray(parameters.probe_mm) + total[:, :3, 3]


def naive_point(parameters: ParameterSet, q_deg: list[float]) -> np.ndarray:
    return naive_points(parameters, np.asarray([q_deg]))[0]


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    truth = paper_truth()
    rng = np.random.default_rng(0)
    q = 180.0 - rng.uniform(0.0, 360.0, (BATCH, 6))
    ours = min(timeit.repeat(lambda: probe_points(truth, q), number=1, repeat=5))
    chunk = q[:100_000]
    theirs = min(timeit.repeat(lambda: naive_points(truth, chunk), number=1, repeat=3)) * (
        BATCH / len(chunk)
    )
    agree = np.abs(probe_points(truth, chunk) - naive_points(truth, chunk)).max()
    print(
        f"batched probe_points: {BATCH / ours / 1e6:.2f} M poses/s on one core; naive 4x4: "
        f"{BATCH / theirs / 1e6:.3f} M poses/s; ratio {theirs / ours:.1f}x "
        f"(max difference {agree:.1e} mm)"
    )

    model = ForwardModel(truth)
    pose = [12.5, -40.0, 75.0, 10.0, -30.0, 5.0]
    single = (
        min(
            timeit.repeat(
                lambda: [model.point_deg(pose) for _ in range(SINGLE)], number=1, repeat=3
            )
        )
        / SINGLE
    )
    naive = min(
        timeit.repeat(
            lambda: [naive_point(truth, pose) for _ in range(SINGLE // 20)], number=1, repeat=3
        )
    ) / (SINGLE // 20)
    print(
        f"single pose ForwardModel.point_deg: {single * 1e6:.2f} µs; naive 4x4 numpy: "
        f"{naive * 1e6:.1f} µs; ratio {naive / single:.0f}x"
    )

    vector, q_rad = internal_vector(truth), np.radians(q[:100_000])
    jac = min(timeit.repeat(lambda: point_jacobian(vector, q_rad), number=1, repeat=3))
    print(f"analytic Jacobian (27 columns): {len(q_rad) / jac / 1e6:.2f} M poses/s")
    block_costs(truth, q)


def _paired(base: object, other: object, repeat: int = 7) -> tuple[float, float]:
    """Best times of two calls timed alternately, so that a busy machine slows both alike."""
    times: tuple[list[float], list[float]] = ([], [])
    for _ in range(repeat):
        for call, found in zip((base, other), times, strict=True):
            found.append(min(timeit.repeat(call, number=1, repeat=1)))  # type: ignore[arg-type]
    return min(times[0]), min(times[1])


def block_costs(truth: ParameterSet, q: np.ndarray) -> None:
    """Each error-model block's cost against the plain DH model, timed alternately with it."""
    full = {"harmonics_arcsec": 10.0, "compliance_urad_per_nm": 20.0}
    arms = {
        "harmonics": with_errors(truth, seed=1, harmonics_arcsec=10.0),
        "compliance": with_errors(truth, seed=1, compliance_urad_per_nm=20.0),
        "thermal": with_errors(truth, seed=1, thermal=thermal_block(), excess_k=5.0),
        "all three": with_errors(truth, seed=1, thermal=thermal_block(), excess_k=5.0, **full),
    }
    q_rad = np.radians(q[:200_000])
    small = q_rad[:50_000]
    pose = [12.5, -40.0, 75.0, 10.0, -30.0, 5.0]
    base_model = ForwardModel(truth)
    print("error-model blocks, each timed alternately with plain DH (best of 7):")
    for name, arm in arms.items():
        model = ForwardModel(arm)
        dh, batched = _paired(
            lambda: base_model.points_rad(q_rad), lambda model=model: model.points_rad(q_rad)
        )
        dh_one, one = _paired(
            lambda: [base_model.point_deg(pose) for _ in range(5_000)],
            lambda model=model: [model.point_deg(pose) for _ in range(5_000)],
        )
        dh_jac, jac = _paired(
            lambda: model_jacobian(truth, small), lambda arm=arm: model_jacobian(arm, small)
        )
        n = len(q_rad)
        print(
            f"  {name:<10} batched {n / batched / 1e6:.2f} M poses/s ({batched / dh:.2f}x DH's "
            f"{n / dh / 1e6:.2f}), single pose {one / 5_000 * 1e6:.2f} µs ({one / dh_one:.2f}x), "
            f"Jacobian {len(arm.names)} columns {len(small) / jac / 1e6:.2f} M poses/s "
            f"({jac / dh_jac:.2f}x)"
        )


if __name__ == "__main__":
    main()
