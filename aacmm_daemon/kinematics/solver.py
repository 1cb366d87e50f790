"""Levenberg–Marquardt over stacked residual blocks, on column-scaled normal equations.

Each block contributes J^T J and J^T r over all 27 geometric columns and its own nuisance
columns (one BLAS syrk per block, no copy of the tall Jacobian); the solver picks out the
unknowns' rows and columns. The unknowns are scaled once, at the start, to unit column RMS (see
identifiability.py), so the damping is isotropic in "mm of probe effect". The normal equations
are safe here: the structural dependencies are removed before solving and the pose set has
passed the conditioning check, so the scaled reduced Jacobian has a condition number of tens
to hundreds (at worst about 1e4); squaring it costs at most 8 of 16 digits of the step, and the
fixed point J^T r = 0 is computed to full precision whatever the step's accuracy. Damping
follows Nielsen (1999). The iteration starts undamped: from a nominal geometry the linearisation
is good and Gauss–Newton converges quadratically to the rounding floor. Trial points are
linearised at once; from a nominal start nearly every step is taken, so no separate residual
pass is needed, except for the last one.

Convergence, on the step's effect on the residuals in rms over the equations (mm for
reference points): either that effect is below `step_tolerance` (1e-10 mm by default, a
thousandth of a nanometre, against 1e-13 mm of rounding in a 1 m coordinate), or an undamped
step contracted so fast (effect^2 / previous effect below the tolerance) that the next one
would be. The last step is taken and the solver stops. When that is known before a step is
tried (undamped, and this step already small enough), the step is judged on a forward pass
alone: the end point keeps the Jacobian of the point before, a change of the order of that
step (below a nanometre) in the uncertainty figures computed from it, none in the optimum.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from aacmm_daemon.kinematics.cholesky import NotPositiveDefinite, cholesky, cholesky_solve
from aacmm_daemon.kinematics.conditioning import gram_scales
from aacmm_daemon.kinematics.jacobian import from_internal, internal_vector
from aacmm_daemon.kinematics.observations import ResidualBlock
from aacmm_daemon.kinematics.parameters import ParameterSet

STEP_TOLERANCE_MM = 1e-10
MAX_ITERATIONS = 50
Linearisation = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Solution:
    """The solver's end point and what the uncertainty computation needs from it."""

    parameters: ParameterSet
    nuisance: tuple[np.ndarray, ...]
    converged: bool
    iterations: int
    evaluations: int
    cost: float
    normal: np.ndarray
    scales: np.ndarray
    last_step_mm: float
    pieces: tuple[Linearisation, ...]
    """Each block's (weighted residuals, arm Jacobian, nuisance Jacobian) at the end point: the
    diagnostics reuse them instead of another forward pass."""
    full_normal: np.ndarray
    """J^T J over all geometric columns and the nuisance (unscaled, internal units)."""
    equations: int
    block_normals: tuple[np.ndarray, ...]
    """Each block's J^T J over the 27 geometric columns and its own nuisance columns."""


class Sums(NamedTuple):
    """What `accumulate` gives: cost, J^T J, J^T r and each block's own J^T J."""

    cost: float
    normal: np.ndarray
    gradient: np.ndarray
    blocks: tuple[np.ndarray, ...]


def accumulate(pieces: Sequence[Linearisation]) -> Sums:
    """Cost, J^T J and J^T r over the arm's columns (27 DH, then the set's error-model terms)
    and every block's nuisance, and each block's own J^T J (one BLAS product per block, no copy
    of the tall Jacobian)."""
    count = pieces[0][1].shape[1] if pieces else 0
    if len(pieces) == 1 and not pieces[0][2].shape[1]:  # one block, no nuisance: as below
        r, arm, _ = pieces[0]
        block = arm.T @ arm
        return Sums(0.0 + float(r @ r), block + 0.0, arm.T @ r + 0.0, (block,))
    size = count + sum(p[2].shape[1] for p in pieces)
    normal, gradient, cost = np.zeros((size, size)), np.zeros(size), 0.0
    column = count
    blocks = []
    for r, arm, own in pieces:
        columns = np.r_[0:count, column : column + own.shape[1]]
        jac = np.hstack([arm, own]) if own.shape[1] else arm
        blocks.append(jac.T @ jac)
        normal[np.ix_(columns, columns)] += blocks[-1]
        gradient[columns] += jac.T @ r
        cost += float(r @ r)
        column += own.shape[1]
    return Sums(cost, normal, gradient, tuple(blocks))


class _Linearised(NamedTuple):
    cost: float
    normal: np.ndarray
    gradient: np.ndarray
    full_normal: np.ndarray
    pieces: tuple[Linearisation, ...]
    block_normals: tuple[np.ndarray, ...]


class _Point(NamedTuple):
    """A point of the unknowns: the internal vector, the nuisance values, and their set."""

    vector: np.ndarray
    nuisance: list[np.ndarray]
    parameters: ParameterSet


class _Problem:
    """Maps the solver's unknowns (kept arm parameters, then nuisance) to and from blocks."""

    def __init__(
        self,
        blocks: Sequence[ResidualBlock],
        start: ParameterSet,
        kept: list[int],
        nuisance: Sequence[np.ndarray] | None,
    ):
        self.blocks = list(blocks)
        self.base = start
        self.kept = kept
        self.vector = internal_vector(start)
        if nuisance is None:
            nuisance = [b.nuisance_start(start) for b in self.blocks]
        self.nuisance = [np.asarray(n, dtype=float) for n in nuisance]
        self._parameters: ParameterSet | None = None  # of the start: made when asked for
        self.equations = sum(b.equations for b in self.blocks)
        self.unknowns = len(kept) + sum(n.size for n in self.nuisance)
        self.columns = np.r_[
            np.asarray(kept, dtype=int),
            self.vector.size : self.vector.size + self.unknowns - len(kept),
        ]

    @property
    def parameters(self) -> ParameterSet:
        """The parameter set of the current point."""
        if self._parameters is None:
            self._parameters = from_internal(self.base, self.vector)
        return self._parameters

    def moved(self, step: np.ndarray) -> _Point:
        """The point after `step` (internal units) from the current one."""
        vector = self.vector.copy()
        vector[self.kept] += step[: len(self.kept)]
        nuisance, at = [], len(self.kept)
        for values in self.nuisance:
            nuisance.append(values + step[at : at + values.size])
            at += values.size
        return _Point(vector, nuisance, from_internal(self.base, vector))

    def accept(self, point: _Point) -> None:
        self.vector, self.nuisance, self._parameters = point

    def trial(self, point: _Point, held: _Linearised) -> _Linearised:
        """At `point`, the residuals and cost from a forward pass, with `held`'s Jacobian."""
        residuals = [
            b.residuals(point.parameters, n)
            for b, n in zip(self.blocks, point.nuisance, strict=True)
        ]
        pieces = tuple(
            (r, arm, own) for r, (_, arm, own) in zip(residuals, held.pieces, strict=True)
        )
        cost = float(sum(r @ r for r in residuals))
        return held._replace(cost=cost, pieces=pieces)

    def pieces(self, point: _Point | None = None) -> list[Linearisation]:
        """Each block's linearisation at the current point, or at `point`."""
        at = point or _Point(self.vector, self.nuisance, self.parameters)
        return [
            b.linearise(at.parameters, n) for b, n in zip(self.blocks, at.nuisance, strict=True)
        ]

    def linearise(
        self,
        given: Sequence[Linearisation] | None = None,
        sums: Sums | None = None,
    ) -> _Linearised:
        """Cost r^T r, normal matrix J^T J and gradient J^T r over the unknowns.

        From `given`, the blocks' own linearisation at a point (default: the current one), and
        `sums`, its `accumulate`, when the caller already has them.
        """
        pieces = list(given) if given else self.pieces()
        cost, normal, gradient, blocks = sums if given and sums else accumulate(pieces)
        return _Linearised(
            cost,
            normal[np.ix_(self.columns, self.columns)],
            gradient[self.columns],
            normal,
            tuple(pieces),
            blocks,
        )


def _cost(pieces: Sequence[Linearisation]) -> float:
    """r^T r as `accumulate` sums it, for a trial that may be rejected before its sums."""
    cost = 0.0
    for r, _, _ in pieces:
        cost += float(r @ r)
    return cost


def solve(
    blocks: Sequence[ResidualBlock],
    start: ParameterSet,
    kept: Sequence[int],
    *,
    initial: Sequence[Linearisation] | None = None,
    summed: Sums | None = None,
    nuisance: Sequence[np.ndarray] | None = None,
    max_iterations: int = MAX_ITERATIONS,
    step_tolerance: float = STEP_TOLERANCE_MM,
) -> Solution:
    """Minimise the stacked weighted residuals over the kept parameters and all nuisance.

    `kept` indexes PARAMETER_NAMES (empty: fit the nuisance alone, the arm held); `nuisance`
    are the blocks' starting nuisance values (default: their `nuisance_start`); `initial` is
    each block's `linearise` at that start, if the caller already computed it, and `summed`
    its `accumulate`. A list `initial` is emptied once taken over: its tall Jacobians are then
    freed as soon as the solver moves on, and the next one reuses their memory instead of
    page-faulting in new memory (some 700 page faults on a 2,000-pose fit).
    """
    problem = _Problem(blocks, start, list(kept), nuisance)
    n, rows = problem.unknowns, problem.equations
    current = problem.linearise(initial, summed)
    if isinstance(initial, list):
        initial.clear()
    cost, normal, gradient = current.cost, current.normal, current.gradient
    scales = gram_scales(normal, rows)
    damping, growth, previous = 0.0, 2.0, 0.0
    iterations, evaluations, converged, step_mm = 0, 1, False, math.inf
    budget = 10 * max_iterations
    identity = np.eye(n)
    while iterations < max_iterations and not converged and evaluations <= budget:
        iterations += 1
        scaled, slope = normal / np.outer(scales, scales), gradient / scales
        while evaluations <= budget:
            try:
                factor = cholesky(scaled + damping * identity)
            except NotPositiveDefinite:
                damping = max(damping * growth, 1e-12 * rows)
                growth *= 2.0
                continue
            dz = -cholesky_solve(factor, slope)
            effect = float(dz @ scaled @ dz)
            step_mm = math.sqrt(max(effect, 0.0) / rows)
            point = problem.moved(dz / scales)
            if step_mm <= step_tolerance:
                problem.accept(point)
                converged = True
                break
            # Undamped and contracting: the next step is at most step * (step / previous).
            last = damping == 0.0 and step_mm * step_mm <= step_tolerance * previous
            # A rejected step costs its blocks' linearisation, not their sums too.
            trial = problem.trial(point, current) if last else None
            pieces = problem.pieces(point) if trial is None else []
            trial_cost = _cost(pieces) if trial is None else trial.cost
            evaluations += 1
            if trial_cost < cost:
                predicted = -float(2.0 * slope @ dz + effect)
                rho = (cost - trial_cost) / predicted if predicted > 0 else 1.0
                problem.accept(point)
                current = problem.linearise(pieces) if trial is None else trial
                cost, normal, gradient = current.cost, current.normal, current.gradient
                damping *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                growth = 2.0
                converged = last
                previous = step_mm
                break
            damping = damping * growth if damping > 0 else 1e-3 * rows
            growth *= 2.0
    return Solution(
        parameters=problem.parameters,
        nuisance=tuple(problem.nuisance),
        converged=converged,
        iterations=iterations,
        evaluations=evaluations,
        cost=cost,
        normal=normal / np.outer(scales, scales),
        scales=scales,
        last_step_mm=step_mm,
        pieces=current.pieces,
        full_normal=current.full_normal,
        equations=rows,
        block_normals=current.block_normals,
    )
