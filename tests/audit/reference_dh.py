"""An independent Denavit-Hartenberg model, written from docs/interfaces.md alone.

Nothing here imports the project's kinematics: every figure the audit compares is computed
twice, once by the project and once by this plain 4x4-matrix reading of eq. (1)-(3),
T_{i-1,i} = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), P = T_06 [probe, 1].

A geometry is a dict {name: value} over the 27 names of docs/interfaces.md, in mm and degrees.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares

NAMES: tuple[str, ...] = (
    *(f"{kind}{i}" for kind in ("a", "d", "theta", "alpha") for i in range(1, 7)),
    "probe_x",
    "probe_y",
    "probe_z",
)
PAPER_FREE: tuple[str, ...] = tuple(n for n in NAMES if n not in ("probe_x", "probe_y"))
Geometry = Mapping[str, float]
DEGREE = np.pi / 180.0


def rot_z(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros((*np.shape(angle), 4, 4), dtype=np.result_type(angle, float))
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1] = c, -s, s, c
    m[..., 2, 2] = m[..., 3, 3] = 1.0
    return m


def rot_x(angle: complex) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def translation(x: complex, y: complex, z: complex) -> np.ndarray:
    m = np.eye(4, dtype=np.result_type(x, y, z, float))
    m[:3, 3] = (x, y, z)
    return m


def poses(geometry: Geometry, q_deg: np.ndarray) -> np.ndarray:
    """(N, 6) degrees -> (N, 4, 4): T_06 with the probe tip as its translation."""
    q = np.radians(np.atleast_2d(np.asarray(q_deg, dtype=float)))
    total = np.broadcast_to(np.eye(4), (q.shape[0], 4, 4))
    for i in range(6):
        j = i + 1
        joint = rot_z(q[:, i] + geometry[f"theta{j}"] * DEGREE)
        fixed = (
            translation(0.0, 0.0, geometry[f"d{j}"])
            @ translation(geometry[f"a{j}"], 0.0, 0.0)
            @ rot_x(geometry[f"alpha{j}"] * DEGREE)
        )
        total = total @ joint @ fixed
    probe = np.array([geometry["probe_x"], geometry["probe_y"], geometry["probe_z"], 1.0])
    result = total.astype(np.result_type(total, probe))
    result[:, :, 3] = total @ probe
    return result


def points(geometry: Geometry, q_deg: np.ndarray) -> np.ndarray:
    """(N, 6) degrees -> (N, 3) probe tips, mm (eq. 3)."""
    return poses(geometry, q_deg)[:, :3, 3]


def jacobian(
    geometry: Geometry, q_deg: np.ndarray, names: Sequence[str] = NAMES, step: float = 1e-5
) -> np.ndarray:
    """(N, 3, k) central differences: mm per mm and mm per degree."""
    columns = []
    for name in names:
        ahead = points({**geometry, name: geometry[name] + step}, q_deg)
        behind = points({**geometry, name: geometry[name] - step}, q_deg)
        columns.append((ahead - behind) / (2.0 * step))
    return np.stack(columns, axis=-1)


def exact_jacobian(geometry: Geometry, q_deg: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """(3N, k) complex-step derivatives: exact to rounding, so structural zeros stay at 1e-15.

    Im f(x + ih) / h has no subtraction, hence no cancellation; the rank test needs that
    contrast, central differences leave 1e-8 of noise on the smallest singular values.
    """
    step = 1e-30
    columns = [
        points({**geometry, name: geometry[name] + 1j * step}, q_deg).imag.ravel() / step
        for name in names
    ]
    return np.column_stack(columns)


def numerical_rank(matrix: np.ndarray, tolerance: float = 1e-9) -> tuple[int, np.ndarray]:
    """Rank of a tall matrix after scaling each column to unit RMS, and its singular values.

    With exact (complex-step) columns structural zeros sit near 1e-15 of the largest singular
    value and genuine ones of generic poses above 1e-5.
    """
    rms = np.sqrt(np.mean(matrix**2, axis=0))
    scaled = matrix / np.where(rms > 0.0, rms, 1.0)
    sigma = np.linalg.svd(scaled, compute_uv=False)
    return int(np.count_nonzero(sigma > tolerance * sigma[0])), sigma / sigma[0]


def fit_reference(
    nominal: Geometry, names: Sequence[str], q_deg: np.ndarray, reference_mm: np.ndarray
) -> dict[str, float]:
    """scipy least_squares (trust region, 3-point numerical Jacobian) over `names`."""
    start = np.array([nominal[n] for n in names])

    def geometry(values: np.ndarray) -> dict[str, float]:
        return {**nominal, **dict(zip(names, map(float, values), strict=True))}

    def residual(values: np.ndarray) -> np.ndarray:
        return (points(geometry(values), q_deg) - reference_mm).ravel()

    found = least_squares(
        residual, start, jac="3-point", x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15
    )
    return geometry(found.x)


def kabsch_rms(found: np.ndarray, truth: np.ndarray) -> float:
    """RMS distance between two point clouds after the best rigid alignment, mm."""
    a, b = found - found.mean(axis=0), truth - truth.mean(axis=0)
    u, _, vt = np.linalg.svd(a.T @ b)
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    aligned = a @ (vt.T @ flip @ u.T).T
    return float(np.sqrt(np.mean(np.sum((aligned - b) ** 2, axis=1))))
