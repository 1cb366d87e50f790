"""Which parameters a calibration can identify, which it must fix, and how they are coupled.

Scaling. A Jacobian mixes mm per mm and mm per radian, so its singular values mean nothing until
the columns are made comparable. Each column is divided by its RMS over the equations: every
parameter is then measured in "the change that moves the observations by 1 mm rms over this
pose set" (per coordinate). For a length that is about 1 mm; for an angle it is 1 rad divided
by its lever arm's rms per coordinate (on the paper's arm 1/57 rad for theta6, whose lever is
the 98 mm probe, and 1/432 rad for theta1), so an angle and a length count alike when they move
the probe alike. Singular values are reported divided by
sqrt(equations), i.e. as mm rms of observation change per mm rms of (scaled) parameter change:
they do not grow with the number of poses, and 1 means "as visible as a single length".

A column whose RMS is at most RANK_TOLERANCE times the largest column's (internal units, mm per
mm and mm per radian) is a parameter with no effect: an angle whose axis passes through the
probe (theta6 of an in-line wrist, whose probe lies on joint 6's axis), a twist about a line
through the probe. Its analytic column is rounding, about 1e-13, and scaling it to unit RMS
would make that noise look like a full, independent column. `without_rounding` sets it to exactly
zero before the free columns are selected, so it adds nothing to the rank, is fixed, and its
relation reads "has no effect".

Rank. A singular value below RANK_TOLERANCE times the largest is zero. The structural
dependencies of joint 6 with the probe are exact identities (a rotation about z5 by theta6 is a
rotation of the probe offset, a twist alpha6 likewise: eq. 7-8), so they sit at 1e-16; the
smallest genuine singular value of even 9 random poses is about 3e-2. 1e-10 separates the two
by six decades either side.

Which to fix. Columns are walked in a priority order and kept when they are not in the span of
the columns already kept; the others are fixed at their nominal value. The order puts artefact
nuisance parameters first, then lengths (a1..a6, d1..d6, probe_x, probe_y, probe_z), then angles
(theta1..theta6, alpha1..alpha6): lengths are what drawings and calibration certificates state,
and an angle offset at the end of the chain is expressible as a length change at the probe. The
walk runs twice: first keeping only columns at least PREFERENCE_TOLERANCE (sine of the angle to
the kept span) away from the span, so a column that is merely nearly dependent (probe_y against
d6 when alpha6 is 90.1 instead of 90 degrees) is not preferred to a clearly independent one;
then, if fewer than `rank` were kept, admitting columns above RANK_TOLERANCE in the same order.
The span test does not depend on the column scaling, so the choice does not either. On the
paper's 25 parameters this fixes {theta6, alpha6}; with probe_x and probe_y free it fixes
{probe_x, probe_y, theta6, alpha6}, at the nominal and at the paper's true geometry.

Relations. The right singular vectors of the zero singular values span the null space. Brought
to the form "1 on one fixed parameter, 0 on the others" (the paper's elementary row
transformation of the last rows of V^T), each basis vector says which kept parameters absorb a
change of one fixed parameter: "Δa6 ≈ +98 mm/rad·Δtheta6" (eq. 7). Coefficients are in internal
units: mm or rad of the kept parameter per mm or rad of the fixed one (divide by 57.2958 for mm
per degree). Components below COEFFICIENT_TOLERANCE (scaled) are rounding and are dropped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.error_model import EXTENSION_NAMES
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.jacobian import column_index
from aacmm_daemon.kinematics.model_jacobian import model_jacobian
from aacmm_daemon.kinematics.parameters import (
    PAPER_PARAMETERS,
    ParameterSet,
    is_angle,
    is_parameter,
)

RANK_TOLERANCE = 1e-10
PREFERENCE_TOLERANCE = 1e-2
COEFFICIENT_TOLERANCE = 1e-9
GENERIC_POSE_COUNT = 64
_GENERIC_SEED = 20190521
PRIORITY: tuple[str, ...] = (
    *(f"a{i}" for i in range(1, 7)),
    *(f"d{i}" for i in range(1, 7)),
    "probe_x",
    "probe_y",
    "probe_z",
    *(f"theta{i}" for i in range(1, 7)),
    *(f"alpha{i}" for i in range(1, 7)),
    *EXTENSION_NAMES,
)
"""Error-model terms (error_model.py) come last: DH parameters are preferred, and a term that
only repeats what they already do (joint 6's harmonics against the probe offset, a CTE at one
temperature against its lengths) is the one fixed."""


def unit_of(name: str) -> str:
    """Internal unit of a parameter: angles in rad, everything else (nuisance included) in mm."""
    if name in EXTENSION_NAMES and not is_angle(name):
        return "urad/N·m" if name.startswith("k") else "ppm/K"
    return "rad" if is_angle(name) else "mm"


@dataclass(frozen=True)
class Dependency:
    """A fixed parameter and the kept ones whose changes reproduce its effect exactly."""

    fixed: str
    coefficients: dict[str, float]
    group: int
    reason: str = ""
    """Why, when the dependency is more than a relation (e.g. a rigid motion of the arm)."""

    @property
    def parameters(self) -> list[str]:
        return [*self.coefficients, self.fixed]

    @property
    def relation(self) -> str:
        unit = unit_of(self.fixed)
        terms = [
            f"Δ{name} ≈ {value:+.6g} {unit_of(name)}/{unit}·Δ{self.fixed}"
            for name, value in self.coefficients.items()
        ]
        if self.reason:
            return "; ".join([self.reason, *([", ".join(terms)] if terms else [])])
        if not terms:
            return f"Δ{self.fixed} has no effect on the observations"
        return ", ".join(terms)

    def to_dict(self) -> dict[str, Any]:
        unit = unit_of(self.fixed)
        return {
            "parameters": self.parameters,
            "relation": self.relation,
            "reason": self.reason or "linearly dependent on identified parameters",
            "fixed": self.fixed,
            "group": self.group,
            "coefficients": [
                {"parameter": n, "value": v, "unit": f"{unit_of(n)}/{unit}"}
                for n, v in self.coefficients.items()
            ],
        }


@dataclass(frozen=True)
class Identifiability:
    """The outcome of the analysis for one set of free parameters."""

    names: tuple[str, ...]
    scales: np.ndarray
    singular_values: np.ndarray
    rank: int
    kept: tuple[str, ...]
    fixed: tuple[str, ...]
    dependencies: tuple[Dependency, ...]


def priority_order(names: Sequence[str]) -> list[str]:
    """Nuisance parameters (any name that is not a geometric parameter) first, then PRIORITY."""
    nuisance = [n for n in names if not is_parameter(n)]
    return nuisance + [n for n in PRIORITY if n in names]


def column_scales(jacobian: np.ndarray) -> np.ndarray:
    """RMS of each column; 1 for a column with no effect, which then stays zero."""
    rms = np.sqrt(np.mean(np.square(jacobian), axis=0))
    return np.where(rms > 0.0, rms, 1.0)


def without_rounding(jacobian: np.ndarray) -> np.ndarray:
    """A copy of an arm Jacobian (all 27 columns) with the columns of no effect exactly zero.

    Pass every geometric column before selecting the free ones: the test is against the
    largest, so that a free list of one ineffective parameter is still recognised. Nuisance
    columns (seat and sphere coordinates) always have an effect and are not passed.
    """
    rms = np.sqrt(np.mean(np.square(jacobian), axis=0))
    largest = float(rms.max()) if rms.size else 0.0
    return np.where(rms > RANK_TOLERANCE * largest, jacobian, 0.0)


def triangular_factor(matrix: np.ndarray) -> np.ndarray:
    """An (n, n) R with R^T R = A^T A: same singular values and column spans as A, but small."""
    if matrix.shape[0] <= matrix.shape[1]:
        return matrix
    return np.linalg.qr(matrix, mode="r")


def _greedy(factor: np.ndarray, order: list[int], rank: int) -> list[int]:
    kept: list[int] = []
    basis = np.zeros((factor.shape[0], 0))
    norms = np.linalg.norm(factor, axis=0)
    for tolerance in (PREFERENCE_TOLERANCE, RANK_TOLERANCE):
        for j in order:
            if len(kept) == rank or j in kept or norms[j] == 0.0:
                continue
            residual = factor[:, j] - basis @ (basis.T @ factor[:, j])
            residual -= basis @ (basis.T @ residual)
            size = np.linalg.norm(residual)
            if size > tolerance * norms[j]:
                kept.append(j)
                basis = np.column_stack([basis, residual / size])
    return kept


def _groups(links: dict[int, list[int]], size: int) -> list[int]:
    parent = list(range(size))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for f, members in links.items():
        for j in members:
            parent[root(j)] = root(f)
    return [root(i) for i in range(size)]


def analyse_matrix(jacobian: np.ndarray, names: Sequence[str]) -> Identifiability:
    """Analyse an (equations, parameters) Jacobian in internal units (mm, rad)."""
    names = tuple(names)
    scales = column_scales(jacobian)
    factor = triangular_factor(jacobian / scales)
    _, sigma, vt = np.linalg.svd(factor)
    full = np.zeros(len(names))
    full[: sigma.size] = sigma
    rank = int(np.count_nonzero(full > RANK_TOLERANCE * full[0])) if full[0] > 0 else 0
    order = [names.index(n) for n in priority_order(names)]
    kept = _greedy(factor, order, rank)
    fixed = [j for j in order if j not in kept]
    dependencies: list[Dependency] = []
    if fixed:
        null = vt[len(kept) :].T
        basis = null @ np.linalg.inv(null[fixed])
        links = {
            f: [j for j in kept if abs(basis[j, col]) > COEFFICIENT_TOLERANCE]
            for col, f in enumerate(fixed)
        }
        roots = _groups(links, len(names))
        numbering = {r: k for k, r in enumerate(dict.fromkeys(roots[f] for f in fixed))}
        for col, f in enumerate(fixed):
            coefficients = {
                names[j]: float(-basis[j, col] * scales[f] / scales[j]) for j in links[f]
            }
            dependencies.append(Dependency(names[f], coefficients, numbering[roots[f]]))
    rows = np.sqrt(max(jacobian.shape[0], 1))
    return Identifiability(
        names=names,
        scales=scales,
        singular_values=full / rows,
        rank=rank,
        kept=tuple(names[j] for j in sorted(kept)),
        fixed=tuple(names[j] for j in fixed),
        dependencies=tuple(dependencies),
    )


@cache
def generic_poses() -> np.ndarray:
    """A fixed set of poses uniform over (-180, 180] per joint, degrees.

    A dependency that holds at these poses holds at every pose (the columns are analytic in the
    joint angles, so their rank at generic poses is the maximal one): it is structural. One
    fixed draw makes the choice of fixed parameters a property of the geometry alone.
    """
    rng = np.random.default_rng(_GENERIC_SEED)
    poses = 180.0 - rng.uniform(0.0, 360.0, (GENERIC_POSE_COUNT, 6))
    poses.setflags(write=False)
    return poses


def reference_jacobian(parameters: ParameterSet, q_deg: np.ndarray) -> np.ndarray:
    """(3N, K) Jacobian of probe points over `parameters.names`, internal units, rows
    component-major."""
    _, jac = model_jacobian(parameters, np.radians(q_deg))
    return jac.reshape(jac.shape[0], -1).T


def analyse_identifiability(
    parameters: ParameterSet,
    q_deg: np.ndarray | None = None,
    free: Sequence[str] = PAPER_PARAMETERS,
) -> Identifiability:
    """Identifiability of `free` from reference points at `q_deg` (default: generic poses)."""
    index = column_index(parameters)
    unknown = [n for n in free if n not in index]
    if unknown:
        raise CalibrationError(
            f"unknown parameter names: {', '.join(unknown)}; known names are "
            f"{', '.join(parameters.names)}"
        )
    poses = generic_poses() if q_deg is None else np.asarray(q_deg, dtype=float)
    jacobian = reference_jacobian(parameters, poses)
    return analyse_matrix(without_rounding(jacobian)[:, [index[n] for n in free]], free)
