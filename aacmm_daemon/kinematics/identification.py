"""Decoupled least-squares identification of the arm's geometry from any mix of observations.

The paper's procedure, done to convergence: find the structural dependencies by SVD, fix the
dependent parameters at their nominal values (eq. 7-8), and solve the reduced problem (eq. 9-10)
— here iterated with Levenberg–Marquardt until the step is below a nanometre, where the paper
stops after one linearised step at a 0.02 mm residual.

Observations are reference points (as in the paper) or artefacts: seats touched in many
articulations, calibrated lengths between seats, spheres of known radius (observation_set.py).
Artefact positions are explicit nuisance parameters, solved with the arm and part of the
structural analysis (structure.py), which decides what the kinds present can determine; seats
and spheres cannot see the arm's placement on its base, so d1 and theta1 are then held, and a
data set with no length at all is refused.

Uncertainties: the covariance of the identified parameters and artefact positions is
sigma^2 (J^T W J)^-1 at the solution, with sigma^2 the weighted residual sum of squares over
(equations - unknowns); the standard uncertainties are the square roots of its diagonal, in mm
and degrees. The unit variance is sigma^2 over the square of the stated uncertainty unit: about
1 when the stated uncertainties match the scatter found.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.block_stack import (
    all_poses,
    fit_nuisance,
    nuisance_names,
    residual_report,
    stack,
    states,
)
from aacmm_daemon.kinematics.error_model import (
    BLOCK_NAMES,
    ErrorModelError,
    model_label,
    parse_model,
)
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.identifiability import (
    Dependency,
    check_conditioning,
    reduced_singular_values,
    without_rounding,
)
from aacmm_daemon.kinematics.jacobian import column_index
from aacmm_daemon.kinematics.observation_set import DEFAULT_UNCERTAINTY_MM, ObservationSet
from aacmm_daemon.kinematics.observations import ObservationBlock, ReferencePoints, minimum_poses
from aacmm_daemon.kinematics.parameters import (
    PAPER_PARAMETERS,
    ParameterSet,
    is_angle,
    is_parameter,
)
from aacmm_daemon.kinematics.report import report_dict
from aacmm_daemon.kinematics.solver import MAX_ITERATIONS, Solution, solve
from aacmm_daemon.kinematics.structure import Structure, analyse_structure, require_scale

STILL_JOINT_DEG = 1.0
_IDENTITY_KEYS = ("id", "name", "created")


@dataclass(frozen=True)
class IdentificationResult:
    """An identified parameter set and everything a calibration report states about it."""

    parameters: ParameterSet
    nominal: ParameterSet
    free: tuple[str, ...]
    fixed: tuple[str, ...]
    identified: tuple[str, ...]
    rank: int
    singular_values: tuple[float, ...]
    sensitivity: float
    dependencies: tuple[Dependency, ...]
    uncertainties: dict[str, float | None]
    converged: bool
    iterations: int
    evaluations: int
    residual_sigma_mm: float | None
    poses: int
    residuals: dict[str, Any]
    validation: dict[str, Any] | None
    equations: int
    observations: str
    artefacts: tuple[dict[str, Any], ...]
    unit_variance: float | None
    structure: Structure

    @property
    def kinds(self) -> tuple[str, ...]:
        return self.structure.kinds

    def to_dict(self) -> dict[str, Any]:
        """The calibration report JSON of INTERFACES.md (and a little more)."""
        return report_dict(self)


def _free_names(
    free: Sequence[str] | str | None, nominal: ParameterSet, blocks: Sequence[str]
) -> tuple[str, ...]:
    """The free list (default: the paper's 25 and every term of the model's blocks)."""
    if free is None:
        names: tuple[str, ...] = (*PAPER_PARAMETERS, *(n for b in blocks for n in BLOCK_NAMES[b]))
    elif isinstance(free, str):
        names = tuple(n.strip() for n in free.split(",") if n.strip())
    else:
        names = tuple(free)
    index = column_index(nominal)
    unknown = [n for n in names if n not in index]
    if unknown:
        raise CalibrationError(
            f"unknown parameter name(s) in the free list: {', '.join(map(repr, unknown))}; "
            f"known names for model {model_label(nominal.terms.blocks)} are "
            f"{', '.join(nominal.names)}"
        )
    if not names:
        raise CalibrationError("the free list is empty: name at least one parameter to identify")
    chosen = set(names)
    return tuple(n for n in nominal.names if n in chosen)


def model_blocks(nominal: ParameterSet, model: str | Sequence[str] | None) -> tuple[str, ...]:
    """The blocks `model` ("dh+harmonics+compliance"...) identifies; default: the nominal's.

    A block of the nominal outside the model still acts, held at its nominal values."""
    if model is None:
        return nominal.terms.blocks
    try:
        blocks = parse_model(model)
    except ErrorModelError as exc:
        raise CalibrationError(str(exc)) from None
    compliance = nominal.terms.compliance
    if "compliance" in blocks and (compliance is None or not any(compliance.masses_kg)):
        raise CalibrationError(
            "model with compliance: the nominal set states no link masses, so there is no "
            "gravity moment to identify a stiffness against; add a 'compliance' block with "
            "each link's mass_kg (and probe_mass_kg) to the nominal set"
        )
    return blocks


@dataclass(frozen=True)
class _Data:
    blocks: list[ObservationBlock]
    description: str
    unit_mm: float


def _data(q_deg: object, reference_mm: object, observations: object, weights: object) -> _Data:
    if observations is None:
        if q_deg is None or reference_mm is None:
            raise CalibrationError(
                "nothing to calibrate from: give joint angles and reference points, or an "
                "observation set (observations=...)"
            )
        block = ReferencePoints(q_deg, reference_mm, weights, label="identification poses")
        unit = DEFAULT_UNCERTAINTY_MM["reference"]
        return _Data([block], f"{block.poses} reference points", unit)
    if q_deg is not None or reference_mm is not None:
        raise CalibrationError(
            "give either joint angles with reference points or an observation set, not both: "
            "put the reference points into the observation set"
        )
    if weights is not None:
        raise CalibrationError(
            "weights apply to joint angles with reference points; in an observation set, state "
            "uncertainty_mm per kind or per item instead"
        )
    data = ObservationSet.coerce(observations)
    return _Data(data.blocks(), data.describe(), data.unit_mm)


def _check_counts(data: _Data, names: Sequence[str]) -> None:
    equations = sum(b.equations for b in data.blocks)
    nuisance = len(nuisance_names(data.blocks))
    if equations >= len(names) + nuisance:
        return
    if nuisance == 0 and len(data.blocks) == 1:
        poses = data.blocks[0].poses
        raise CalibrationError(
            f"{poses} poses give {equations} equations, fewer than the {len(names)} free "
            f"parameters: capture at least {minimum_poses(len(names))} poses "
            "(each pose gives 3 equations; at least one equation per free parameter)"
        )
    raise CalibrationError(
        f"{data.description} give {equations} equations, fewer than the {len(names)} free "
        f"parameters plus {nuisance} artefact coordinates: touch the seats in more "
        "articulations, probe more sphere points, or add reference points"
    )


def _validation(validation: object) -> list[ObservationBlock] | None:
    if validation is None:
        return None
    if isinstance(validation, ObservationSet | Mapping):
        return ObservationSet.coerce(validation, "validation").blocks()
    if not isinstance(validation, Sequence) or len(validation) != 2:
        raise CalibrationError(
            "validation must be a pair (joint angles, reference points) or an observation set"
        )
    return [ReferencePoints(validation[0], validation[1], label="validation poses", distinct=False)]


def _validation_report(
    blocks: list[ObservationBlock], nominal: ParameterSet, result: ParameterSet
) -> dict[str, Any]:
    before = states(nominal, fit_nuisance(blocks, nominal))
    after = states(result, fit_nuisance(blocks, result))
    return {"poses": sum(b.poses for b in blocks), **residual_report(blocks, before, after)}


def _still_joints(q_deg: np.ndarray) -> str:
    """Name the joints that hardly move: the usual reason a pose set cannot separate parameters."""
    spread = np.ptp(q_deg, axis=0)
    still = [f"{j + 1} ({spread[j]:.2g}°)" for j in np.flatnonzero(spread < STILL_JOINT_DEG)]
    if not still:
        return ""
    return f" (joint(s) whose angle hardly varies over these poses: {', '.join(still)})"


def _wrapped(found: ParameterSet, nominal: ParameterSet, names: Sequence[str]) -> ParameterSet:
    """Angles a whole turn away from the nominal are the same arm: report the near one."""
    turns = {
        n: found.value(n) - 360.0 * round((found.value(n) - nominal.value(n)) / 360.0)
        for n in names
        if is_angle(n)
    }
    return found.with_values(turns)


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


def not_converged(solution: Solution) -> CalibrationError:
    return CalibrationError(
        f"the least-squares solver did not converge in {solution.iterations} iterations "
        f"(last step {solution.last_step_mm:.3g} mm rms): check that the nominal parameter "
        "set is this arm's (mm and degrees), that the joint angles are in degrees and in "
        "joint order, and that any reference points are in the arm's base frame"
    )


def _singular_values(
    blocks: Sequence[ObservationBlock],
    parameters: ParameterSet,
    nuisance: Sequence[np.ndarray],
    names: Sequence[str],
) -> tuple[float, ...]:
    """Of the free columns at the solution, with the artefact positions projected out."""
    arm, own = stack([b.linearise(parameters, n) for b, n in zip(blocks, nuisance, strict=True)])
    index = column_index(parameters)
    jacobian = np.hstack([own, without_rounding(arm)[:, [index[n] for n in names]]])
    return tuple(float(s) for s in reduced_singular_values(jacobian, own.shape[1]))


def _artefacts(
    blocks: Sequence[ObservationBlock],
    nuisance: Sequence[np.ndarray],
    spread: Mapping[str, float | None] | None,
) -> tuple[dict[str, Any], ...]:
    entries: list[dict[str, Any]] = []
    for block, values in zip(blocks, nuisance, strict=True):
        mine = None if spread is None else [spread[n] for n in block.nuisance_names]
        entries += block.artefacts(values, None if mine is None else np.array(mine))
    return tuple(entries)


def identify(
    nominal: ParameterSet,
    q_deg: object = None,
    reference_mm: object = None,
    *,
    observations: ObservationSet | Mapping[str, Any] | None = None,
    free: Sequence[str] | str | None = None,
    validation: tuple[object, object] | ObservationSet | Mapping[str, Any] | None = None,
    weights: object = None,
    max_iterations: int = MAX_ITERATIONS,
    model: str | Sequence[str] | None = None,
) -> IdentificationResult:
    """Identify the arm's geometry from reference points or an observation set of any kinds.

    Either poses (N, 6, degrees) with reference points (N, 3, mm), optionally `weights`
    (N or N x 3, relative inverse variances), or `observations` (an ObservationSet or its
    JSON document). `free` names the parameters allowed to change (default: the paper's 25);
    those the data cannot determine are fixed at `nominal` and reported with the reason.
    `validation` — (q_deg, reference_mm) or an observation set — is checked, not fitted.
    `model` ("dh+harmonics", ...: error_model.py) names the blocks whose terms are freed by
    default (default: the nominal's blocks); absent blocks are added at zero.
    """
    blocks = model_blocks(nominal, model)
    nominal = nominal.with_blocks(blocks)
    index = column_index(nominal)
    names = _free_names(free, nominal, blocks)
    data = _data(q_deg, reference_mm, observations, weights)
    blocks = data.blocks
    _check_counts(data, names)
    checked = _validation(validation)
    structure = analyse_structure(blocks, nominal, names)
    require_scale(structure)
    kept = list(structure.kept)
    artefact_names = nuisance_names(blocks)
    start_nuisance = fit_nuisance(blocks, nominal)
    start = [b.linearise(nominal, n) for b, n in zip(blocks, start_nuisance, strict=True)]
    arm, own = stack(start)
    sensitivity = check_conditioning(
        np.hstack([own, without_rounding(arm)[:, [index[n] for n in kept]]]),
        [*artefact_names, *kept],
        generic=False,
        note=_still_joints(all_poses(blocks)),
    )
    solution = solve(
        blocks,
        nominal,
        [index[n] for n in kept],
        initial=start,
        nuisance=start_nuisance,
        max_iterations=max_iterations,
    )
    if not solution.converged:
        raise not_converged(solution)
    equations = sum(b.equations for b in blocks)
    spread, sigma_mm = uncertainties(solution, [*kept, *artefact_names], equations)
    # A new parameter set: it keeps the nominal's notes, not its identity.
    extras = {k: v for k, v in nominal.extras.items() if k not in _IDENTITY_KEYS}
    result = replace(
        _wrapped(solution.parameters, nominal, kept),
        extras={**extras, "name": f"identified from {data.description}"},
    )
    return IdentificationResult(
        parameters=result,
        nominal=nominal,
        free=names,
        fixed=structure.fixed,
        identified=tuple(kept),
        rank=structure.rank,
        singular_values=_singular_values(blocks, result, solution.nuisance, names),
        sensitivity=sensitivity,
        dependencies=structure.dependencies,
        uncertainties={n: spread[n] for n in kept},
        converged=solution.converged,
        iterations=solution.iterations,
        evaluations=solution.evaluations,
        residual_sigma_mm=sigma_mm,
        poses=sum(b.poses for b in blocks),
        residuals=residual_report(
            blocks, states(nominal, start_nuisance), states(result, solution.nuisance)
        ),
        validation=None if checked is None else _validation_report(checked, nominal, result),
        equations=equations,
        observations=data.description,
        artefacts=_artefacts(blocks, solution.nuisance, None if sigma_mm is None else spread),
        unit_variance=None if sigma_mm is None else (sigma_mm / data.unit_mm) ** 2,
        structure=structure,
    )
