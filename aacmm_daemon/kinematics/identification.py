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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.assessment import Assessment, assess
from aacmm_daemon.kinematics.block_stack import (
    all_poses,
    fit_nuisance,
    nuisance_names,
    residual_report,
    states,
)
from aacmm_daemon.kinematics.conditioning import check_conditioning, gram_singular_values
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.free_parameters import free_names, model_blocks
from aacmm_daemon.kinematics.identifiability import RANK_TOLERANCE, Dependency
from aacmm_daemon.kinematics.identification_data import (
    check_counts,
    identification_data,
    validation_blocks,
)
from aacmm_daemon.kinematics.jacobian import column_index, external_vector
from aacmm_daemon.kinematics.observation_set import ObservationSet
from aacmm_daemon.kinematics.observations import ObservationBlock
from aacmm_daemon.kinematics.parameters import (
    ParameterSet,
    is_angle,
)
from aacmm_daemon.kinematics.report import report_dict
from aacmm_daemon.kinematics.robust import RobustMode, check_mode, encoder_steps_rad, robust_fit
from aacmm_daemon.kinematics.solver import (
    MAX_ITERATIONS,
    Solution,
    accumulate,
    solve,
)
from aacmm_daemon.kinematics.structure import Structure, analyse_structure, require_scale
from aacmm_daemon.kinematics.workspace import Workspace, workspace_of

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
    assessment: Assessment

    @property
    def warnings(self) -> list[dict[str, Any]]:
        return self.assessment.warnings

    @property
    def points(self) -> list[dict[str, Any]]:
        return self.assessment.points

    @property
    def kinds(self) -> tuple[str, ...]:
        return self.structure.kinds

    def to_dict(self, *, point_columns: bool = False) -> dict[str, Any]:
        """The calibration report JSON of docs/interfaces.md (and a little more); with
        `point_columns` its `points` are a PointResiduals, the same entries held as columns
        (for the store, which writes them as columns)."""
        return report_dict(self, point_columns=point_columns)


def _validation_report(
    blocks: list[ObservationBlock], nominal: ParameterSet, result: ParameterSet
) -> dict[str, Any]:
    before = states(nominal, fit_nuisance(blocks, nominal))
    after = states(result, fit_nuisance(blocks, result))
    return {"poses": sum(b.poses for b in blocks), **residual_report(blocks, before, after)}


def _still_joints(q_deg: np.ndarray) -> str:
    """Name the joints that hardly move: the usual reason a pose set cannot separate parameters."""
    spread = np.ptp(np.ascontiguousarray(q_deg.T), axis=1)  # along rows: 15 times faster
    still = [f"{j + 1} ({spread[j]:.2g}°)" for j in np.flatnonzero(spread < STILL_JOINT_DEG)]
    if not still:
        return ""
    return f" (joint(s) whose angle hardly varies over these poses: {', '.join(still)})"


def _wrapped(found: ParameterSet, nominal: ParameterSet, names: Sequence[str]) -> ParameterSet:
    """Angles a whole turn away from the nominal are the same arm: report the near one."""
    index = column_index(found)
    angles = [n for n in names if is_angle(n)]
    columns = [index[n] for n in angles]
    have, near = external_vector(found)[columns], external_vector(nominal)[columns]
    turns = np.round((have - near) / 360.0)
    moved = {n: float(have[k] - 360.0 * turns[k]) for k, n in enumerate(angles) if turns[k]}
    return found.with_values(moved) if moved else found


def not_converged(solution: Solution) -> CalibrationError:
    return CalibrationError(
        f"the least-squares solver did not converge in {solution.iterations} iterations "
        f"(last step {solution.last_step_mm:.3g} mm rms): check that the nominal parameter "
        "set is this arm's (mm and degrees), that the joint angles are in degrees and in "
        "joint order, and that any reference points are in the arm's base frame"
    )


def _gram(
    full: np.ndarray, names: Sequence[str], nuisance: int, index: Mapping[str, int]
) -> np.ndarray:
    """J^T J of the artefact coordinates then `names`, from the full normal matrix, with the
    columns of no effect zero (as `without_rounding` makes them)."""
    arm = len(full) - nuisance
    diagonal = full.diagonal()[:arm]
    named = [index[n] for n in names]
    columns = [*range(arm, len(full)), *named]
    gram = full[columns][:, columns]
    none = np.flatnonzero(diagonal[named] <= (RANK_TOLERANCE**2) * float(diagonal.max()))
    gram[nuisance + none] = 0.0
    gram[:, nuisance + none] = 0.0
    return gram


def _singular_values(
    solution: Solution, names: Sequence[str], nuisance: int, index: Mapping[str, int]
) -> tuple[float, ...]:
    """Of the free columns at the solution, artefact positions projected out (from J^T J)."""
    gram = _gram(solution.full_normal, names, nuisance, index)
    return tuple(float(v) for v in gram_singular_values(gram, nuisance, solution.equations))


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
    robust: RobustMode | str = "auto",
    uncertainty_mm: float | None = None,
    workspace: Workspace | None = None,
    model: str | Sequence[str] | None = None,
    joint_resolution_deg: float | Sequence[float] | None = None,
) -> IdentificationResult:
    """Identify the arm's geometry from reference points or an observation set of any kinds.

    Either poses (N, 6, degrees) with reference points (N, 3, mm), optionally `weights`
    (N or N x 3, relative inverse variances), or `observations` (an ObservationSet or its
    JSON document). `free` names the parameters allowed to change (default: the paper's 25);
    those the data cannot determine are fixed at `nominal` and reported with the reason.
    `validation` — (q_deg, reference_mm) or an observation set — is checked, not fitted.
    `robust`: off (least squares), huber (IRLS always) or auto (IRLS when some point is beyond
    the rejection rule of robust.py). `uncertainty_mm` is the reference instrument's standard
    uncertainty for joint angles with reference points (default 0.005 mm); `workspace` is the
    sample the predicted error is propagated over (default: the arm's joint ranges,
    workspace_of). `model` ("dh+harmonics", ...: error_model.py) names the blocks whose terms
    are freed by default (default: the nominal's blocks); absent blocks are added at zero.
    `joint_resolution_deg` is the encoder step (360 / counts per revolution; one value or one
    per joint): the rejection rule then allows each point the scatter its joint angles'
    quantization gives it (robust.py).
    """
    mode = check_mode(robust)
    steps_rad = encoder_steps_rad(joint_resolution_deg)
    blocks = model_blocks(nominal, model)
    nominal = nominal.with_blocks(blocks)
    index = column_index(nominal)
    names = free_names(free, nominal, blocks)
    data = identification_data(q_deg, reference_mm, observations, weights, uncertainty_mm)
    blocks = data.blocks
    checked = validation_blocks(validation)
    structure = analyse_structure(blocks, nominal, names)
    kept = list(structure.kept)
    check_counts(data, kept)
    require_scale(structure)
    artefact_names = nuisance_names(blocks)
    start_nuisance = fit_nuisance(blocks, nominal)
    start = [b.linearise(nominal, n) for b, n in zip(blocks, start_nuisance, strict=True)]
    summed = accumulate(start)
    sensitivity = check_conditioning(
        _gram(summed.normal, kept, len(artefact_names), index),
        [*artefact_names, *kept],
        generic=False,
        note=_still_joints(all_poses(blocks)),
        gram_rows=sum(b.equations for b in blocks),
    )
    solution = solve(
        blocks,
        nominal,
        [index[n] for n in kept],
        initial=start,
        summed=summed,
        nuisance=start_nuisance,
        max_iterations=max_iterations,
    )
    if not solution.converged:
        raise not_converged(solution)
    fit = robust_fit(blocks, solution, [index[n] for n in kept], mode, max_iterations, steps_rad)
    solution = fit.solution
    if not solution.converged:
        raise not_converged(solution)
    equations = sum(b.equations for b in blocks)
    # A new parameter set: it keeps the nominal's notes, not its identity.
    extras = {k: v for k, v in nominal.extras.items() if k not in _IDENTITY_KEYS}
    result = replace(
        _wrapped(solution.parameters, nominal, kept),
        extras={**extras, "name": f"identified from {data.description}"},
    )
    after = states(result, solution.nuisance)
    assessment = assess(
        blocks,
        fit,
        kept,
        artefact_names,
        result,
        nominal=nominal,
        unit_mm=data.unit_mm,
        stated=data.stated,
        assumed=data.assumed,
        workspace=workspace_of(nominal) if workspace is None else workspace,
        errors=[b.point_errors(*state) for b, state in zip(blocks, after, strict=True)],
    )
    sigma_mm, spread = assessment.sigma_mm, assessment.uncertainties
    return IdentificationResult(
        parameters=result,
        nominal=nominal,
        free=names,
        fixed=structure.fixed,
        identified=tuple(kept),
        rank=structure.rank,
        singular_values=_singular_values(solution, names, len(artefact_names), index),
        sensitivity=sensitivity,
        dependencies=structure.dependencies,
        uncertainties={n: spread[n] for n in kept},
        converged=solution.converged,
        iterations=solution.iterations,
        evaluations=solution.evaluations,
        residual_sigma_mm=sigma_mm,
        poses=sum(b.poses for b in blocks),
        residuals=residual_report(blocks, states(nominal, start_nuisance), after),
        validation=None if checked is None else _validation_report(checked, nominal, result),
        equations=equations,
        observations=data.description,
        artefacts=_artefacts(blocks, solution.nuisance, None if sigma_mm is None else spread),
        unit_variance=None if sigma_mm is None else (sigma_mm / data.unit_mm) ** 2,
        structure=structure,
        assessment=assessment,
    )
