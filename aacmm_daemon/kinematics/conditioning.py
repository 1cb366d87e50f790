"""Whether a pose set can tell the kept parameters apart, and how well it sees them.

Structural dependencies are found on a fixed set of generic poses (identifiability.py), so they
are a property of the geometry, not of the technician's poses. The poses are then checked: the
reduced Jacobian (fixed parameters removed) of the observed poses must have no normalised
singular value below SENSITIVITY_TOLERANCE. A value s means that some combination of parameter
changes, worth 1 mm rms of observation change if each part acted alone, changes the
observations by only s mm rms together; below 1e-4 a 1 µm error of the reference instrument can
move the parameters by an amount worth 10 mm at the probe. Random poses give about 3e-2 (9
poses) to 1e-1 (50 poses); one joint held within ±1° gives about 2e-3, a joint that never moves
1e-16. A pose set below the tolerance raises CalibrationError naming the parameters of the
weakest combination (and any joint that hardly moved).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.identifiability import column_scales, triangular_factor
from aacmm_daemon.kinematics.parameters import is_parameter, joint_of

SENSITIVITY_TOLERANCE = 1e-4


def gram_scales(gram: np.ndarray, rows: int) -> np.ndarray:
    """Per column of J^T J over `rows` rows: the column's RMS (1 for a column of no effect),
    the scaling of `column_scales` read from the Gram matrix's diagonal."""
    diagonal = np.diag(gram)
    return np.where(diagonal > 0.0, np.sqrt(diagonal / max(rows, 1)), 1.0)


def reduced_singular_values(jacobian: np.ndarray, nuisance: int) -> np.ndarray:
    """Normalised singular values of the columns after the first `nuisance`, those projected out.

    What the observations say about the arm once the artefact positions are estimated with it:
    the trailing block of R in a QR of the column-scaled Jacobian (its Gram matrix is the Schur
    complement). Normalised as in `analyse_matrix`.
    """
    scaled = jacobian / column_scales(jacobian)
    factor = np.linalg.qr(scaled, mode="r") if nuisance else triangular_factor(scaled)
    values = np.zeros(jacobian.shape[1] - nuisance)
    found = np.linalg.svd(factor[nuisance:, nuisance:], compute_uv=False)
    values[: found.size] = found
    return values / np.sqrt(max(jacobian.shape[0], 1))


def gram_singular_values(gram: np.ndarray, nuisance: int, rows: int) -> np.ndarray:
    """`reduced_singular_values` from J^T J instead of J: the Schur complement's eigenvalues.

    Squaring costs half the digits, so structural zeros read about 1e-8 instead of 1e-16;
    the rank is decided elsewhere (on generic poses), these values are for the report.
    """
    scales = gram_scales(gram, rows)
    scaled = gram / np.outer(scales, scales)
    if nuisance:
        own, cross = scaled[:nuisance, :nuisance], scaled[:nuisance, nuisance:]
        scaled = scaled[nuisance:, nuisance:] - cross.T @ np.linalg.solve(own, cross)
    values = np.sqrt(np.clip(np.linalg.eigvalsh(scaled), 0.0, None))[::-1]
    return values / np.sqrt(max(rows, 1))


def weakest_sensitivity(
    jacobian: np.ndarray, names: Sequence[str]
) -> tuple[float, dict[str, float]]:
    """Normalised smallest singular value of a Jacobian and its direction (scaled components).

    The figure is the same for J and for any R with R^T R = J^T J (the normalisation is per
    unit-RMS column), so a triangular factor can stand in for a tall Jacobian.
    """
    scales = column_scales(jacobian)
    _, sigma, vt = np.linalg.svd(triangular_factor(jacobian / scales))
    if sigma.size < len(names):
        return 0.0, dict(zip(names, vt[-1], strict=True))
    return float(sigma[-1]) / np.sqrt(jacobian.shape[0]), dict(zip(names, vt[-1], strict=True))


def gram_sensitivity(
    gram: np.ndarray, names: Sequence[str], rows: int
) -> tuple[float, dict[str, float]]:
    """`weakest_sensitivity` from J^T J over `rows` rows (its smallest eigenpair; the direction
    only below SENSITIVITY_TOLERANCE, where the message names it, else empty).

    Squaring the Jacobian costs digits only far below SENSITIVITY_TOLERANCE: at the tolerance
    the eigenvalue is 1e-8 of the largest, known to about 1e-7 of itself."""
    scales = gram_scales(gram, rows)
    scaled = gram / np.outer(scales, scales)
    values = np.linalg.eigvalsh(scaled)  # without the vectors: half the time of eigh
    smallest = math.sqrt(max(float(values[0]), 0.0)) / math.sqrt(max(rows, 1))
    if smallest >= SENSITIVITY_TOLERANCE:
        return smallest, {}
    values, vectors = np.linalg.eigh(scaled)
    smallest = math.sqrt(max(float(values[0]), 0.0)) / math.sqrt(max(rows, 1))
    return smallest, dict(zip(names, vectors[:, 0], strict=True))


def check_conditioning(
    jacobian: np.ndarray,
    names: Sequence[str],
    *,
    generic: bool,
    note: str = "",
    gram_rows: int | None = None,
) -> float:
    """Raise CalibrationError when the parameters kept free cannot be told apart.

    `generic` says the Jacobian is that of the generic poses: then no choice of poses helps
    and the message says so (typically two joint axes that are almost parallel). With
    `gram_rows`, `jacobian` is the Gram matrix J^T J of that many rows instead.
    """
    if gram_rows is None:
        sensitivity, direction = weakest_sensitivity(jacobian, names)
    else:
        sensitivity, direction = gram_sensitivity(jacobian, names, gram_rows)
    if sensitivity >= SENSITIVITY_TOLERANCE:
        return sensitivity
    largest = max(abs(v) for v in direction.values())
    leading = sorted(
        (n for n, v in direction.items() if abs(v) >= 0.3 * largest),
        key=lambda n: -abs(direction[n]),
    )[:4]
    combination = ", ".join(f"{n} {direction[n]:+.2f}" for n in leading)
    others = f" (together with {', '.join(leading[1:])})" if len(leading) > 1 else ""
    hold = f"leave {leading[0]} out of the free parameters to hold it at its nominal value"
    artefacts = sorted({n.rsplit(".", 1)[0] for n in leading if not is_parameter(n)})
    if artefacts:
        hold = f"touch {', '.join(map(repr, artefacts))} in more, clearly different articulations"
    if generic:
        subject = "the nominal geometry itself cannot separate"
        remedy = f"no choice of poses helps (e.g. two almost parallel joint axes): {hold}"
    else:
        joints = sorted({str(j) for n in leading if (j := joint_of(n)) is not None})
        move = f"move joint(s) {', '.join(joints)} through a wider range" if joints else "differ"
        subject = "the poses cannot identify"
        remedy = f"add poses that {move}, or {hold}"
    raise CalibrationError(
        f"{subject} {leading[0]}{others}: the weakest parameter combination ({combination}) "
        f"changes the observations by only {sensitivity:.1e} mm rms per mm of effect, below "
        f"{SENSITIVITY_TOLERANCE:g}; {remedy}{note}"
    )
