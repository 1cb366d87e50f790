"""Inverse kinematics for a probe-tip position, and the many articulations that reach it.

Six joints against three positional constraints leave a three-dimensional family of poses for
every reachable point. The single-point articulation test and cone-seat calibration need many
*different* members of that family, so the solver is run from seeded random starts and the
solutions are thinned to well-separated, well-conditioned ones.

Units: targets in mm, joint angles in degrees (wrapped to (-180, 180]; articulations give them
within the arm's joint ranges); Jacobians are in mm per radian, the natural unit for their
singular values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aacmm_daemon.kinematics.forward import joint_transforms
from aacmm_daemon.kinematics.parameters import JOINTS, ParameterSet
from aacmm_daemon.kinematics.workspace import workspace_of

DEFAULT_MIN_SIGMA_MM = 50.0
"""Smallest accepted σ_min of the position Jacobian (mm/rad): below it a pose is near-singular,
so a small encoder error moves the tip a lot in one direction and a seat cannot be held."""

_AXIS_WEIGHT_MM = 500.0  # one radian of probe-axis error weighs like 500 mm of position error
_AXIS_TOLERANCE_RAD = 1e-12
_MAX_STEP_RAD = 0.5
_DAMPING_FLOOR_MM = 1e-9


class InverseKinematicsError(ValueError):
    """No (or not enough) articulations reach a target: the message says what to change."""


@dataclass(frozen=True)
class Approach:
    """Keep the probe axis within `max_tilt_deg` of `direction` (base frame, need not be unit).

    The probe axis points from the wrist towards the ball: a probe seated from above in a cone on
    a table has an approach direction of (0, 0, -1).
    """

    direction: tuple[float, float, float]
    max_tilt_deg: float = 45.0

    def __post_init__(self) -> None:
        try:
            vector = np.asarray(self.direction, dtype=float)
        except (TypeError, ValueError):
            vector = np.zeros(0)
        if vector.shape != (3,) or not np.all(np.isfinite(vector)) or np.linalg.norm(vector) == 0:
            raise InverseKinematicsError(
                f"approach direction must be a non-zero 3-vector, got {self.direction!r}"
            )
        if not 0.0 <= self.max_tilt_deg <= 180.0:
            raise InverseKinematicsError(
                f"max_tilt_deg must be within [0, 180], got {self.max_tilt_deg!r}"
            )
        object.__setattr__(self, "direction", tuple(float(v) for v in vector))

    def unit(self) -> np.ndarray:
        vector = np.asarray(self.direction)
        return vector / np.linalg.norm(vector)


@dataclass(frozen=True, eq=False)
class Solution:
    """A batch of IK results; `converged` marks the rows that meet the tolerances."""

    q_deg: np.ndarray
    error_mm: np.ndarray
    axis_error_deg: np.ndarray
    converged: np.ndarray


def wrap_deg(q_deg: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-180, 180], the encoder convention of the wire protocol."""
    return 180.0 - np.mod(180.0 - np.asarray(q_deg, dtype=float), 360.0)


def _probe_direction(parameters: ParameterSet) -> np.ndarray:
    probe = np.asarray(parameters.probe_mm)
    length = float(np.linalg.norm(probe))
    return probe / length if length > 1.0 else np.array([0.0, 0.0, 1.0])


def _state(
    parameters: ParameterSet, q_deg: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tip (N,3), position Jacobian (N,3,6), probe axis (N,3) and its Jacobian (N,3,6)."""
    t = joint_transforms(parameters, q_deg)
    n = t.shape[0]
    frames = np.empty((n, JOINTS + 1, 4, 4))
    frames[:, 0] = np.eye(4)
    for i in range(JOINTS):
        frames[:, i + 1] = frames[:, i] @ t[:, i]
    rotation = frames[:, -1, :3, :3]
    tip = frames[:, -1, :3, 3] + rotation @ np.asarray(parameters.probe_mm)
    axis = rotation @ _probe_direction(parameters)
    z = frames[:, :-1, :3, 2]
    origins = frames[:, :-1, :3, 3]
    jacobian = np.cross(z, tip[:, None, :] - origins).transpose(0, 2, 1)
    axis_jacobian = np.cross(z, axis[:, None, :]).transpose(0, 2, 1)
    return tip, jacobian, axis, axis_jacobian


def _as_poses(q_deg: np.ndarray) -> np.ndarray:
    q = np.asarray(q_deg, dtype=float)
    q = q[None, :] if q.ndim == 1 else q
    if q.ndim != 2 or q.shape[1] != JOINTS or not np.all(np.isfinite(q)):
        raise InverseKinematicsError(f"joint angles must be finite with shape (N, {JOINTS})")
    return q


def position_jacobian(parameters: ParameterSet, q_deg: np.ndarray) -> np.ndarray:
    """(N, 6) degrees -> (N, 3, 6) dP/dq in mm per radian: column i is z_{i-1} × (P − o_{i-1})."""
    return _state(parameters, _as_poses(q_deg))[1]


def probe_axes(parameters: ParameterSet, q_deg: np.ndarray) -> np.ndarray:
    """(N, 6) degrees -> (N, 3) unit probe axes in the base frame.

    The axis is the probe offset's direction in frame 6 (from the wrist towards the ball), or
    frame 6's z axis for a probe shorter than 1 mm.
    """
    return _state(parameters, _as_poses(q_deg))[2]


def smallest_singular_values(parameters: ParameterSet, q_deg: np.ndarray) -> np.ndarray:
    """(N,) σ_min of the position Jacobian, mm/rad: how far each pose is from a singularity."""
    return np.linalg.svd(position_jacobian(parameters, q_deg), compute_uv=False)[:, -1]


def _perpendicular_basis(axes: np.ndarray) -> np.ndarray:
    """(N, 2, 3): two unit vectors orthogonal to each axis, so that 'u ∥ a' is two equations."""
    helper = np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    first = np.cross(axes, helper)
    first /= np.linalg.norm(first, axis=1, keepdims=True)
    return np.stack([first, np.cross(axes, first)], axis=1)


def _residual(
    parameters: ParameterSet, q_rad: np.ndarray, targets: np.ndarray, basis: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residual (N,k), Jacobian (N,k,6) and probe axes, with k = 3 or 5 (axis constrained)."""
    tip, jacobian, axis, axis_jacobian = _state(parameters, np.degrees(q_rad))
    residual, matrix = targets - tip, jacobian
    if basis is not None:
        weight = _AXIS_WEIGHT_MM
        residual = np.concatenate([residual, -weight * np.einsum("nkj,nj->nk", basis, axis)], 1)
        matrix = np.concatenate([matrix, weight * (basis @ axis_jacobian)], axis=1)
    return residual, matrix, axis


def solve(
    parameters: ParameterSet,
    target_mm: np.ndarray,
    start_deg: np.ndarray,
    *,
    axis: np.ndarray | None = None,
    tolerance_mm: float = 1e-10,
    max_iterations: int = 100,
) -> Solution:
    """Levenberg-Marquardt from each start: damped minimum-norm steps, Gauss-Newton near the end.

    `target_mm` is (3,) or (N, 3), `start_deg` (N, 6); `axis` optionally fixes the probe axis
    ((3,) or (N, 3)), turning three constraints into five. The minimum-norm step keeps each
    solution close to its start, which is what makes random starts give different articulations.
    """
    start = _as_poses(start_deg)
    n = start.shape[0]
    targets = np.broadcast_to(np.asarray(target_mm, dtype=float), (n, 3)).copy()
    if not np.all(np.isfinite(targets)):
        raise InverseKinematicsError("the target must be a finite point in mm")
    basis = wanted = None
    if axis is not None:
        wanted = np.broadcast_to(np.asarray(axis, dtype=float), (n, 3)).copy()
        wanted /= np.linalg.norm(wanted, axis=1, keepdims=True)
        basis = _perpendicular_basis(wanted)
    q = np.radians(start)
    damping = np.full(n, 1.0)
    residual, matrix, probe_axis = _residual(parameters, q, targets, basis)
    cost = np.einsum("nk,nk->n", residual, residual)
    for _ in range(max_iterations):
        if np.all(_done(residual, tolerance_mm)):
            break
        normal = matrix @ matrix.transpose(0, 2, 1)
        normal += damping[:, None, None] ** 2 * np.eye(matrix.shape[1])
        step = np.einsum("nkj,nk->nj", matrix, np.linalg.solve(normal, residual[..., None])[..., 0])
        length = np.linalg.norm(step, axis=1, keepdims=True)
        step *= np.minimum(1.0, _MAX_STEP_RAD / np.maximum(length, 1e-300))
        trial_residual, trial_matrix, trial_axis = _residual(parameters, q + step, targets, basis)
        trial_cost = np.einsum("nk,nk->n", trial_residual, trial_residual)
        better = trial_cost < cost
        q[better] += step[better]
        residual[better], matrix[better] = trial_residual[better], trial_matrix[better]
        probe_axis[better], cost[better] = trial_axis[better], trial_cost[better]
        damping = np.where(better, np.maximum(damping / 4.0, _DAMPING_FLOOR_MM), damping * 8.0)
    error = np.linalg.norm(residual[:, :3], axis=1)
    axis_error = np.zeros(n)
    if wanted is not None:
        sine = np.linalg.norm(np.cross(probe_axis, wanted), axis=1)
        axis_error = np.degrees(np.arctan2(sine, np.einsum("nj,nj->n", probe_axis, wanted)))
    converged = _done(residual, tolerance_mm) & (axis_error < 1e-6)
    return Solution(wrap_deg(np.degrees(q)), error, axis_error, converged)


def _done(residual: np.ndarray, tolerance_mm: float) -> np.ndarray:
    position = np.linalg.norm(residual[:, :3], axis=1) <= tolerance_mm
    if residual.shape[1] == 3:
        return position
    axis = np.linalg.norm(residual[:, 3:], axis=1) <= _AXIS_WEIGHT_MM * _AXIS_TOLERANCE_RAD
    return position & axis


def random_axes(approach: Approach, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) unit vectors uniform over the spherical cap of the approach cone."""
    centre = approach.unit()
    cos_min = np.cos(np.radians(approach.max_tilt_deg))
    cos_tilt = rng.uniform(cos_min, 1.0, count)
    azimuth = rng.uniform(0.0, 2.0 * np.pi, count)
    sin_tilt = np.sqrt(1.0 - cos_tilt**2)
    b1, b2 = _perpendicular_basis(centre[None, :])[0]
    return (
        cos_tilt[:, None] * centre
        + (sin_tilt * np.cos(azimuth))[:, None] * b1
        + (sin_tilt * np.sin(azimuth))[:, None] * b2
    )


def _reach_bound_mm(parameters: ParameterSet) -> float:
    links = np.hypot(parameters.a_mm[1:], parameters.d_mm[1:]).sum()
    return float(abs(parameters.a_mm[0]) + links + np.linalg.norm(parameters.probe_mm))


def joint_spread_deg(a_deg: np.ndarray, b_deg: np.ndarray) -> np.ndarray:
    """Largest wrapped joint difference between poses (broadcasting): how different two are."""
    return np.max(np.abs(wrap_deg(np.asarray(a_deg) - np.asarray(b_deg))), axis=-1)


def articulations(
    parameters: ParameterSet,
    target_mm: np.ndarray,
    count: int,
    rng: np.random.Generator,
    *,
    approach: Approach | None = None,
    min_spread_deg: float = 15.0,
    min_sigma_mm: float = DEFAULT_MIN_SIGMA_MM,
    max_attempts: int | None = None,
) -> np.ndarray:
    """(count, 6) degrees: different poses that all put the probe tip on `target_mm`.

    Every pair differs by at least `min_spread_deg` in some joint, every pose has a position
    Jacobian with σ_min >= `min_sigma_mm`, every joint is within the arm's joint ranges (its
    `joint_ranges_deg`, as a real arm stops; the angle given as in that range), and with an
    `approach` every probe axis lies inside its cone (each solve fixes the axis to a random
    direction drawn from that cone).
    """
    target = np.asarray(target_mm, dtype=float)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise InverseKinematicsError(f"target must be a finite point [x, y, z] in mm, got {target}")
    if count < 1:
        raise InverseKinematicsError(f"count must be at least 1, got {count}")
    shoulder = np.array([0.0, 0.0, parameters.d_mm[0]])
    distance, reach = float(np.linalg.norm(target - shoulder)), _reach_bound_mm(parameters)
    if distance > reach:
        raise InverseKinematicsError(
            f"target {_fmt(target)} mm is {distance:.1f} mm from the shoulder; this arm reaches "
            f"at most {reach:.1f} mm"
        )
    budget = max_attempts if max_attempts is not None else 40 * count + 200
    batch = max(16, 2 * count)
    workspace = workspace_of(parameters)
    accepted: list[np.ndarray] = []
    closest, tried, solved, stopped = np.inf, 0, 0, 0
    while len(accepted) < count and tried < budget:
        size = min(batch, budget - tried)
        tried += size
        starts = workspace.draw(size, rng)
        axes = random_axes(approach, size, rng) if approach is not None else None
        solution = solve(parameters, target, starts, axis=axes)
        closest = min(closest, float(solution.error_mm.min()))
        good = solution.converged.copy()
        solved += int(good.sum())
        beyond = good & ~workspace.contains(solution.q_deg)
        stopped += int(beyond.sum())
        good &= ~beyond
        if good.any():
            sigma = smallest_singular_values(parameters, solution.q_deg[good])
            good[np.flatnonzero(good)[sigma < min_sigma_mm]] = False
        for q in workspace.in_range(solution.q_deg[good]):
            if not accepted or joint_spread_deg(np.array(accepted), q).min() >= min_spread_deg:
                accepted.append(q)
                if len(accepted) == count:
                    break
    if solved == 0:
        raise InverseKinematicsError(
            f"target {_fmt(target)} mm is out of reach"
            + (" with the requested probe approach" if approach is not None else "")
            + f": the nearest of {tried} attempts stayed {closest:.3f} mm away"
        )
    if solved == stopped:
        raise InverseKinematicsError(
            f"target {_fmt(target)} mm is out of reach within the arm's joint ranges: all "
            f"{solved} articulations that reach it turn a joint beyond its stop"
        )
    if len(accepted) < count:
        raise InverseKinematicsError(
            f"only {len(accepted)} of {count} sufficiently different articulations reach "
            f"{_fmt(target)} mm (spread >= {min_spread_deg} deg, sigma_min >= {min_sigma_mm} "
            "mm/rad, within the joint ranges); ask for fewer, lower the spread, or widen the "
            "approach cone"
        )
    return np.array(accepted)


def _fmt(point: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in point) + "]"
