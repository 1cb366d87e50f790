"""The report's warnings: what is wrong with a calibration that ran, and what to do about it.

Thresholds come from the fit itself, never from a fixed number of microns:

- `few_poses`: fewer equations (minus artefact coordinates) than POSES_PER_PARAMETER x 3 times
  the identifiable parameters, i.e. for reference points fewer poses than identifiable
  parameters. Below that the residual sigma rests on fewer than 2n degrees of freedom and a
  well-spread design already loses more than 20 % of its accuracy off the measured poses
  (sqrt(m / (m - n - 1)) > 1.22).
- `weak_identifiability`: the predicted error over the workspace sample against the same
  propagation at the measured poses. For any design the latter is sigma sqrt(n / N) on average
  (the leverages sum to n); a well-spread design predicts the workspace about
  sqrt(m / (m - n - 1)) times worse (m rows, n unknowns). Warned when the ratio exceeds
  WEAK_FACTOR times that: the poses are worth less than a quarter of a well-spread set of the
  same size. The message names the parameters whose uncertainty dominates the predicted error
  and the joints to move: the smallest set of joints whose widening over their range (with the
  other joints as captured) brings the ratio below the threshold, found greedily on the
  reference-point information of the same poses.
- `outliers`: points beyond the stated rejection rule (robust.py), listed.
- `inconsistent_weights`: a kind whose chi-square fails the two-sided test (diagnostics.py).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.diagnostics import VarianceComponent
from aacmm_daemon.kinematics.model_jacobian import model_jacobian
from aacmm_daemon.kinematics.parameters import ParameterSet
from aacmm_daemon.kinematics.workspace import Workspace, coverage, coverage_entries, joint_of

POSES_PER_PARAMETER = 1.0
WEAK_FACTOR = 2.0
DOMINANT_SHARE = 0.8
"""The parameters named are the fewest whose shares of the predicted variance reach this."""
_WIDEN_SEED = 7


@dataclass(frozen=True)
class Design:
    """What the warnings look at: the poses, the fit's sizes and its predicted errors."""

    parameters: ParameterSet
    names: tuple[str, ...]
    columns: tuple[int, ...]
    covariance: np.ndarray
    q_deg: np.ndarray
    workspace: Workspace
    sample: np.ndarray
    """The workspace sample's poses (degrees)."""
    rows: int
    nuisance: int
    predicted_rms_mm: float
    measured_rms_mm: float


def _information(parameters: ParameterSet, columns: Sequence[int], q_deg: np.ndarray) -> np.ndarray:
    _, jac = model_jacobian(parameters, np.radians(q_deg))
    mine = jac[list(columns)].reshape(len(columns), -1)
    return mine @ mine.T


def _mean_variance(
    parameters: ParameterSet, columns: Sequence[int], covariance: np.ndarray, q_deg: np.ndarray
) -> float:
    return float(np.trace(covariance @ _information(parameters, columns, q_deg))) / len(q_deg)


def expected_ratio(rows: int, unknowns: int) -> float:
    """Workspace over measured-pose prediction error of a well-spread design of this size."""
    spare = rows - unknowns - 1
    return math.inf if spare <= 0 else math.sqrt(rows / spare)


def _surrogate_ratio(design: Design, q_deg: np.ndarray, workspace_q: np.ndarray) -> float:
    information = _information(design.parameters, design.columns, q_deg)
    covariance = np.linalg.pinv(information)
    inside = _mean_variance(design.parameters, design.columns, covariance, q_deg)
    outside = _mean_variance(design.parameters, design.columns, covariance, workspace_q)
    return math.sqrt(outside / inside) if inside > 0 else math.inf


def joints_to_widen(design: Design, threshold: float) -> list[int]:
    """The fewest joints (1-based, greedy) whose widening brings the ratio below threshold."""
    rng = np.random.default_rng(_WIDEN_SEED)
    spread = design.workspace.draw(len(design.q_deg), rng)
    workspace_q = design.sample
    chosen: list[int] = []
    current = design.q_deg.copy()
    while len(chosen) < current.shape[1]:
        trials = {}
        for j in range(current.shape[1]):
            if j in chosen:
                continue
            trial = current.copy()
            trial[:, j] = spread[:, j]
            trials[j] = _surrogate_ratio(design, trial, workspace_q)
        best = min(trials, key=lambda j: trials[j])
        chosen.append(best)
        current[:, best] = spread[:, best]
        if trials[best] <= threshold:
            break
    return [j + 1 for j in chosen]


def dominant_parameters(design: Design) -> list[tuple[str, float]]:
    """The fewest parameters whose shares of the predicted workspace variance reach 80 %."""
    workspace_q = design.sample
    moment = _information(design.parameters, design.columns, workspace_q)
    shares = np.diag(design.covariance @ moment)
    total = float(shares.sum())
    if total <= 0.0:
        return []
    order = np.argsort(-shares)
    named, reached = [], 0.0
    for k in order:
        named.append((design.names[k], float(shares[k] / total)))
        reached += shares[k] / total
        if reached >= DOMINANT_SHARE:
            break
    return named


def few_poses(poses: int, rows: int, nuisance: int, identifiable: int) -> dict[str, Any] | None:
    needed = math.ceil(3 * POSES_PER_PARAMETER * identifiable)
    if rows - nuisance >= needed:
        return None
    extra = math.ceil((needed - (rows - nuisance)) / 3)
    return {
        "code": "few_poses",
        "message": f"{poses} poses give {rows - nuisance} equations beyond the artefact "
        f"positions, fewer than {needed} (3 per identifiable parameter, {identifiable} "
        f"identifiable): add at least {extra} more poses spread over every joint's range",
        "poses": poses,
        "equations": rows - nuisance,
        "needed_equations": needed,
        "identifiable": identifiable,
    }


def weak_identifiability(design: Design) -> dict[str, Any] | None:
    unknowns = len(design.names)
    threshold = WEAK_FACTOR * expected_ratio(design.rows - design.nuisance, unknowns)
    if design.measured_rms_mm <= 0.0:
        return None
    ratio = design.predicted_rms_mm / design.measured_rms_mm
    if ratio <= threshold:
        return None
    dominant = dominant_parameters(design)
    joints = joints_to_widen(design, threshold)
    spans = coverage(design.q_deg, design.workspace)
    captured = ", ".join(
        f"joint {j} {spans[j - 1][0]:.1f}..{spans[j - 1][1]:.1f}° of "
        f"{design.workspace.ranges_deg[j - 1][0]:g}..{design.workspace.ranges_deg[j - 1][1]:g}°"
        for j in joints
    )
    names = ", ".join(f"{n} ({100 * s:.0f} %)" for n, s in dominant)
    return {
        "code": "weak_identifiability",
        "message": f"the poses cannot pin down {names or 'the geometry'}: the predicted error "
        f"over the workspace is {1e3 * design.predicted_rms_mm:.3g} µm rms, "
        f"{ratio:.1f} times the {1e3 * design.measured_rms_mm:.3g} µm at the measured poses "
        f"(a well-spread set of this size: at most {threshold:.2f}); add poses with "
        f"joint(s) {', '.join(map(str, joints))} spread over their range (captured: "
        f"{captured})",
        "ratio": ratio,
        "threshold": threshold,
        "parameters": [n for n, _ in dominant],
        "shares": {n: s for n, s in dominant},
        "joints": joints,
        "joint_coverage": coverage_entries(spans),
        "parameter_joints": sorted({j for j in (joint_of(n) for n, _ in dominant) if j}),
    }


def outliers(points: Iterable[Mapping[str, Any]], mode: str, robust: bool) -> dict[str, Any] | None:
    flagged = [p for p in points if p["outlier"]]
    if not flagged:
        return None
    listed = ", ".join(
        f"#{p['index']}" + (f" (point {p['point_id']})" if p.get("point_id") is not None else "")
        for p in flagged[:20]
    )
    more = f" and {len(flagged) - 20} more" if len(flagged) > 20 else ""
    if robust:
        effect = "they were given weight 0 in the fit"
    else:
        effect = f"with robust={mode} they still pull the fit: refit with robust=auto or huber"
    return {
        "code": "outliers",
        "message": f"{len(flagged)} point(s) lie beyond the rejection threshold: {listed}{more}; "
        f"{effect}; check the reference instrument and the probe seating for them, delete or "
        "re-measure them and refit",
        "points": [p["index"] for p in flagged],
        "point_ids": [p.get("point_id") for p in flagged],
    }


def _consequence(component: VarianceComponent, alone: bool) -> str:
    """What a kind's wrong uncertainty does to the fit. The covariance is scaled by the scatter
    found (the unit variance), so with one kind its uncertainties stand; among several, the
    kinds are weighed against each other by what was stated."""
    if alone:
        return (
            "the reported uncertainties come from the scatter found and stand; the value used "
            "for the kind is what is off"
        )
    if (component.estimated_mm or 0.0) > component.stated_mm:
        return "the fit trusts this kind too much and the reported uncertainties are too small"
    return "the fit trusts this kind too little against the others"


def inconsistent_weights(components: Sequence[VarianceComponent]) -> dict[str, Any] | None:
    """Kinds whose scatter disagrees with their uncertainty; not a lone kind whose uncertainty
    nobody stated: it is weighed against no other and changes no reported uncertainty, so
    there is nothing wrong to tell (the variance component still shows the scatter)."""
    alone = sum(c.estimated_mm is not None for c in components) == 1
    bad = [
        c
        for c in components
        if c.consistent is False and c.estimated_mm is not None and not (alone and c.assumed)
    ]
    if not bad:
        return None
    parts = [
        f"{c.kind}: "
        + ("assumed (none was stated) " if c.assumed else "stated ")
        + f"{1e3 * c.stated_mm:.3g} µm, the residuals say "
        f"{1e3 * (c.estimated_mm or 0.0):.3g} µm (chi-square {c.chi_square:.3g} on "
        f"{c.redundancy:.3g} degrees of freedom, p = {c.p_value:.2g}; {_consequence(c, alone)})"
        for c in bad
    ]
    return {
        "code": "inconsistent_weights",
        "message": "the uncertainties "
        + ("stated or assumed" if any(c.assumed for c in bad) else "stated")
        + " disagree with the scatter found — "
        + "; ".join(parts)
        + ": state the estimated uncertainty for the kind (uncertainty_mm) and refit, or find "
        "why it scatters otherwise than its certificate says",
        "kinds": [c.kind for c in bad],
    }
