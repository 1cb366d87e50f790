"""Guided capture against random poses, validation RMS over the workspace sample, one run.

- From scratch: 30 guided poses (I-optimal greedy, kinematics/guidance.py) against 50 random
  reachable poses, both fitted at the same reference noise; and how many guided poses reach
  the 50 random poses' validation RMS.
- From a weak start (40 poses with joint 2 held at 30 ± 1°): 10 guided poses added against 10
  random ones.
- The bound: the I-optimal approximate design over the candidates (multiplicative algorithm,
  with the equivalence theorem's certificate turned into a floor under the optimum),
  as trace(I^-1 M) per pose against the same figure for uniform random poses (= the
  identifiable parameter count). Over a workspace the random poses are drawn from, no design
  can beat random by more than this factor in variance.
- Why 30 guided poses cannot match 50 random ones: the expected validation rms of a design is
  sigma sqrt(trace(I^-1 M)) (M over the same workspace sample: the guidance criterion is that
  figure, I-optimality), without the sampling noise of a few seeds. For 50 random poses it is
  averaged over many draws (the inverse of a 50-pose information is inflated by the finite
  sample); no N-pose design can go below sigma sqrt(bound / N). Hence the fewest poses any
  design needs to match 50 random ones.

The comparison is fair: the same noise (seeded per seed), the same validation sample and true
geometry for every design, and random poses drawn from the distribution of the workspace
sample (uniform in the joint ranges, probe above the mounting plane).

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
DRAWS = 300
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


def workspace_moment() -> tuple[list[int], np.ndarray]:
    """The identifiable parameters' Jacobian columns, and M: the mean J^T J over the workspace
    sample, so that trace(I^-1 M) is the mean predicted point variance there."""
    columns = [INDEX[n] for n in analyse_identifiability(NOMINAL).kept]
    jac = _jacobians(NOMINAL, columns, SAMPLE)
    return columns, np.einsum("nca,ncb->ab", jac, jac) / len(SAMPLE)


COLUMNS, MOMENT = workspace_moment()


def expected_rms(q: np.ndarray) -> float:
    """sigma sqrt(trace(I^-1 M)), mm: what validation_rms estimates, without noise sampling."""
    jac = _jacobians(NOMINAL, COLUMNS, q)
    information = np.einsum("nca,ncb->ab", jac, jac)
    return NOISE_MM * float(np.sqrt(np.trace(np.linalg.solve(information, MOMENT))))


def pooled(values: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def bound() -> tuple[float, float]:
    """The I-optimal approximate design's trace(I^-1 M) per pose over the candidates, and its
    optimality certificate: by the equivalence theorem (Kiefer-Wolfowitz, for the linear
    criterion trace(I^-1 M)), a design is optimal over the candidates exactly when no
    candidate's directional derivative exceeds the criterion, so max gain / trace = 1 there."""
    pool = _jacobians(NOMINAL, COLUMNS, reachable(3000, np.random.default_rng(5)))
    each = np.einsum("nca,ncb->nab", pool, pool)
    weights = np.full(len(pool), 1.0 / len(pool))
    for _ in range(600):
        covariance = np.linalg.inv(np.einsum("n,nab->ab", weights, each))
        gain = np.einsum("nab,ba->n", each, covariance @ MOMENT @ covariance)
        weights *= np.sqrt(gain / np.trace(covariance @ MOMENT))
        weights /= weights.sum()
    covariance = np.linalg.inv(np.einsum("n,nab->ab", weights, each))
    gain = np.einsum("nab,ba->n", each, covariance @ MOMENT @ covariance)
    criterion = float(np.trace(covariance @ MOMENT))
    return criterion, float(gain.max() / criterion)


def lowest(best: float, certificate: float) -> float:
    """A floor under the optimum over the candidates: the criterion is convex in the design,
    so no design beats trace - (max gain - trace)."""
    return best * (2.0 - certificate)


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
    best, certificate = bound()
    parameters = len(COLUMNS)
    print(
        f"I-optimal approximate design: trace(I^-1 M) = {best:.1f} per pose against {parameters} "
        f"for uniform random poses: at most {parameters / best:.2f}x fewer poses for the same "
        f"workspace variance (optimality certificate max gain / trace = {certificate:.4f}, 1 "
        f"at the optimum: none of the 3,000 candidates' designs goes below "
        f"{lowest(best, certificate):.2f})"
    )
    best = lowest(best, certificate)
    draws = [reachable(50, np.random.default_rng(2000 + k)) for k in range(DRAWS)]
    random_mse = float(np.mean([expected_rms(q) ** 2 for q in draws]))
    print(f"expected validation rms, sigma sqrt(trace(I^-1 M)), sigma {1e3 * NOISE_MM:.0f} µm:")
    print(f"  50 random poses, mean over {DRAWS} draws: {1e3 * np.sqrt(random_mse):.2f} µm")
    for count in (30, 40):
        floor = NOISE_MM * np.sqrt(best / count)
        print(
            f"  {count} guided poses: {1e3 * expected_rms(guided[:count]):.2f} µm;"
            f" no {count}-pose design below {1e3 * floor:.2f} µm "
            f"({floor / np.sqrt(random_mse):.2f}x the random 50)"
        )
    fewest = int(np.ceil(best * NOISE_MM**2 / random_mse))
    print(f"  fewest poses any design needs to match 50 random in expectation: {fewest}")


if __name__ == "__main__":
    if os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        environment = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        os.execve(sys.executable, [sys.executable, *sys.argv], environment)
    main()
