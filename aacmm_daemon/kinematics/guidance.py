"""Pose guidance: which poses to capture next so the calibration's workspace error drops most.

I-optimal (integrated-variance) greedy design on the reference-point information: with
I = sum J_i^T J_i over the poses so far (J the probe point's Jacobian in the identifiable
parameters, per unit noise) and M the mean J^T J over the workspace sample, the predicted
workspace variance is sigma^2 trace(I^-1 M). A candidate pose with Jacobian J lowers it by
sigma^2 trace((1 + J I^-1 J^T)^-1 J I^-1 M I^-1 J^T) (a rank-3 update), evaluated for every
candidate at once; the best is added and the step repeated. Candidates are a seeded draw of
reachable poses within the joint ranges (workspace.py). With fewer poses than unknowns the
information gets a weak prior (a millionth of one well-spread pose per parameter), so guidance
works from the first pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.forward import probe_points
from aacmm_daemon.kinematics.identifiability import analyse_identifiability
from aacmm_daemon.kinematics.jacobian import column_index
from aacmm_daemon.kinematics.model_jacobian import model_jacobian
from aacmm_daemon.kinematics.observations import check_poses
from aacmm_daemon.kinematics.parameters import PAPER_PARAMETERS, ParameterSet
from aacmm_daemon.kinematics.workspace import (
    Workspace,
    coverage,
    coverage_entries,
    workspace_of,
)

CANDIDATES = 2000
CANDIDATE_SEED = 4242
PRIOR = 1e-6
MAX_SUGGESTIONS = 200


@dataclass(frozen=True)
class Guidance:
    """Suggested poses, in order, and the predicted workspace error after each."""

    poses: int
    uncertainty_mm: float
    parameters: tuple[str, ...]
    predicted_now: dict[str, float] | None
    suggestions: tuple[tuple[np.ndarray, dict[str, float]], ...]
    coverage: list[tuple[float, float, float]]
    workspace: Workspace
    candidates: int
    seed: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "poses": self.poses,
            "uncertainty_mm": self.uncertainty_mm,
            "parameters": list(self.parameters),
            "predicted_error_mm": self.predicted_now,
            "suggestions": [
                {"q_deg": [float(v) for v in q], "predicted_error_mm": error}
                for q, error in self.suggestions
            ],
            "joint_coverage": coverage_entries(self.coverage),
            "criterion": "I-optimal greedy: each suggestion is the candidate that most lowers "
            "the mean predicted point variance over the workspace sample",
            "candidates": {
                "count": self.candidates,
                "seed": self.seed,
                "rule": "uniform within the joint ranges, seeded; probe tip above the mounting "
                "plane",
            },
            "workspace": self.workspace.describe(),
        }


def _jacobians(parameters: ParameterSet, columns: Sequence[int], q_deg: np.ndarray) -> np.ndarray:
    """(N, 3, k) probe Jacobians in internal units."""
    _, jac = model_jacobian(parameters, np.radians(q_deg))
    return np.ascontiguousarray(jac[list(columns)].transpose(2, 1, 0))


def _errors(variance: np.ndarray) -> dict[str, float]:
    return {
        "rms": float(math.sqrt(max(float(np.mean(variance)), 0.0))),
        "max": float(math.sqrt(max(float(np.max(variance)), 0.0))),
    }


def suggest_poses(
    parameters: ParameterSet,
    q_deg: object = None,
    *,
    count: int = 10,
    uncertainty_mm: float = 0.005,
    free: Sequence[str] = PAPER_PARAMETERS,
    workspace: Workspace | None = None,
    candidates: int = CANDIDATES,
    seed: int = CANDIDATE_SEED,
) -> Guidance:
    """The next `count` poses to capture after `q_deg` (N x 6 degrees, may be empty), within
    `workspace` (default: the arm's joint ranges, workspace_of)."""
    workspace = workspace_of(parameters) if workspace is None else workspace
    if not 1 <= count <= MAX_SUGGESTIONS:
        raise CalibrationError(f"count must be between 1 and {MAX_SUGGESTIONS}, got {count}")
    if not (math.isfinite(uncertainty_mm) and uncertainty_mm > 0.0):
        raise CalibrationError("uncertainty_mm must be a positive number of mm")
    existing = (
        np.zeros((0, 6))
        if q_deg is None or np.size(q_deg) == 0
        else check_poses(q_deg, "poses so far")
    )
    names = analyse_identifiability(parameters, free=free).kept
    index = column_index(parameters)
    columns = [index[n] for n in names]
    sample = workspace.sample(parameters)
    sample_jac = _jacobians(parameters, columns, sample)
    moment = np.einsum("nca,ncb->ab", sample_jac, sample_jac) / len(sample)
    information = PRIOR * np.diag(np.diag(moment))
    if len(existing):
        jac = _jacobians(parameters, columns, existing)
        information = information + np.einsum("nca,ncb->ab", jac, jac)
    rng = np.random.default_rng(seed)
    pool = workspace.draw(2 * candidates, rng)
    pool = pool[probe_points(parameters, pool)[:, 2] >= 0.0][:candidates]
    pool_jac = _jacobians(parameters, columns, pool)
    variance = uncertainty_mm**2

    def predicted(covariance: np.ndarray) -> dict[str, float]:
        per_pose = np.sum((sample_jac @ covariance) * sample_jac, axis=(1, 2))
        return _errors(variance * per_pose)

    covariance = np.linalg.inv(information)
    enough = len(existing) * 3 >= len(columns)
    now = predicted(covariance) if enough else None
    chosen: list[tuple[np.ndarray, dict[str, float]]] = []
    available = np.ones(len(pool), dtype=bool)
    for _ in range(min(count, len(pool))):
        spread = covariance @ moment @ covariance
        transposed = pool_jac.transpose(0, 2, 1)
        s = np.eye(3) + (pool_jac @ covariance) @ transposed  # (n, 3, 3)
        g = (pool_jac @ spread) @ transposed
        gain = np.trace(np.linalg.solve(s, g), axis1=1, axis2=2)
        gain[~available] = -np.inf
        best = int(np.argmax(gain))
        available[best] = False
        update = pool_jac[best]
        information = information + update.T @ update
        covariance = np.linalg.inv(information)
        chosen.append((pool[best], predicted(covariance)))
    return Guidance(
        poses=len(existing),
        uncertainty_mm=uncertainty_mm,
        parameters=tuple(names),
        predicted_now=now,
        suggestions=tuple(chosen),
        coverage=coverage(existing, workspace) if len(existing) else [],
        workspace=workspace,
        candidates=len(pool),
        seed=seed,
    )
