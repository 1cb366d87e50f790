"""What a fit is worth, from the solver's own normal matrix: covariance, leverage, predictions.

Everything here reuses the solver's end point (its normal matrix and the blocks' linearisation
there) instead of a second tall factorisation or forward pass over the observations.

- Covariance of the unknowns: sigma^2 (J^T W J)^-1, sigma^2 the weighted residual sum of squares
  over (rows used - unknowns); the arm part is the marginal covariance (artefact positions
  estimated with it). Reported in mm and degrees.
- Leverage: a kind's rows' leverages sum to trace((J^T J)^-1 J_k^T J_k), from the blocks' own
  normal matrices. A kind's redundancy is its rows minus that sum.
- Variance components: per kind, chi^2 = sum (r / u_stated)^2 over its rows, against a chi-square
  of the kind's redundancy; the estimated uncertainty is u_stated sqrt(chi^2 / redundancy).
- Predicted error: the propagated standard uncertainty of the probe point,
  sqrt(trace(J_p C J_p^T)) in mm, at each pose of the workspace sample (workspace.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import chdtr

from aacmm_daemon.kinematics.cholesky import cholesky, cholesky_solve
from aacmm_daemon.kinematics.model_jacobian import model_jacobian
from aacmm_daemon.kinematics.parameters import ParameterSet, is_angle, is_parameter
from aacmm_daemon.kinematics.robust import Groups
from aacmm_daemon.kinematics.solver import Solution

CONSISTENCY_ALPHA = 0.01
"""Family-wise false-alarm rate of the per-kind chi-square test (Bonferroni over the kinds)."""
MIN_REDUNDANCY = 0.5
"""A kind whose rows are almost all absorbed by the fit (redundancy below this) is not tested."""


def to_degrees(names: Sequence[str]) -> np.ndarray:
    """Per unknown: the factor from internal units (mm, rad) to mm and degrees."""
    return np.array([math.degrees(1.0) if is_parameter(n) and is_angle(n) else 1.0 for n in names])


def uncertainties(
    solution: Solution, unknowns: Sequence[str], equations: int
) -> tuple[dict[str, float | None], float | None]:
    """Standard uncertainties (mm, degrees) of the unknowns and the residual sigma."""
    dof = equations - len(unknowns)
    if dof <= 0:
        return dict.fromkeys(unknowns), None
    variance = solution.cost / dof
    covariance = variance * np.linalg.inv(solution.normal)
    spread = np.sqrt(np.diag(covariance)) / solution.scales[: len(unknowns)]
    values = {
        name: float(math.degrees(u) if is_parameter(name) and is_angle(name) else u)
        for name, u in zip(unknowns, spread, strict=True)
    }
    return values, math.sqrt(variance)


def inverse_normal(solution: Solution) -> np.ndarray:
    """(J^T W J)^-1 of the unknowns, internal units."""
    n = solution.normal.shape[0]
    factor = cholesky(solution.normal, lower=True)
    inverse = cholesky_solve(factor, np.eye(n), lower=True)
    return inverse / np.outer(solution.scales, solution.scales)


def kind_leverages(
    solution: Solution, columns: Sequence[int], groups: Groups, inverse: np.ndarray
) -> dict[str, float]:
    """Per kind, the sum of its rows' leverages: trace((J^T J)^-1 J_k^T J_k).

    From each block's own normal matrix (kept by the solver), so no pass over the rows; a
    block with rows of a second kind (a seat block's distances) has that kind's few rows
    multiplied out and subtracted."""
    names = groups.kinds
    codes = groups.code[groups.rows]
    sums: dict[str, float] = {}
    start, nuisance_at = 0, len(columns)
    for (_, arm, own), block_normal in zip(solution.pieces, solution.block_normals, strict=True):
        rows = arm.shape[0]
        kinds = codes[start : start + rows]
        own_columns = range(arm.shape[1], arm.shape[1] + own.shape[1])
        selected = [*columns, *own_columns]
        unknown = [*range(len(columns)), *range(nuisance_at, nuisance_at + own.shape[1])]
        gram = block_normal[np.ix_(selected, selected)]
        whole = len(unknown) == len(inverse)  # one block: its unknowns are all of them
        block_inverse = inverse if whole else inverse[np.ix_(unknown, unknown)]
        counts = np.bincount(kinds, minlength=len(names))
        main = int(np.argmax(counts))
        for code in np.flatnonzero(counts):
            if code == main:
                continue
            mine = kinds == code
            jac = np.hstack([arm[mine][:, columns], own[mine]])
            part = jac.T @ jac
            gram = gram - part
            sums[names[code]] = sums.get(names[code], 0.0) + float(np.sum(block_inverse * part))
        sums[names[main]] = sums.get(names[main], 0.0) + float(np.sum(block_inverse * gram))
        start += rows
        nuisance_at += own.shape[1]
    return sums


def point_variances(
    parameters: ParameterSet, columns: Sequence[int], covariance: np.ndarray, q_deg: np.ndarray
) -> np.ndarray:
    """(N,) variance (mm^2) of the probe point at each pose: trace(J_p C J_p^T)."""
    if len(q_deg) == 0 or not len(columns):
        return np.zeros(len(q_deg))
    _, jac = model_jacobian(parameters, np.radians(q_deg))
    rows = jac.reshape(jac.shape[0], -1)  # (K, 3N), a view
    # C laid into all K columns (zeros elsewhere): no copies of the Jacobian's kept rows.
    spread = np.zeros((rows.shape[0], rows.shape[0]))
    spread[np.ix_(columns, columns)] = covariance
    per_row = np.einsum("ij,ij->j", spread @ rows, rows)
    return per_row.reshape(3, -1).sum(axis=0)


def error_figures(variances: np.ndarray) -> dict[str, float]:
    mean = float(np.add.reduce(variances)) / len(variances)  # np.mean's sum, without its checks
    return {
        "rms": float(math.sqrt(max(mean, 0.0))),
        "max": float(math.sqrt(max(float(np.maximum.reduce(variances)), 0.0))),
    }


@dataclass(frozen=True)
class VarianceComponent:
    kind: str
    rows: int
    redundancy: float
    chi_square: float
    stated_mm: float
    estimated_mm: float | None
    p_value: float | None
    consistent: bool | None
    assumed: bool = False
    """No uncertainty was stated for the kind: `stated_mm` is the default."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "rows": self.rows,
            "redundancy": self.redundancy,
            "chi_square": self.chi_square,
            "stated_mm": self.stated_mm,
            "estimated_mm": self.estimated_mm,
            "p_value": self.p_value,
            "consistent": self.consistent,
            "assumed": self.assumed,
        }


def variance_components(
    residuals: np.ndarray,
    row_weights: np.ndarray,
    leverage: Mapping[str, float],
    groups: Groups,
    unit_mm: float,
    stated: Mapping[str, float],
    assumed: frozenset[str] = frozenset(),
) -> list[VarianceComponent]:
    """Per kind: stated against estimated uncertainty, with a two-sided chi-square test.

    `residuals` are the fitted (robust-weighted) rows in units of `unit_mm`; a kind's rows in
    units of its own stated uncertainty are residual / unit.
    """
    row_code = groups.code[groups.rows]
    used = row_weights > 0.0
    tested = max(len(groups.kinds), 1)
    components = []
    for code, kind in enumerate(groups.kinds):
        mine = (row_code == code) & used
        rows = int(np.count_nonzero(mine))
        redundancy = float(rows - leverage.get(kind, 0.0))
        value = float(np.sum((residuals[mine] / unit_mm) ** 2))
        stated_mm = float(stated.get(kind, unit_mm))
        if redundancy < MIN_REDUNDANCY:
            components.append(
                VarianceComponent(
                    kind, rows, redundancy, value, stated_mm, None, None, None, kind in assumed
                )
            )
            continue
        below = float(chdtr(redundancy, value))  # chi2.cdf(value, redundancy), without its checks
        p_value = float(min(1.0, 2.0 * min(below, 1.0 - below)))
        components.append(
            VarianceComponent(
                kind=kind,
                rows=rows,
                redundancy=redundancy,
                chi_square=value,
                stated_mm=stated_mm,
                estimated_mm=stated_mm * math.sqrt(value / redundancy),
                p_value=p_value,
                consistent=p_value >= CONSISTENCY_ALPHA / tested,
                assumed=kind in assumed,
            )
        )
    return components
