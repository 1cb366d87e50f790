"""How far a calibration can be trusted: the report parts computed from the final fit.

Full covariance of the identified parameters, the predicted workspace error, per-kind variance
components, per-point residuals with their robust weights, and the warnings (report_warnings.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from aacmm_daemon.kinematics import report_warnings
from aacmm_daemon.kinematics.block_stack import all_poses
from aacmm_daemon.kinematics.diagnostics import (
    error_figures,
    inverse_normal,
    kind_leverages,
    point_variances,
    to_degrees,
    variance_components,
)
from aacmm_daemon.kinematics.jacobian import column_index
from aacmm_daemon.kinematics.observations import ObservationBlock
from aacmm_daemon.kinematics.parameters import ParameterSet
from aacmm_daemon.kinematics.point_residuals import PointResiduals
from aacmm_daemon.kinematics.robust import RobustFit
from aacmm_daemon.kinematics.workspace import Workspace

MEASURED_SAMPLE = 250
"""The prediction at the measured poses is averaged over at most about this many of them."""


@dataclass(frozen=True)
class Assessment:
    """Everything the report says about trust, in mm and degrees."""

    uncertainties: dict[str, float | None]
    sigma_mm: float | None
    covariance: dict[str, Any] | None
    predicted_error_mm: dict[str, Any] | None
    variance_components: list[dict[str, Any]]
    warnings: list[dict[str, Any]]
    robust: dict[str, Any]
    fit: RobustFit
    errors: Sequence[np.ndarray]

    @cached_property
    def point_residuals(self) -> PointResiduals:
        """Every point's entry of the report, as columns."""
        return _point_residuals(self.fit, self.errors)

    @cached_property
    def points(self) -> list[dict[str, Any]]:
        """Every point's entry of the report, built when asked for (2,000 dicts cost)."""
        return list(self.point_residuals)


def _point_residuals(
    fit: RobustFit, errors: Sequence[np.ndarray], only: np.ndarray | None = None
) -> PointResiduals:
    """Report entries of the points (not distances), or of those the mask `only` selects."""
    groups = fit.groups
    mine = np.flatnonzero(groups.rejectable)
    if only is None:
        numbers = np.arange(len(mine))
    else:
        chosen = only[mine]
        numbers, mine = np.flatnonzero(chosen), mine[chosen]
    residuals = np.zeros((len(mine), 3))
    for b, block_errors in enumerate(errors):
        where = groups.block[mine] == b
        residuals[where] = block_errors[groups.local[mine][where]]
    return PointResiduals(
        numbers, residuals, fit.weights[mine], fit.outliers[mine], fit.standardised[mine]
    )


def _robust_summary(fit: RobustFit) -> dict[str, Any]:
    return {
        "mode": fit.mode,
        "applied": fit.robust,
        "reweights": fit.reweights,
        "scale": dict(fit.scales),
        "rule": "a point is an outlier when t = sqrt(sum r^2 / (s^2 + q^2)) over its k rows "
        "exceeds sqrt(chi2 quantile at 1 - 0.01/G) (G points, s the kind's MAD scale, q^2 the "
        "variance the joint angles' quantization gives the row, 0 without joint_resolution_deg); "
        "outliers get weight 0 in a robust fit, points beyond sqrt(chi2_k(0.95)) the Huber "
        "weight c/t; distances are never down-weighted",
        "joint_resolution_deg": None
        if fit.steps_rad is None
        else [float(v) for v in np.degrees(fit.steps_rad)],
        "outliers": int(np.count_nonzero(fit.outliers)),
    }


def assess(
    blocks: Sequence[ObservationBlock],
    fit: RobustFit,
    kept: Sequence[str],
    artefact_names: Sequence[str],
    parameters: ParameterSet,
    *,
    nominal: ParameterSet,
    unit_mm: float,
    stated: Mapping[str, float],
    assumed: frozenset[str] = frozenset(),
    workspace: Workspace,
    errors: Sequence[np.ndarray],
) -> Assessment:
    """The trust figures of a converged fit at `parameters` (the identified set); the workspace
    sample is drawn for the `nominal` geometry (reachability does not hang on microns)."""
    solution = fit.solution
    unknowns = [*kept, *artefact_names]
    dof = fit.rows_used - len(unknowns)
    flagged = _point_residuals(fit, errors, only=fit.outliers)
    poses = int(sum(b.poses for b in blocks))
    warnings: list[dict[str, Any]] = []
    nuisance = len(artefact_names)
    rows = sum(b.equations for b in blocks)
    found = report_warnings.few_poses(poses, rows, nuisance, len(kept))
    if found:
        warnings.append(found)
    found = report_warnings.outliers(flagged, fit.mode, fit.robust)
    if found:
        warnings.append(found)
    if dof <= 0:
        return Assessment(
            dict.fromkeys(unknowns),
            None,
            None,
            None,
            [],
            warnings,
            _robust_summary(fit),
            fit,
            errors,
        )
    variance = solution.cost / dof
    inverse = inverse_normal(solution)
    covariance = variance * inverse
    factors = to_degrees(unknowns)
    spread = np.sqrt(np.maximum(np.diag(covariance), 0.0)) * factors
    arm = covariance[: len(kept), : len(kept)]
    index = column_index(parameters)
    columns = [index[n] for n in kept]
    sample = workspace.sample(nominal)
    measured_q = all_poses(blocks)
    stride = max(1, len(measured_q) // MEASURED_SAMPLE)
    # One Jacobian pass over the workspace sample and the measured poses together.
    variances = point_variances(parameters, columns, arm, np.vstack([sample, measured_q[::stride]]))
    predicted = error_figures(variances[: len(sample)])
    measured = error_figures(variances[len(sample) :])
    leverage = kind_leverages(solution, columns, fit.groups, inverse)
    residuals = np.concatenate([p[0] for p in solution.pieces])
    components = variance_components(
        residuals, fit.weights[fit.groups.rows], leverage, fit.groups, unit_mm, stated, assumed
    )
    design = report_warnings.Design(
        parameters=parameters,
        names=tuple(kept),
        columns=tuple(columns),
        covariance=arm,
        q_deg=measured_q,
        workspace=workspace,
        sample=sample,
        rows=fit.rows_used,
        nuisance=nuisance,
        predicted_rms_mm=predicted["rms"],
        measured_rms_mm=measured["rms"],
    )
    for found in (
        report_warnings.weak_identifiability(design),
        report_warnings.inconsistent_weights(components),
    ):
        if found:
            warnings.append(found)
    external = covariance * np.outer(factors, factors)
    k = len(kept)
    return Assessment(
        uncertainties={n: float(u) for n, u in zip(unknowns, spread, strict=True)},
        sigma_mm=math.sqrt(variance),
        covariance={
            "parameters": list(kept),
            "matrix_mm_deg": external[:k, :k].tolist(),
            "units": ["deg" if f != 1.0 else "mm" for f in factors[:k]],
        },
        predicted_error_mm={
            **predicted,
            "at_measured_poses": measured,
            "workspace": workspace.describe(),
            "method": "sqrt(trace(J C J^T)) of the probe point, C the full covariance above",
        },
        variance_components=[c.to_dict() for c in components],
        warnings=warnings,
        robust=_robust_summary(fit),
        fit=fit,
        errors=errors,
    )
