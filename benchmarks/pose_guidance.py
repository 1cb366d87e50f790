"""Guided capture against random poses, validation RMS over the workspace sample, one run.

- From scratch: 30 guided poses (A-optimal greedy, kinematics/guidance.py) against 50 random
  reachable poses, both fitted at the same reference noise; and how many guided poses reach
  the 50 random poses' validation RMS.
- From a weak start (40 poses with joint 2 held at 30 ± 1°): 10 guided poses added against 10
  random ones.
- The bound: the A-optimal approximate design over the candidates (multiplicative algorithm),
  as trace(I^-1 M) per pose against the same figure for uniform random poses (= the
  identifiable parameter count). Over a workspace the random poses are drawn from, no design
  can beat random by more than this factor in variance.

    python benchmarks/pose_guidance.py
"""

from __future__ import annotations

import os
import sys

import numpy as np

from aacmm_daemon.kinematics import ParameterSet, identify, paper_truth, probe_points
from aacmm_daemon.kinematics.guidance import _jacobians, suggest_poses
from aacmm_daemon.kinematics.identifiability import analyse_identifiability
from aacmm_daemon.kinematics.jacobian import INDEX
from aacmm_daemon.kinematics.workspace import DEFAULT_WORKSPACE

NOISE_MM = 0.005
SEEDS = range(6)
NOMINAL, TRUTH = ParameterSet.nominal(), paper_truth()
SAMPLE = DEFAULT_WORKSPACE.sample(NOMINAL)
TRUE_SAMPLE = probe_points(TRUTH, SAMPLE)


def reachable(count: int, rng: np.random.Generator) -> np.ndarray:
    q = DEFAULT_WORKSPACE.draw(4 * count, rng)
    return q[probe_points(NOMINAL, q)[:, 2] >= 0.0][:count]


def validation_rms(q: np.ndarray, seed: int) -> float:
    rng = np.random.default_rng(1000 + seed)
    reference = probe_points(TRUTH, q) + rng.normal(0.0, NOISE_MM, (len(q), 3))
    fitted = identify(NOMINAL, q, reference, robust="off").parameters
    errors = probe_points(fitted, SAMPLE) - TRUE_SAMPLE
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def pooled(values: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def bound() -> float:
    columns = [INDEX[n] for n in analyse_identifiability(NOMINAL).kept]
    moment_jac = _jacobians(NOMINAL, columns, SAMPLE)
    moment = np.einsum("nca,ncb->ab", moment_jac, moment_jac) / len(SAMPLE)
    pool = _jacobians(NOMINAL, columns, reachable(3000, np.random.default_rng(5)))
    each = np.einsum("nca,ncb->nab", pool, pool)
    weights = np.full(len(pool), 1.0 / len(pool))
    for _ in range(300):
        covariance = np.linalg.inv(np.einsum("n,nab->ab", weights, each))
        gain = np.einsum("nab,ba->n", each, covariance @ moment @ covariance)
        weights *= gain / np.trace(covariance @ moment)
        weights /= weights.sum()
    return float(np.trace(np.linalg.inv(np.einsum("n,nab->ab", weights, each)) @ moment))


def main() -> None:
    guided = np.array([p for p, _ in suggest_poses(NOMINAL, None, count=60).suggestions])
    random50 = pooled([validation_rms(reachable(50, np.random.default_rng(s)), s) for s in SEEDS])
    print(f"from scratch, validation rms over the workspace sample ({len(SEEDS)} noise seeds):")
    print(f"  50 random poses: {1e3 * random50:.2f} µm")
    needed = None
    for count in (30, 40, 50, 60):
        rms = pooled([validation_rms(guided[:count], s) for s in SEEDS])
        print(f"  {count} guided poses: {1e3 * rms:.2f} µm ({rms / random50:.2f}x the random 50)")
        if needed is None and rms <= random50:
            needed = count
    print(f"  guided poses needed to match 50 random: {needed or '> 60'}")
    rng = np.random.default_rng(11)
    weak = DEFAULT_WORKSPACE.draw(40, rng)
    weak[:, 1] = 30.0 + rng.uniform(-1.0, 1.0, 40)
    added = np.array([p for p, _ in suggest_poses(NOMINAL, weak, count=10).suggestions])
    with_guided = pooled([validation_rms(np.vstack([weak, added]), s) for s in SEEDS])
    with_random = pooled(
        [
            validation_rms(np.vstack([weak, reachable(10, np.random.default_rng(50 + s))]), s)
            for s in SEEDS
        ]
    )
    print("from 40 poses with joint 2 held at 30 ± 1°:")
    print(f"  + 10 random poses: {1e3 * with_random:.2f} µm")
    print(
        f"  + 10 guided poses: {1e3 * with_guided:.2f} µm ({with_random / with_guided:.2f}x better)"
    )
    best = bound()
    parameters = len(analyse_identifiability(NOMINAL).kept)
    print(
        f"A-optimal approximate design: trace(I^-1 M) = {best:.1f} per pose against {parameters} "
        f"for uniform random poses: at most {parameters / best:.2f}x fewer poses for the same "
        "workspace variance"
    )


if __name__ == "__main__":
    if os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        environment = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        os.execve(sys.executable, [sys.executable, *sys.argv], environment)
    main()
