"""Observation kinds as residual blocks: the pieces the identification solver stacks.

A block turns a parameter set (and its own nuisance parameters, e.g. the unknown position of a
conical seat) into weighted residuals and their Jacobian. The solver and the structural
analysis see only blocks, so a new artefact kind is one new block, not a new solver. A block
checks its own data on construction, because only it knows what a bad observation of its kind
looks like; its messages say which pose is wrong and what to do about it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.forward import ForwardModel
from aacmm_daemon.kinematics.identifiability import generic_poses
from aacmm_daemon.kinematics.parameters import JOINTS, ParameterSet
from aacmm_daemon.kinematics.pose_temperatures import TemperatureGroups
from aacmm_daemon.kinematics.statistics import paired_statistics
from aacmm_daemon.kinematics.trigonometry import joint_trigonometry

_KEPT = 4
"""Error sets a block keeps: a fit's start and its last iterates."""
DUPLICATE_TOLERANCE_DEG = 1e-6
"""Poses whose joints all agree to this (well below one count of a 2^24 encoder) are the same."""


class ResidualBlock(Protocol):
    """What the solver needs from one kind of observation.

    Residuals and Jacobian rows are weighted; Jacobian columns are the 27 geometric parameters
    in PARAMETER_NAMES order (mm, rad) and then the block's own nuisance parameters. Every
    nuisance parameter is a coordinate of an artefact point in the arm's base frame (x, y, z
    of a seat or a sphere centre, mm), so that a rigid motion of the whole arm moves them all
    alike: the structural analysis relies on it to recognise such motions.
    """

    kind: str
    equations: int
    nuisance_names: tuple[str, ...]

    def nuisance_start(self, parameters: ParameterSet) -> np.ndarray:
        """Starting values of the nuisance parameters, given the nominal geometry."""
        ...

    def linearise(
        self, parameters: ParameterSet, nuisance: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weighted residuals (m,), arm Jacobian (m, 27) and nuisance Jacobian (m, k)."""
        ...

    def residuals(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        """The weighted residuals of `linearise` alone, from a forward pass (a trial step the
        solver expects to be the last is judged on them, without a Jacobian)."""
        ...

    def generic_jacobian(
        self, parameters: ParameterSet
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arm and nuisance Jacobians of generic observations of this kind, and their nuisance.

        Structural dependencies are looked for here, so that they are a property of the
        geometry and the kind, never of one technician's poses; the result must depend on
        nothing else (identify caches it by kind and parameters). The observations must be
        CONSISTENT (zero residual at `parameters`): a rigid motion of the arm with its
        artefacts is a null vector of the Jacobian only there (J v = z0 x r).
        """
        ...


State = tuple[ParameterSet, np.ndarray]
"""A parameter set and the nuisance values fitted with it."""


class ObservationBlock(ResidualBlock, Protocol):
    """A residual block that can also report on its observations in mm."""

    poses: int
    q_deg: np.ndarray

    def point_errors(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        """(n, 3) mm: each probe point's error against what it should be (may be empty)."""
        ...

    def statistics(self, before: State, after: State) -> dict[str, dict[str, Any]]:
        """Residual statistics per observation kind, before and after identification."""
        ...

    def artefacts(self, nuisance: np.ndarray, uncertainty: np.ndarray | None) -> list[dict]:
        """The identified artefact positions (mm) and their standard uncertainties."""
        ...


def _table(values: object, columns: int, what: str, label: str) -> np.ndarray:
    try:
        table = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"{label}: {what} must be numbers ({exc})") from None
    if table.ndim == 1 and table.size == columns:
        table = table[None, :]
    if table.ndim != 2 or table.shape[1] != columns:
        raise CalibrationError(
            f"{label}: {what} must be a table with {columns} values per pose, "
            f"got an array of shape {table.shape}"
        )
    return table


def _check_finite(table: np.ndarray, names: list[str], what: str, label: str, fix: str) -> None:
    finite = np.isfinite(table)
    if finite.all():
        return
    pose, column = np.argwhere(~finite)[0]
    raise CalibrationError(
        f"{label}: pose {pose + 1}: {what} {names[column]} is not a finite number "
        f"({float(table[pose, column])}); {fix}"
    )


def check_poses(q_deg: object, label: str) -> np.ndarray:
    """An (N, 6) table of finite joint angles in degrees, or a CalibrationError saying why not."""
    q = _table(q_deg, JOINTS, "joint angles (degrees)", label)
    names = [f"q{i}" for i in range(1, JOINTS + 1)]
    _check_finite(
        q, names, "joint angle", label, "the encoder reading is invalid: capture it again"
    )
    return q


def check_duplicates(q_deg: np.ndarray, label: str) -> None:
    """Two captures of one articulation add no information, but would count as equations."""
    turn = round(360.0 / DUPLICATE_TOLERANCE_DEG)
    counts = np.round(q_deg / DUPLICATE_TOLERANCE_DEG).astype(np.int64)
    keys = counts - (counts // turn) * turn  # np.mod's result, three times faster
    # Sort one 64-bit mix of each row instead of the rows; equal mixes are then compared.
    mix = keys @ np.array([1, 1_000_003, 998_244_353, 1_000_000_007, 19_260_817, 2_147_483_647])
    ordered = np.sort(mix)
    if not np.any(ordered[1:] == ordered[:-1]):  # the usual case: no two mixes alike
        return
    order = np.argsort(mix, kind="stable")
    for i in np.flatnonzero(mix[order[1:]] == mix[order[:-1]]):
        earlier, later = sorted((int(order[i]), int(order[i + 1])))
        if np.array_equal(keys[earlier], keys[later]):
            raise CalibrationError(
                f"{label}: poses {earlier + 1} and {later + 1} are the same articulation (every "
                f"joint within {DUPLICATE_TOLERANCE_DEG:g}°); a repeated pose adds no "
                "information: remove one, or capture a different pose"
            )


def _sqrt_weights(weights: object, count: int, label: str, normalise: bool) -> np.ndarray | None:
    if weights is None:
        return None
    w = np.array(weights, dtype=float)
    if w.shape == (count,):
        w = np.repeat(w[:, None], 3, axis=1)
    if w.shape != (count, 3):
        raise CalibrationError(
            f"{label}: weights must be one value per pose or one per coordinate ({count} x 3), "
            f"got shape {w.shape}"
        )
    if not np.all(np.isfinite(w)) or np.any(w < 0.0) or not np.any(w > 0.0):
        raise CalibrationError(f"{label}: weights must be finite, non-negative and not all zero")
    # Only relative weights matter (the covariance is scaled by the residual variance), so the
    # mean is made 1 to keep weighted residuals in mm-like units for the step tolerance; an
    # observation set weighs its kinds against each other and so keeps its own scale.
    return np.sqrt(w.T.reshape(-1) / (w.mean() if normalise else 1.0))


class ReferencePoints:
    """Probe points measured by a reference instrument in the arm's base frame (mm).

    `weights` are relative inverse variances (per pose or per coordinate), normalised to a
    mean of 1 unless `normalise` is False (an observation set passes absolute ones).
    """

    kind = "reference_points"
    nuisance_names: tuple[str, ...] = ()

    def __init__(
        self,
        q_deg: object,
        reference_mm: object,
        weights: object = None,
        *,
        label: str = "reference points",
        distinct: bool = True,
        normalise: bool = True,
        temperatures_c: Sequence[Sequence[float] | None] | None = None,
    ) -> None:
        q = check_poses(q_deg, label)
        ref = _table(reference_mm, 3, "reference points (mm)", label)
        if ref.shape[0] != q.shape[0]:
            raise CalibrationError(
                f"{label}: {q.shape[0]} poses but {ref.shape[0]} reference points; "
                "every pose needs exactly one reference point"
            )
        _check_finite(
            ref,
            ["x", "y", "z"],
            "reference coordinate",
            label,
            "the reference instrument gave no valid reading: remove the pose or measure it again",
        )
        if distinct:
            check_duplicates(q, label)
        self.q_deg = q
        self.q_rad = np.radians(q)
        self.reference_mm = ref
        self._reference = np.ascontiguousarray(ref.T).reshape(-1)
        self._sqrt_weights = _sqrt_weights(weights, q.shape[0], label, normalise)
        self.poses = q.shape[0]
        self.equations = 3 * q.shape[0]
        self._recent: list[tuple[ParameterSet, np.ndarray]] = []
        self.temperatures = TemperatureGroups(temperatures_c, self.poses, label)
        self.structure_key = (self.kind, self.temperatures.states)

    def _weigh(self, values: np.ndarray) -> np.ndarray:
        if self._sqrt_weights is None:
            return values
        return values * (self._sqrt_weights if values.ndim == 1 else self._sqrt_weights[:, None])

    def errors(self, parameters: ParameterSet) -> np.ndarray:
        """(N, 3) model point minus reference point, mm: what the arm would read too much.

        The last few results are kept, by geometry (a report asks for the errors at the start
        of a fit and at its end, which the solver's last forward pass already computed). Each
        temperature group is computed with the set expanded to its own temperature."""
        found = self._known(parameters)
        if found is not None:
            return found
        points = np.empty_like(self.reference_mm)
        for arm, rows in self.temperatures.split(parameters):
            model = ForwardModel(arm)
            if isinstance(rows, slice) and model.plain:  # the poses' sines, as the Jacobian's
                model.points_trig(*joint_trigonometry(self.q_rad), out=points)
            elif isinstance(rows, slice):
                model.points_rad(self.q_rad, out=points)
            else:
                points[rows] = model.points_rad(self.q_rad[rows])
        points -= self.reference_mm
        self._keep(parameters, points)
        return points

    def _known(self, parameters: ParameterSet) -> np.ndarray | None:
        for known, found in self._recent:
            if known is parameters or known == parameters:
                return found
        return None

    def _keep(self, parameters: ParameterSet, errors: np.ndarray) -> None:
        """Keep these errors (read-only from now on) for a set equal to `parameters`."""
        errors.setflags(write=False)
        self._recent = [(parameters, errors), *self._recent[: _KEPT - 1]]

    def nuisance_start(self, parameters: ParameterSet) -> np.ndarray:
        return np.zeros(0)

    def linearise(
        self, parameters: ParameterSet, nuisance: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        points, jac = self.temperatures.jacobian(parameters, self.q_rad)
        residuals = points.reshape(-1) - self._reference
        if self._known(parameters) is None:
            self._keep(parameters, residuals.reshape(3, -1).T)
        arm = jac.reshape(jac.shape[0], -1).T
        return self._weigh(residuals), self._weigh(arm), np.zeros((self.equations, 0))

    def residuals(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        return self._weigh(self.errors(parameters).T.reshape(-1))

    def generic_jacobian(
        self, parameters: ParameterSet
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        poses = np.radians(generic_poses())
        jac = self.temperatures.structural_jacobian(parameters, poses)
        arm = jac.reshape(jac.shape[0], -1).T
        return arm, np.zeros((arm.shape[0], 0)), np.zeros(0)

    def point_errors(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        return self.errors(parameters)

    def statistics(self, before: State, after: State) -> dict[str, dict[str, Any]]:
        return {
            "reference_points": {
                "poses": self.poses,
                **dict(
                    zip(
                        ("before", "after"),
                        paired_statistics(self.errors(before[0]), self.errors(after[0])),
                        strict=True,
                    )
                ),
            }
        }

    def artefacts(self, nuisance: np.ndarray, uncertainty: np.ndarray | None) -> list[dict]:
        return []


def minimum_poses(parameter_count: int) -> int:
    """The paper's rule: three equations per pose, at least one equation per free parameter."""
    return math.ceil(parameter_count / 3)
