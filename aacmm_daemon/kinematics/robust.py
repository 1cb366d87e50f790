"""Robust estimation: Huber IRLS with a scale from the data, and a stated rejection rule.

Observations are grouped by point: the three rows of a reference point or a seat touch, the one
row of a sphere point. A distance (a bar length) is never down-weighted: each one carries the
scale of the whole calibration, and its consistency is the chi-square test of its kind instead.

Scale. Per kind (reference, seat, sphere), s = 1.4826 · median |r| over the kind's rows, times
sqrt(m / (m - n)) for the n unknowns fitted to m rows (the residuals of a fit are smaller than
the noise by that factor on average); a kind with fewer than MIN_SCALE_ROWS rows uses the pooled
scale of all point rows. The scale is never taken below FLOOR_MM, so rounding in a noise-free
fit is never an outlier.

Standardised residual of a point with k rows: t^2 = sum over its rows of r^2 / (s^2 + q^2), its
Mahalanobis length, where q^2 is the variance that quantizing the joint angles alone gives that
row: sum_j (dr/dq_j)^2 step_j^2 / 12 for encoder steps step_j (known from the arm; 0 when none
is given). A point is judged against the noise its own pose can show: on references far better
than the encoders, the residuals are the quantization, which grows with the lever arm, and a
stretched pose would otherwise look like a blunder. (s, a median, includes the typical point's
quantization too, so on such data the test is up to sqrt(2) milder; where the reference noise
dominates, q is negligible.)
- Rejection: t^2 > chi2_k quantile at 1 - REJECT_ALPHA / G (G points: a family-wise 1 % chance
  that a clean data set loses a point). A rejected point gets weight 0.
- Huber: a point with t > c, c^2 the chi2_k quantile at HUBER_QUANTILE, gets weight c / t.
`auto` fits by plain least squares and switches to the robust fit only when some point is
beyond the rejection threshold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
from scipy.special import gammaincinv

from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.jacobian import INDEX
from aacmm_daemon.kinematics.observations import ResidualBlock
from aacmm_daemon.kinematics.parameters import JOINTS, ParameterSet
from aacmm_daemon.kinematics.solver import Solution, solve

Linearisation = tuple[np.ndarray, np.ndarray, np.ndarray]

RobustMode = Literal["off", "huber", "auto"]
POINT_KINDS = ("reference", "seat", "sphere")
"""Kinds whose observations are points (may be down-weighted); any other kind's rows, such as
a distance, always keep weight 1."""
ROBUST_MODES: tuple[str, ...] = ("off", "huber", "auto")
REJECT_ALPHA = 0.01
HUBER_QUANTILE = 0.95
MAD_TO_SIGMA = 1.4826
MIN_SCALE_ROWS = 30
FLOOR_MM = 1e-6
MAX_REWEIGHTS = 20
WEIGHT_TOLERANCE = 1e-3
THETA_COLUMNS = [INDEX[f"theta{j}"] for j in range(1, JOINTS + 1)]
"""The joint offsets' Jacobian columns: a row's derivatives in the joint angles."""


def check_mode(mode: str) -> RobustMode:
    if mode not in ROBUST_MODES:
        raise CalibrationError(f"robust must be one of {', '.join(ROBUST_MODES)}, got {mode!r}")
    return mode  # type: ignore[return-value]


def encoder_steps_rad(resolution_deg: object) -> np.ndarray | None:
    """The joints' encoder steps (one value for all, or one per joint; degrees) in radians,
    checked; None when none is given."""
    if resolution_deg is None:
        return None
    try:
        steps = np.broadcast_to(np.asarray(resolution_deg, dtype=float), (JOINTS,))
    except (TypeError, ValueError):
        raise CalibrationError(
            f"joint_resolution_deg must be one number or {JOINTS}, in degrees"
        ) from None
    if not (np.all(np.isfinite(steps)) and np.all(steps >= 0.0) and np.all(steps <= 360.0)):
        raise CalibrationError(
            "joint_resolution_deg must be between 0 and 360 degrees (the encoder step: 360 / "
            "counts per revolution)"
        )
    return np.radians(steps)


@dataclass(frozen=True)
class Groups:
    """Which point each row of the stacked blocks belongs to, and what the points are."""

    rows: np.ndarray
    """(m,) point index of each row."""
    kind: tuple[str, ...]
    """Per point: reference, seat, length or sphere (the uncertainty_mm keys)."""
    block: np.ndarray
    local: np.ndarray
    """Per point: its block, and its index among that block's points."""
    size: np.ndarray
    """Per point: its rows."""
    rejectable: np.ndarray
    """Per point: whether it may be down-weighted (the POINT_KINDS)."""
    reject: np.ndarray
    corner: np.ndarray
    """Per point: the rejection threshold k and the Huber corner c, in units of t."""
    kinds: tuple[str, ...]
    code: np.ndarray
    """The kinds present, in order of first appearance, and per point its kind's index there:
    per-kind sums over rows are then integer compares, not string compares."""

    @property
    def count(self) -> int:
        return len(self.kind)


def _block_points(block: ResidualBlock) -> tuple[np.ndarray, list[tuple[str, int]], np.ndarray]:
    """Row -> local point, the block's points as runs of (kind, count), each point's index
    within its kind."""
    m = block.equations
    if block.kind == "reference_points":
        n = m // 3
        return np.tile(np.arange(n), 3), [("reference", n)], np.arange(n)
    if block.kind.startswith("fixed_points"):
        n = int(block.poses)  # type: ignore[attr-defined]
        d = m - 3 * n
        rows = np.r_[np.tile(np.arange(n), 3), n + np.arange(d)]
        return rows, [("seat", n), ("length", d)], np.r_[np.arange(n), np.arange(d)]
    if block.kind == "spheres":
        return np.arange(m), [("sphere", m)], np.arange(m)
    return np.arange(m), [(block.kind, m)], np.arange(m)


def observation_groups(blocks: list[ResidualBlock]) -> Groups:
    rows, runs, owner, local = [], [], [], []
    start = 0
    for index, block in enumerate(blocks):
        block_rows, block_runs, block_local = _block_points(block)
        count = sum(n for _, n in block_runs)
        rows.append(block_rows + start)
        runs += block_runs
        owner.append(np.full(count, index))
        local.append(block_local)
        start += count
    kinds = tuple(dict.fromkeys(k for k, n in runs if n))
    code = np.repeat(
        np.array([kinds.index(k) if n else 0 for k, n in runs], dtype=int),
        np.array([n for _, n in runs], dtype=int),
    )
    row_index = np.concatenate(rows)
    size = np.bincount(row_index, minlength=start)
    rejectable = np.array([k in POINT_KINDS for k in kinds], dtype=bool)[code]
    kind: list[str] = []
    for name, n in runs:
        kind += [name] * n
    reject, corner = _thresholds(size, int(np.count_nonzero(rejectable)))
    return Groups(
        rows=row_index,
        kind=tuple(kind),
        block=np.concatenate(owner),
        local=np.concatenate(local),
        size=size,
        rejectable=rejectable,
        reject=reject,
        corner=corner,
        kinds=kinds,
        code=code,
    )


def _mad_scale(values: np.ndarray) -> float:
    if not values.size:
        return 0.0
    # np.median's two middle values and their mean, without its checks (half its time).
    n = values.size
    middle = np.partition(np.abs(values), [(n - 1) // 2, n // 2])
    return MAD_TO_SIGMA * float((middle[(n - 1) // 2] + middle[n // 2]) / 2.0)


def quantization_variance(pieces: Sequence[Linearisation], steps_rad: np.ndarray) -> np.ndarray:
    """Per row, the variance (weighted residual units) the joint angles' quantization gives:
    the arm Jacobian's theta_j column is the row's derivative in joint angle j."""
    arm = np.concatenate([p[1][:, THETA_COLUMNS] for p in pieces])
    return (arm * arm) @ (steps_rad * steps_rad / 12.0)


def standardised(
    residuals: np.ndarray,
    groups: Groups,
    unknowns: int,
    weights: np.ndarray,
    quantization: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[str, float]]:
    """Each point's t, and the robust scale of each kind (weighted residual units)."""
    row_code = groups.code[groups.rows]
    used = weights[groups.rows] > 0.0
    rows = int(np.count_nonzero(used))
    inflation = np.sqrt(rows / (rows - unknowns)) if rows > unknowns else 1.0
    point_rows = groups.rejectable[groups.rows] & used
    pooled = _mad_scale(residuals[point_rows]) * inflation
    scales: dict[str, float] = {}
    for code, name in enumerate(groups.kinds):
        mine = (row_code == code) & used
        same = np.array_equal(mine, point_rows)  # the only point kind: its median is known
        own = pooled if same else _mad_scale(residuals[mine]) * inflation
        scales[name] = float(
            max(own if np.count_nonzero(mine) >= MIN_SCALE_ROWS else pooled, FLOOR_MM)
        )
    per_point = np.array([scales[k] for k in groups.kinds])[groups.code]
    if quantization is None:
        squares = np.bincount(groups.rows, residuals * residuals, minlength=groups.count)
        return np.sqrt(squares) / per_point, scales
    variance = per_point[groups.rows] ** 2 + quantization
    squares = np.bincount(groups.rows, residuals * residuals / variance, minlength=groups.count)
    return np.sqrt(squares), scales


def _chi2_quantile(probability: float, rows: int) -> float:
    """chi2.ppf(probability, rows): scipy.stats computes it as this, after checks that take
    fifty times as long."""
    return 2.0 * float(gammaincinv(rows / 2.0, probability))


@lru_cache(maxsize=256)
def _quantiles(rows: int, points: int) -> tuple[float, float]:
    """sqrt of the chi-square quantiles for a point of `rows` rows among `points` points."""
    reject = float(np.sqrt(_chi2_quantile(1.0 - REJECT_ALPHA / max(points, 1), rows)))
    return reject, float(np.sqrt(_chi2_quantile(HUBER_QUANTILE, rows)))


def _thresholds(size: np.ndarray, points: int) -> tuple[np.ndarray, np.ndarray]:
    """Per point: the rejection threshold k and the Huber corner c (in units of t)."""
    rows = np.maximum(size, 1)
    table = np.zeros((int(rows.max(initial=1)) + 1, 2))  # by row count: a point has 1 to 3
    for count in np.flatnonzero(np.bincount(rows)):
        table[count] = _quantiles(int(count), points)
    return table[rows, 0], table[rows, 1]


def huber_weights(t: np.ndarray, groups: Groups) -> np.ndarray:
    reject, corner = groups.reject, groups.corner
    weights = np.where(t > corner, corner / np.maximum(t, 1e-300), 1.0)
    weights[t > reject] = 0.0
    weights[~groups.rejectable] = 1.0
    return weights


class Reweighted:
    """A block whose rows are multiplied by the square roots of robust point weights."""

    def __init__(self, block: ResidualBlock, row_weights: np.ndarray) -> None:
        self.block = block
        self.kind = block.kind
        self.equations = block.equations
        self.nuisance_names = block.nuisance_names
        self._root = np.sqrt(row_weights)

    def nuisance_start(self, parameters: ParameterSet) -> np.ndarray:
        return self.block.nuisance_start(parameters)

    def generic_jacobian(self, parameters: ParameterSet) -> Linearisation:
        return self.block.generic_jacobian(parameters)

    def linearise(self, parameters: ParameterSet, nuisance: np.ndarray) -> Linearisation:
        r, arm, own = self.block.linearise(parameters, nuisance)
        root = self._root
        return r * root, arm * root[:, None], own * root[:, None]

    def residuals(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        return self.block.residuals(parameters, nuisance) * self._root


def row_weights(
    weights: np.ndarray, groups: Groups, blocks: list[ResidualBlock]
) -> list[np.ndarray]:
    """Point weights spread over each block's rows."""
    per_row = weights[groups.rows]
    out, start = [], 0
    for block in blocks:
        out.append(per_row[start : start + block.equations])
        start += block.equations
    return out


@dataclass(frozen=True)
class RobustFit:
    """The final solution, every point's weight and standardised residual, and how it came."""

    solution: Solution
    groups: Groups
    weights: np.ndarray
    standardised: np.ndarray
    scales: dict[str, float]
    mode: str
    robust: bool
    reweights: int
    steps_rad: np.ndarray | None = None
    """The encoder steps the rule allowed for, if any."""

    @property
    def outliers(self) -> np.ndarray:
        return (self.standardised > self.groups.reject) & self.groups.rejectable

    @property
    def rows_used(self) -> int:
        return int(np.count_nonzero(self.weights[self.groups.rows] > 0.0))


def _raw_residuals(blocks: list[ResidualBlock], solution: Solution) -> np.ndarray:
    return np.concatenate(
        [
            b.linearise(solution.parameters, n)[0]
            for b, n in zip(blocks, solution.nuisance, strict=True)
        ]
    )


def robust_fit(
    blocks: list[ResidualBlock],
    solution: Solution,
    kept: list[int],
    mode: RobustMode,
    max_iterations: int,
    steps_rad: np.ndarray | None = None,
) -> RobustFit:
    """Reweight a least-squares solution by Huber IRLS when `mode` asks (or `auto` finds) it;
    `steps_rad`: the encoder step of each joint, if known."""
    groups = observation_groups(blocks)
    unknowns = solution.normal.shape[0]
    weights = np.ones(groups.count)
    quantization = (
        None
        if steps_rad is None or not np.any(steps_rad)
        else quantization_variance(solution.pieces, steps_rad)
    )
    t, scales = standardised(
        np.concatenate([p[0] for p in solution.pieces]), groups, unknowns, weights, quantization
    )
    beyond = (t > groups.reject) & groups.rejectable
    robust = mode == "huber" or (mode == "auto" and bool(np.any(beyond)))
    rounds = 0
    while robust and rounds < MAX_REWEIGHTS and solution.converged:
        new = huber_weights(t, groups)
        if rounds and float(np.max(np.abs(new - weights))) < WEIGHT_TOLERANCE:
            break
        weights, rounds = new, rounds + 1
        weighted: list[ResidualBlock] = [
            Reweighted(b, w)
            for b, w in zip(blocks, row_weights(weights, groups, blocks), strict=True)
        ]
        solution = solve(
            weighted,
            solution.parameters,
            kept,
            nuisance=solution.nuisance,
            max_iterations=max_iterations,
        )
        t, scales = standardised(
            _raw_residuals(blocks, solution), groups, unknowns, weights, quantization
        )
    steps = None if quantization is None else steps_rad
    return RobustFit(solution, groups, weights, t, scales, mode, robust, rounds, steps)
